"""Sweeps: every point x trial of a TOML sweep file as batched device work, resumable.

Sweep files (``sweeps/*.toml``)::

  name = "density"          # optional (default: the file name); names the results
  seed = 0                  # required; trial seeds are rollout.trial_seed(seed, point, trial)
  trials = 1000             # required; trials per point (``--trials`` overrides it)
  backend = "auto"          # optional: auto, mjx or mujoco (``--backend`` overrides it)
  trajectory_trials = 3     # optional: object poses of the first N trials of each point
  trajectory_every_s = 1.0  # optional: ... about every this many simulated seconds
  [base]                    # scenario variables (config.Scenario names) shared by all points
  n_robots = 20
  [axes]                    # a grid: every combination of these values
  object_density_kg_m2 = [1.0, 2.0]
  [[points]]                # explicit points (variables set together), each combined with
  object_shape = "circle"   # the whole grid
  object_size_m = 0.40

Any scenario variable can be an axis, and several axes form a grid. Point ids number the
points in order: explicit points outermost (in file order), then the grid with the last axis
varying fastest. Every point's ``Scenario`` is built with ``config.make`` before anything is
compiled or any result is touched, so a bad file fails at once with a ``SweepError`` (a
``config.ScenarioError``) that names the field and what is allowed.

How the work is batched:
- Numeric variables are traced: model leaves that differ between points (masses, sizes,
  friction...) are stacked per arena and vmapped through an in_axes tree
  (``engines.mjx.model_stacks``); controller numbers are a vmapped ``params.Params``. Varying
  them does not recompile.
- Robot count (``rollout.arena_slots``): on the MJX engines every arena of the sweep has
  ``n_slots`` = the largest ``n_robots`` of the sweep; unused slots are parked below the floor
  and masked out of sensing and metrics, so a count sweep compiles once. On MuJoCo's C engine a
  parked slot costs nearly what a live one does and a compile takes seconds, so each point's
  arenas have its own robot count (one compile group per count). ``replay`` uses the same slots,
  so a replay is the same physics.
- Points are grouped by ``params.Static``, i.e. by ``Scenario.static_key()`` (object shape,
  polygon vertices, controller, robot_collisions) plus the physics substeps per control step
  (``control_dt_s / dt_s``) and the robot slots. Each group is one compiled program: the object
  collider type (cylinder or mesh) and its vertex count change the shapes of the model's and the
  sensing arrays, the controller and collision switch change the code, and the substep count is a
  loop bound. A shape sweep therefore compiles once per shape kind. On the MJX engines points
  that differ only in their controller share a group (``plan.merge_controllers``,
  ``MJX_SWARM_MERGE_CONTROLLERS``): its program runs every policy and each arena keeps its
  own's commands (``controller.mixed``), so a group's pool, which runs until its slowest trial
  ends, serves both controllers at once.
- Memory-aware sizing: a group larger than device memory runs in as many arena slots as fit
  (a pool, below). The per-arena footprint is estimated from the MJX data of the group's
  model (nq, nv, contacts: ``jax.eval_shape(mjx.make_data)``, times a working factor for the
  solver's temporaries) or, on the mujoco backend, from ``MjModel.narena + nbuffer``, and set
  against free device memory (``memory_stats()`` on an accelerator; a modest cap on a CPU).
  ``--chunk N`` sets the slot count by hand.
- Refill: a group runs as one pool of that many arena slots (``rollout.run(pool=...)``). Every
  ``POOL_CHUNK_STEPS`` (MJX engines) or ``engines.mujoco.REFILL_EVERY`` (mujoco) control steps,
  a slot whose trial has ended takes the next waiting trial, so the device steps live trials:
  trial lengths range from seconds to the timeout, and a batch that waited for its longest
  trial would mostly step finished arenas. The recorded trials run in the pool's first slots;
  on mjx the program has one shape per group, until the pool drains: once no trial waits, an
  MJX pool whose live trials fit a quarter of its slots moves them to a smaller pool
  (``engines.mjx.shrunk_size``, ``MJX_SWARM_POOL_FLOOR``), one compile per move.
  The JAX persistent compilation cache is switched on (``MJX_SWARM_JAX_CACHE``, default
  ``~/.cache/mjx_swarm/jax``) so that later chunks and later runs reuse the compiled program.
- Trajectories: the first ``trajectory_trials`` trials of each point are recorded, in the
  first slots of the pool (on mjx only their frames leave the device).

Results in ``--out DIR`` (default ``runs/<name>``):
- ``trials.parquet`` (``--csv``: trials.csv): one row per trial, with every scenario variable,
  point_id, trial, the trial seed and every metric (``api.trials_frame``).
- ``trajectories.parquet``: point_id, trial, t_s, x_m, y_m, theta_rad of the object, about every
  ``trajectory_every_s``, for the first ``trajectory_trials`` trials of each point.
- ``provenance.json``: the resolved sweep, sweep_name, its hash, package version and git commit,
  library versions, device kind and count, wall and compile time (summed over resumed sessions).
- ``parts/``: the finished trials, written atomically (temporary file, then ``os.replace``) as
  they finish (a pool writes what has finished at least every ``FLUSH_S`` seconds, and at an
  interrupt), and ``sweep.json`` (the resolved sweep, its hash and a log of sessions).

Resume: running the same command again after an interrupt (Ctrl-C, SIGTERM or kill -9) reads the
finished trials from ``parts/``, runs the rest and writes a table with every trial exactly once.
An interrupted pool (Ctrl-C or SIGTERM, not kill -9) also writes its trials in flight to
``parts/inflight-*.npz`` (the physics integration state, mjSTATE_INTEGRATION's fields, and the
controller carry of each), and the resumed pool continues them exactly instead of starting them
again; a file whose trials have all finished or been checkpointed again since is deleted
at the next run, and the rest once the sweep is complete. A trial longer than one job's time
limit (a 600 s trial is 60,000 MJX steps) thus finishes over several jobs. A trial's
result does not depend on its chunk, so the chunk plan of a resumed run may differ. If the sweep
changed (its resolved hash: every point's full scenario, trials, seed, n_slots, backend; a
variable added after results were committed, ``config.HASHED_OFF_DEFAULT``, counts only off its
default, so adding one keeps every earlier sweep's hashes), the run is refused unless
``--restart`` (discard old results) or ``--force`` (keep the finished trials whose scenario,
seed and backend are still those of the new sweep, and run the rest) is given.
A folder as committed (its table, trajectories and provenance, without ``parts/``) resumes
the same way: its rows that this sweep would have produced (every scenario column, the seed,
backend and robot slots; ``parts._adopt_table``) become its first part, so ``--trials`` above
the committed count adds trials instead of running them all again.
A second run into a folder that a running sweep holds is refused (``run_sweep``).
``--points P,Q`` runs only those points (the table then holds their trials alone); the same
command without it later runs the rest, so a sweep can be split by point over several jobs.

Replay: ``mjx-swarm replay FILE --point P --trial T`` runs that one trial alone, with the robot
slots the sweep gave it and the trial's seed, and prints its metrics; they equal the sweep's row
exactly (tested on the mujoco backend, and on mjx on a CPU, where the replay pads its batch to two
arenas: see ``replay``). ``--results DIR`` compares with the stored row.

Multi-device and multi-host: on the mjx backend the arena axis is sharded over every visible
device (``jax.sharding.NamedSharding`` over a 1-D ``Mesh`` in ``engines.mjx.run``; the mjx-warp
engine runs on one device); a pool has a multiple of the device count of slots, and spare slots
run copies, which are dropped. Results equal those of a single device (tested on 4 forced host
devices). On several hosts, run the same ``sweep FILE --distributed`` command on every host: it
calls ``jax.distributed.initialize()`` (``cluster.init_distributed``: ``JAX_COORDINATOR_ADDRESS``,
``JAX_NUM_PROCESSES``, ``JAX_PROCESS_ID``, or what SLURM sets) before JAX starts; every host
prepares the same chunks, ``jax.devices()`` spans all hosts, and only process 0 writes the
results (to a folder every host can read if resume is wanted). Run with 2 CPU processes on one
machine (tests/test_cluster.py): equal to one process bit for bit, only process 0 writes, and a
kill -9 leaves a folder that a single-process run completes. The MJX pool puts its models on the
process's own device and waits at a barrier after compiling, since gloo gives the processes 30 s
to reach their first collective together.

Scheduler shards: ``--shard I/N`` runs shard I of N (``cluster.plan``: a deterministic,
cost-balanced 1/N of the (point, trial) work, compile groups whole where that balances) into
``OUT/shard-I-of-N``, an ordinary results folder that resumes on its own; ``mjx-swarm merge
DIR... --out DIR`` (``cluster.merge``) checks the shards and writes one table.

The package, one module per concern (each imports only those before it):
- ``spec``: the file format, its validation, ``Sweep`` and ``Point``, the hashes of what a result
  depends on (``parse``, ``load``, ``point_hash``, ``select_points``);
- ``plan``: compile groups, the memory an arena needs, the ``Chunk``s to run (``groups``,
  ``chunk_size``, ``plan``);
- ``parts``: the on-disk state in ``parts/`` (part files, in-flight checkpoints, ``sweep.json``);
- ``chunk``: one chunk's pool (``run_chunk``), its trajectories, and ``replay``;
- ``run``: a whole sweep into a results folder (``run_sweep``, ``check_run``, ``SweepRun``);
- ``summary``: terminal summaries (``format_value``, ``per_point_summary``).
Everything is used as ``sweep.NAME``: the names below are this package's interface. A name is
looked up in the module that uses it (a test that replaces ``run_chunk`` replaces it in
``sweep.run`` and ``sweep.chunk``).
"""

from mjx_swarm.sweep.chunk import (
  _STOP,
  FLUSH_S,
  POOL_CHUNK_STEPS,
  enable_compilation_cache,
  replay,
  run_chunk,
  trajectories,
)
from mjx_swarm.sweep.parts import (
  INFLIGHT,
  LOCK,
  PARTS,
  STATE,
  TRAJECTORY_COLUMNS,
  _atomic_parquet,
  _atomic_text,
  _load_state,
  _part_files,
  _prune_inflight,
  _read_inflight,
  _read_parts,
  _write_part,
)
from mjx_swarm.sweep.plan import (
  CPU_MEMORY_CAP_BYTES,
  MAX_ARENAS_PER_DEVICE,
  MEMORY_FRACTION,
  MJX_WORK_FACTOR,
  Chunk,
  Group,
  _mjx_data_bytes,
  arena_bytes,
  chunk_size,
  free_bytes,
  groups,
  n_devices,
  plan,
)
from mjx_swarm.sweep.run import (
  STOP_WAIT_S,
  SweepRun,
  _finish,
  _now,
  _run_sweep,
  check_run,
  run_sweep,
)
from mjx_swarm.sweep.spec import (
  DEFAULT_TRAJECTORY_EVERY_S,
  DEFAULT_TRAJECTORY_TRIALS,
  TOP_KEYS,
  Point,
  Sweep,
  SweepError,
  _checked,
  _hash,
  _jsonable,
  load,
  parse,
  point_hash,
  select_points,
)
from mjx_swarm.sweep.summary import format_value, per_point_summary

__all__ = [
  # the file and its points
  "DEFAULT_TRAJECTORY_EVERY_S",
  "DEFAULT_TRAJECTORY_TRIALS",
  "TOP_KEYS",
  "Point",
  "Sweep",
  "SweepError",
  "load",
  "parse",
  "point_hash",
  "select_points",
  # planning
  "CPU_MEMORY_CAP_BYTES",
  "MAX_ARENAS_PER_DEVICE",
  "MEMORY_FRACTION",
  "MJX_WORK_FACTOR",
  "Chunk",
  "Group",
  "arena_bytes",
  "chunk_size",
  "free_bytes",
  "groups",
  "n_devices",
  "plan",
  # the results folder
  "INFLIGHT",
  "LOCK",
  "PARTS",
  "STATE",
  "TRAJECTORY_COLUMNS",
  # running
  "FLUSH_S",
  "POOL_CHUNK_STEPS",
  "STOP_WAIT_S",
  "SweepRun",
  "check_run",
  "enable_compilation_cache",
  "replay",
  "run_chunk",
  "run_sweep",
  "trajectories",
  # summaries
  "format_value",
  "per_point_summary",
  # private, but used as sweep._NAME by the cluster, the command line and the tests (and patched)
  "_STOP",
  "_atomic_parquet",
  "_atomic_text",
  "_checked",
  "_finish",
  "_hash",
  "_jsonable",
  "_load_state",
  "_mjx_data_bytes",
  "_now",
  "_part_files",
  "_prune_inflight",
  "_read_inflight",
  "_read_parts",
  "_run_sweep",
  "_write_part",
]
