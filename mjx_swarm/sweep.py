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
- Robot count: every arena of the sweep has ``n_slots`` = the largest ``n_robots`` of the sweep;
  unused slots are parked below the floor and masked out of sensing and metrics, so a count sweep
  compiles once. The same ``n_slots`` is used by ``replay``, so a replay is the same physics.
- Points are grouped by ``params.Static``, i.e. by ``Scenario.static_key()`` (object shape,
  polygon vertices, controller, robot_collisions) plus the physics substeps per control step
  (``control_dt_s / dt_s``). Each group is one compiled program: the object collider type
  (cylinder or mesh) and its vertex count change the shapes of the model's and the sensing
  arrays, the controller and collision switch change the code, and the substep count is a loop
  bound. A shape sweep therefore compiles once per shape kind.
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
  on mjx the program has one shape per group.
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
changed (its resolved hash: every point's full scenario, trials, seed, n_slots, backend), the run
is refused unless ``--restart`` (discard old results) or ``--force`` (keep the finished trials
whose scenario, seed and backend are still those of the new sweep, and run the rest) is given.
A second run into a folder that a running sweep holds is refused (``run_sweep``).
``--points P,Q`` runs only those points (the table then holds their trials alone); the same
command without it later runs the rest, so a sweep can be split by point over several jobs.

Replay: ``mjx-swarm replay FILE --point P --trial T`` runs that one trial alone, with the sweep's
n_slots and the trial's seed, and prints its metrics; they equal the sweep's row exactly (tested
on the mujoco backend, and on mjx on a CPU, where the replay pads its batch to two arenas: see
``replay``). ``--results DIR`` compares with the stored row.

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
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import hashlib
import itertools
import json
import math
import os
import re
import shutil
import sys
import threading
import time
from collections.abc import Callable, Collection, Sequence
from pathlib import Path

import jax
import numpy as np
import pandas as pd

from mjx_swarm import api, config, rollout, scene, store
from mjx_swarm import params as params_lib

TOP_KEYS = ("name", "description", "seed", "trials", "backend", "trajectory_trials",
            "trajectory_every_s", "base", "axes", "points")
DEFAULT_TRAJECTORY_TRIALS = 3
DEFAULT_TRAJECTORY_EVERY_S = 1.0
CPU_MEMORY_CAP_BYTES = 2 << 30  # a modest cap for arena memory on a CPU
POOL_CHUNK_STEPS = 50  # control steps between refills of a pool (mjx)
FLUSH_S = 10.0  # a pool writes its finished trials to parts/ at least this often [s]
STOP_WAIT_S = 120.0  # on an interrupt, how long each running chunk may take to write and stop
MEMORY_FRACTION = 0.5  # share of free device memory a chunk may plan to use
MJX_WORK_FACTOR = 6  # solver and collision temporaries, in multiples of one arena's mjx.Data
MAX_ARENAS_PER_DEVICE = {"mjx": 8192, "mjx-warp": 32768, "mujoco": 256}
TRAJECTORY_COLUMNS = ("point_id", "trial", "t_s", "x_m", "y_m", "theta_rad")
PARTS = "parts"
STATE = "sweep.json"


class SweepError(config.ScenarioError):
  """A sweep file or sweep command is malformed; the message names the field."""


@dataclasses.dataclass(frozen=True)
class Point:
  """One sweep point: its id, the variables the file sets for it, and its scenario."""

  point_id: int
  values: dict  # variables set by base, the point entry and the grid, as in the file
  scenario: config.Scenario


@dataclasses.dataclass(frozen=True)
class Sweep:
  """A resolved, validated sweep."""

  name: str
  seed: int
  trials: int
  backend: str
  base: dict
  axes: dict
  point_entries: tuple
  trajectory_trials: int
  trajectory_every_s: float
  points: tuple[Point, ...]
  source: str = ""
  description: str = ""

  @property
  def n_slots(self) -> int:
    """Robot slots of every arena: the largest robot count of the sweep (at least 1)."""
    return max(1, max(p.scenario.n_robots for p in self.points))

  def resolved(self, backend: str | None = None) -> dict:
    """Everything that determines the results, as JSON-able data."""
    return dict(name=self.name, seed=self.seed, trials=self.trials,
                backend=self.backend if backend is None else backend, n_slots=self.n_slots,
                trajectory_trials=self.trajectory_trials,
                trajectory_every_s=self.trajectory_every_s, base=_jsonable(self.base),
                axes=_jsonable(self.axes), points_spec=_jsonable(list(self.point_entries)),
                points=[dict(point_id=p.point_id, values=_jsonable(p.values),
                             scenario=_jsonable(dataclasses.asdict(p.scenario)))
                        for p in self.points])

  def fingerprint(self, backend: str | None = None) -> str:
    return _hash(self.resolved(backend))

  def with_trials(self, trials: int) -> Sweep:
    _checked(config.check_count, "--trials", trials)
    _check_size(len(self.points), trials)
    return dataclasses.replace(self, trials=int(trials))

  def point(self, point_id: int) -> Point:
    if not (isinstance(point_id, int) and 0 <= point_id < len(self.points)):
      raise SweepError(f"--point: {point_id!r} is not a point of sweep {self.name!r}; allowed: "
                       f"0..{len(self.points) - 1}")
    return self.points[point_id]


def _jsonable(x):
  if isinstance(x, dict):
    return {str(k): _jsonable(v) for k, v in x.items()}
  if isinstance(x, (list, tuple)):
    return [_jsonable(v) for v in x]
  if isinstance(x, (np.integer, np.floating, np.bool_)):
    return x.item()
  return x


def _hash(data) -> str:
  return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


# --- loading and validation ----------------------------------------------------------------

def _check_int(where: str, v, lo: int) -> int:
  if isinstance(v, bool) or not isinstance(v, int):
    raise SweepError(f"{where}: expected an integer >= {lo}, got {v!r}")
  if v < lo:
    raise SweepError(f"{where}: must be at least {lo}, got {v}")
  return v


def _checked(check, where: str, value):
  """``check(where, value)`` (a ``config`` check), its error raised as a ``SweepError``."""
  try:
    return check(where, value)
  except SweepError:
    raise
  except config.ScenarioError as e:
    raise SweepError(str(e)) from None


def _check_size(n_points: int, trials: int) -> None:
  """Points x trials rows must fit host memory (checked before the points are built)."""
  each = config.TRIAL_HOST_BYTES
  limit = config.max_count(each)
  if n_points * trials > limit:
    raise SweepError(
        f"trials: {n_points} point(s) x {trials} trials = {n_points * trials} rows need about "
        f"{config._bytes(n_points * trials * each)} of host memory ({config._bytes(each)} "
        f"each); at most {limit} rows fit in half the available memory")


def _check_variable(where: str, name: str, value):
  """Type checks what config.make does not (strings, vertices); returns the value to use."""
  if name not in config.FIELDS:
    raise SweepError(f"{where}: unknown scenario variable {name!r}; allowed: "
                     f"{sorted(config.FIELDS)}")
  if isinstance(value, dict):
    raise SweepError(f"{where}.{name}: expected a value, got a table")
  t = config._type_name(config.FIELDS[name])
  if t == "str" and not isinstance(value, str):
    choices = config.FIELDS[name].metadata["choices"]
    raise SweepError(f"{where}.{name}: expected a string, one of {list(choices)}, got {value!r}")
  if name == "object_vertices":
    ok = isinstance(value, (list, tuple)) and all(
        isinstance(v, (list, tuple)) and len(v) == 2
        and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)
        for v in value)
    if not ok:
      raise SweepError(f"{where}.{name}: expected a list of [x, y] number pairs, got {value!r}")
    return tuple(tuple(float(c) for c in v) for v in value)
  if name in config.POINT_LIST_FIELDS + config.POLYGON_LIST_FIELDS:
    return _check_geometry(where, name, value)
  if isinstance(value, (list, tuple)):
    raise SweepError(f"{where}.{name}: expected a single {t}, got the list {value!r} "
                     "(lists of values belong in [axes])")
  return value


def _check_geometry(where: str, name: str, value):
  """goal_waypoints: [[x, y], ...]; obstacles: [[[x, y], ...], ...] (as TOML arrays)."""
  def points(v):
    return isinstance(v, (list, tuple)) and all(
        isinstance(q, (list, tuple)) and len(q) == 2
        and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in q) for q in v)
  if name in config.POLYGON_LIST_FIELDS:
    if not (isinstance(value, (list, tuple)) and all(points(v) for v in value)):
      raise SweepError(f"{where}.{name}: expected a list of polygons [[x, y], ...], got "
                       f"{value!r}")
    return tuple(tuple(tuple(float(c) for c in q) for q in v) for v in value)
  if not points(value):
    raise SweepError(f"{where}.{name}: expected a list of [x, y] number pairs, got {value!r}")
  return tuple(tuple(float(c) for c in q) for q in value)


def _variables(where: str, table) -> dict:
  if not isinstance(table, dict):
    raise SweepError(f"{where}: expected a table of scenario variables, got {table!r}")
  return {k: _check_variable(where, k, v) for k, v in table.items()}


def _describe(values: dict) -> str:
  return ", ".join(f"{k}={v!r}" for k, v in values.items()) or "base"


def parse(data: dict, *, name: str = "sweep", source: str = "") -> Sweep:
  """Builds and validates a sweep from parsed TOML (see the module docstring for the format)."""
  if not isinstance(data, dict):
    raise SweepError("the sweep file must be a TOML document of keys and tables")
  unknown = sorted(set(data) - set(TOP_KEYS))
  if unknown:
    raise SweepError(f"unknown key(s) {unknown} in the sweep file; allowed: {list(TOP_KEYS)} "
                     "(scenario variables go in [base], [axes] or [[points]])")
  name = data.get("name", name)
  if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.\-]+", name):
    raise SweepError(f"name: expected a non-empty name of letters, digits, '_', '-' or '.', "
                     f"got {name!r}")
  description = data.get("description", "")
  if not isinstance(description, str):
    raise SweepError(f"description: expected a string, got {description!r}")
  for key in ("seed", "trials"):
    if key not in data:
      raise SweepError(f"{key}: missing; a sweep file needs an integer {key} "
                       f"(e.g. {key} = {0 if key == 'seed' else 100})")
  seed = _checked(config.check_seed, "seed", data["seed"])
  trials = _checked(config.check_count, "trials", data["trials"])
  backend = data.get("backend", "auto")
  if backend not in config.BACKENDS:
    raise SweepError(f"backend: {backend!r} is not one of {list(config.BACKENDS)}")
  traj_trials = _check_int("trajectory_trials",
                           data.get("trajectory_trials", DEFAULT_TRAJECTORY_TRIALS), 0)
  every = data.get("trajectory_every_s", DEFAULT_TRAJECTORY_EVERY_S)
  if isinstance(every, bool) or not isinstance(every, (int, float)) or not (
      math.isfinite(every) and every > 0):
    raise SweepError(f"trajectory_every_s: expected a number of seconds > 0, got {every!r}")
  base = _variables("base", data.get("base", {}))
  axes_in = data.get("axes", {})
  if not isinstance(axes_in, dict):
    raise SweepError(f"axes: expected a table of variable = [values], got {axes_in!r}")
  axes = {}
  for k, vals in axes_in.items():
    if not isinstance(vals, list):
      raise SweepError(f"axes.{k}: expected a list of values, got {vals!r}")
    if not vals:
      raise SweepError(f"axes.{k}: an axis needs at least one value, got []")
    axes[k] = [_check_variable("axes", k, v) for v in vals]
  entries = data.get("points", [])
  if isinstance(entries, dict):
    entries = [entries]
  if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
    raise SweepError("points: expected an array of tables ([[points]] entries)")
  point_entries = []
  for i, e in enumerate(entries):
    if not e:
      raise SweepError(f"points[{i}]: an empty point; give it at least one variable")
    vals = _variables(f"points[{i}]", e)
    both = sorted(set(vals) & set(axes))
    if both:
      raise SweepError(f"points[{i}].{both[0]}: is also an axis; a variable is either an axis "
                       "or set per point, not both")
    point_entries.append(vals)
  _check_size(max(1, len(point_entries)) * math.prod(len(v) for v in axes.values()), trials)
  grid = [dict(zip(axes, combo, strict=True)) for combo in itertools.product(*axes.values())]
  points = []
  for entry in point_entries or [{}]:
    for combo in grid:
      values = {**entry, **combo}
      pid = len(points)
      try:
        s = config.make(**{**base, **values})
      except config.ScenarioError as e:
        raise SweepError(f"point {pid} ({_describe(values)}): {e}") from e
      points.append(Point(point_id=pid, values=values, scenario=s))
  _check_size(len(points), trials)
  return Sweep(name=name, seed=seed, trials=trials, backend=backend, base=base, axes=axes,
               point_entries=tuple(point_entries), trajectory_trials=traj_trials,
               trajectory_every_s=float(every), points=tuple(points), source=source,
               description=description)


def load(path: str | Path, *, trials: int | None = None) -> Sweep:
  """Reads, resolves and validates a sweep file; ``trials`` overrides its trials per point."""
  path = Path(path)
  data = _checked(config.read_toml, path, "sweep file")
  sweep = parse(data, name=path.stem, source=str(path))
  return sweep.with_trials(trials) if trials is not None else sweep


# --- planning --------------------------------------------------------------------------------

@dataclasses.dataclass
class Group:
  """Points that share one ``params.Static``: one compiled program."""

  static: params_lib.Static
  point_ids: list[int]


def groups(sweep: Sweep) -> list[Group]:
  out: dict[params_lib.Static, Group] = {}
  for p in sweep.points:
    st = params_lib.static_of(p.scenario, sweep.n_slots)
    out.setdefault(st, Group(static=st, point_ids=[])).point_ids.append(p.point_id)
  return list(out.values())


def point_hash(sweep: Sweep, point_id: int, backend: str) -> str:
  """What a finished trial of this point depends on (for ``--force`` resumes)."""
  s = sweep.points[point_id].scenario
  return _hash(dict(scenario=_jsonable(dataclasses.asdict(s)), seed=sweep.seed,
                    n_slots=sweep.n_slots, backend=backend, point_id=point_id))


def _mjx_data_bytes(model) -> int:
  from mujoco import mjx
  # The local device: on several processes jax.devices()[0] may be another process's.
  d = jax.eval_shape(mjx.make_data, mjx.put_model(model, device=jax.local_devices()[0]))
  return int(sum(np.prod(x.shape) * x.dtype.itemsize for x in jax.tree_util.tree_leaves(d)))


def arena_bytes(model, backend: str) -> int:
  """Estimated memory [bytes] one arena of this model needs while it runs."""
  if backend == "mjx":
    return MJX_WORK_FACTOR * _mjx_data_bytes(model)
  if backend == "mjx-warp":
    from mjx_swarm.engines import warp
    return MJX_WORK_FACTOR * warp.data_bytes(model)
  return int(model.narena + model.nbuffer)


def free_bytes(backend: str) -> int:
  """Memory [bytes] a chunk may plan on: free memory of the first device, or a CPU cap."""
  if backend in ("mjx", "mjx-warp"):
    try:
      stats = jax.local_devices()[0].memory_stats()
    except Exception:  # noqa: BLE001  some backends do not report memory
      stats = None
    if stats and "bytes_limit" in stats:
      return int(MEMORY_FRACTION * (stats["bytes_limit"] - stats.get("bytes_in_use", 0)))
  avail = CPU_MEMORY_CAP_BYTES
  try:
    for line in Path("/proc/meminfo").read_text().splitlines():
      if line.startswith("MemAvailable:"):
        avail = min(avail, int(MEMORY_FRACTION * int(line.split()[1]) * 1024))
  except OSError:
    pass
  return avail


def n_devices(backend: str) -> int:
  """Devices a pool of this engine spreads its slots over (the mjx-warp engine uses one)."""
  return len(jax.devices()) if backend == "mjx" else 1


def chunk_size(model, backend: str, n_jobs: int, limit: int | None = None,
               share: int = 1) -> int:
  """Arenas per chunk: what fits in memory (or ``limit``), a multiple of the device count.

  ``share`` chunks run at once (``--concurrent``), so each plans on that share of the memory.
  """
  nd = n_devices(backend)
  if limit is None:
    per_device = free_bytes(backend) // max(1, share * arena_bytes(model, backend))
    per_device = int(np.clip(per_device, 1, MAX_ARENAS_PER_DEVICE[backend]))
    limit = per_device * nd
    if backend == "mujoco":
      limit = max(limit, os.cpu_count() or 1)
  size = min(limit, n_jobs)
  return max(nd, int(math.ceil(size / nd)) * nd)


@dataclasses.dataclass
class Chunk:
  group: int
  jobs: list[tuple[int, int]]  # (point_id, trial)
  size: int  # arenas in the batch (mujoco), or slots of the pool (mjx)
  record_every: int  # control steps between recorded frames (0: none)
  n_record: int = 0  # the first n_record jobs are recorded (trajectories)
  n_resume: int = 0  # the next n_resume jobs continue from in-flight checkpoints


def plan(sweep: Sweep, backend: str, done: set[tuple[int, int]],
         limit: int | None = None, share: int = 1,
         inflight: Sequence[tuple[int, int]] = (),
         points: Sequence[int] | None = None,
         only: Collection[tuple[int, int]] | None = None) -> list[Chunk]:
  """The chunks that run the trials not in ``done`` (of ``points`` only, and of the (point,
  trial) pairs in ``only``, if given: a ``--shard``).

  One pool per group: its recorded (trajectory) trials first, then the trials of ``inflight``
  that continue from checkpoints, each in a slot of its own from the start.
  """
  resumable = set(inflight)
  chunks = []
  for gi, g in enumerate(groups(sweep)):
    todo = [(pid, tr) for pid in g.point_ids if points is None or pid in points
            for tr in range(sweep.trials) if (pid, tr) not in done
            and (only is None or (pid, tr) in only)]
    rec = [j for j in todo if j[1] < sweep.trajectory_trials]
    rest = [j for j in todo if j[1] >= sweep.trajectory_trials]
    cont = [j for j in rest if j in resumable]
    rest = cont + [j for j in rest if j not in resumable]
    every = 0
    if rec:
      dt = min(sweep.points[pid].scenario.substeps * sweep.points[pid].scenario.dt_s
               for pid, _ in rec)
      every = max(1, round(sweep.trajectory_every_s / dt))
    jobs = rec + rest  # one pool of `size` slots runs them all, the recorded ones first
    if jobs:
      model = scene.build_model(sweep.points[g.point_ids[0]].scenario, sweep.n_slots)
      size = max(chunk_size(model, backend, len(jobs), limit, share), len(rec) + len(cont))
      size = -(-size // n_devices(backend)) * n_devices(backend)
      chunks.append(Chunk(group=gi, jobs=jobs, size=size, record_every=every,
                          n_record=len(rec), n_resume=len(cont)))
  return chunks


# --- running ---------------------------------------------------------------------------------

def enable_compilation_cache() -> str | None:
  """Switches on JAX's persistent compilation cache unless one is configured already."""
  if jax.config.jax_compilation_cache_dir:
    return jax.config.jax_compilation_cache_dir
  path = os.environ.get("MJX_SWARM_JAX_CACHE",
                        str(Path.home() / ".cache" / "mjx_swarm" / "jax"))
  if path in ("", "0", "off"):
    return None
  try:
    Path(path).mkdir(parents=True, exist_ok=True)
  except OSError:
    return None
  jax.config.update("jax_compilation_cache_dir", path)
  jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
  return path


def _atomic_parquet(df: pd.DataFrame, path: Path) -> None:
  with store.atomic(path) as tmp:
    df.to_parquet(tmp, index=False)


def _atomic_text(text: str, path: Path) -> None:
  store.write_text(path, text)


def _write_part(out: Path, seq: int, trials: pd.DataFrame, traj: pd.DataFrame | None) -> Path:
  """Writes one finished chunk: trajectories first, the trials file last (it marks it done)."""
  parts = out / PARTS
  if traj is not None:
    _atomic_parquet(traj, parts / f"part-{seq:06d}.traj.parquet")
  path = parts / f"part-{seq:06d}.parquet"
  _atomic_parquet(trials, path)
  return path


def _part_files(out: Path) -> list[Path]:
  parts = out / PARTS
  if not parts.is_dir():
    return []
  return sorted(p for p in parts.glob("part-*.parquet") if not p.name.endswith(".traj.parquet"))


def _read_parts(out: Path) -> tuple[pd.DataFrame | None, pd.DataFrame | None]:
  trials, trajs = [], []
  for p in _part_files(out):
    trials.append(pd.read_parquet(p))
    tp = p.with_name(p.name.replace(".parquet", ".traj.parquet"))
    if tp.is_file():
      trajs.append(pd.read_parquet(tp))
  t = pd.concat(trials, ignore_index=True) if trials else None
  tr = pd.concat(trajs, ignore_index=True) if trajs else None
  return t, tr


def trajectories(result: rollout.Result, jobs: Sequence[tuple[int, int]],
                 control_dt: np.ndarray) -> pd.DataFrame:
  """Object poses of each job's arena from a recording, one row per distinct control step."""
  rec = result.recording
  rows = []
  for a, (pid, tr) in enumerate(jobs):
    steps = np.asarray(rec["steps"][:, a])
    keep = np.concatenate([[True], steps[1:] != steps[:-1]])
    pose = np.asarray(rec["obj_pose"][keep, a], np.float64)
    rows.append(pd.DataFrame({"point_id": pid, "trial": tr,
                              "t_s": steps[keep] * float(control_dt[a]),
                              "x_m": pose[:, 0], "y_m": pose[:, 1], "theta_rad": pose[:, 2]}))
  if not rows:
    return pd.DataFrame({c: [] for c in TRAJECTORY_COLUMNS})
  return pd.concat(rows, ignore_index=True)


INFLIGHT = "inflight-*.npz"


def _read_inflight(out: Path, hashes: dict, done: set) -> dict:
  """(point_id, trial) -> (file, row) of the newest checkpoint of each unfinished trial of this
  sweep's physics, from the ``parts/inflight-*.npz`` files interrupted pools wrote."""
  found = {}
  parts = out / PARTS
  if not parts.is_dir():
    return found
  for f in sorted(parts.glob(INFLIGHT)):  # by sequence number: newer ones last
    rows = _inflight_rows(f)
    if rows is None:
      continue
    for row, (pid, tr, h) in enumerate(rows):
      if (pid, tr) not in done and hashes.get(pid) == h:
        found[(pid, tr)] = (f, row)
  return found


def _inflight_rows(f: Path) -> list[tuple[int, int, str]] | None:
  """(point_id, trial, point_hash) of each checkpoint in ``f``; None if it cannot be read."""
  try:
    with np.load(f) as z:
      return list(zip(z["point_id"].tolist(), z["trial"].tolist(), z["point_hash"].tolist(),
                      strict=True))
  except (OSError, KeyError, ValueError):
    return None


def _prune_inflight(out: Path, hashes: dict, done: set) -> None:
  """Deletes the checkpoint files that no longer hold anything: every row either finished with
  the same physics or checkpointed again in a newer file. Each interrupt of a resumed pool
  writes its trials anew, so without this the superseded files pile up across calls."""
  later: set[tuple[int, int, str]] = set()
  for f in sorted((out / PARTS).glob(INFLIGHT), reverse=True):  # newest first
    rows = _inflight_rows(f)
    if rows is None:
      continue
    if all(r in later or ((r[0], r[1]) in done and hashes.get(r[0]) == r[2]) for r in rows):
      f.unlink(missing_ok=True)
    later.update(rows)


def _load_checkpoints(jobs, inflight: dict, prep) -> dict:
  """The checkpoint rows of ``jobs`` (in order), as ``rollout.run(resume=...)`` takes them."""
  arrays: dict[str, list] = {}
  cache = {}
  for j in jobs:
    f, row = inflight[j]
    if f not in cache:
      with np.load(f) as z:
        cache[f] = {k: z[k] for k in z.files}
    for k, v in cache[f].items():
      if k.startswith(("physics.", "carry.")):
        arrays.setdefault(k, []).append(v[row])
  return rollout.checkpoint_from_arrays({k: np.stack(v) for k, v in arrays.items()}, prep)


_STOP = threading.Event()  # set on an interrupt: pools write what has finished, then stop


def run_chunk(sweep: Sweep, chunk: Chunk, backend: str, models: dict | None = None,
              progress: Callable[[int, int], None] | None = None,
              emit: Callable[[pd.DataFrame], None] | None = None,
              inflight: dict | None = None,
              park: Callable[[list[tuple[int, int]], dict], None] | None = None):
  """Runs one chunk. Returns (trials DataFrame, trajectories DataFrame or None, Result).

  The chunk's ``n_resume`` jobs after the recorded ones continue from their checkpoints
  (``inflight``: job -> (file, row), ``_read_inflight``); on an interrupt the live trials'
  checkpoints go to ``park(jobs, arrays)``.

  A pool hands trials to ``emit(df)`` as they finish: at most every ``FLUSH_S`` seconds,
  and on an interrupt (KeyboardInterrupt, or ``_STOP`` set by another thread) before it stops.
  Recorded trials are held back, to be written with their trajectories at the end. The
  returned frame holds the trials not emitted.
  """
  jobs = list(chunk.jobs)
  n_rec = chunk.n_record if chunk.record_every else 0
  scenarios = [sweep.points[pid].scenario for pid, _ in jobs]
  seeds = [rollout.trial_seed(sweep.seed, pid, tr) for pid, tr in jobs]
  prep = rollout.prepare(scenarios, seeds, n_slots=sweep.n_slots)
  if models is not None:
    # One model list per group, so every chunk of the group has one in_axes tree (and program).
    keys = list(models)
    prep = dataclasses.replace(prep, models=[models[k] for k in keys], model_index=np.array(
        [keys.index(sweep.points[pid].scenario) for pid, _ in jobs]))
  n = len(jobs)

  def frame(ids, table):
    res = rollout.Result(table=table, recording=None, compile_s=0.0, wall_s=0.0,
                         backend=backend, n_control_steps=0)
    return api.trials_frame([scenarios[i] for i in ids], [jobs[i][0] for i in ids],
                            [jobs[i][1] for i in ids], [seeds[i] for i in ids], res)

  emitted = np.zeros(n, bool)
  pending: list[tuple[np.ndarray, dict]] = []
  last = [time.perf_counter()]

  def flush():
    if pending and emit is not None:
      ids = np.concatenate([i for i, _ in pending])
      table = {k: np.concatenate([t[k] for _, t in pending]) for k in pending[0][1]}
      pending.clear()
      emit(frame(ids, table))
      emitted[ids] = True
    last[0] = time.perf_counter()

  def finished(ids, table):
    keep = np.asarray(ids) >= n_rec
    pending.append((np.asarray(ids)[keep], {k: v[keep] for k, v in table.items()}))
    if time.perf_counter() - last[0] >= FLUSH_S:
      flush()

  def inner(done, _total):
    if _STOP.is_set():
      raise KeyboardInterrupt
    if progress is not None:
      progress(min(done, n), n)

  resume = None
  if chunk.n_resume and inflight:
    cont = jobs[n_rec: n_rec + chunk.n_resume]
    try:
      resume = dict(ids=np.arange(n_rec, n_rec + len(cont)),
                    saved=_load_checkpoints(cont, inflight, prep))
    except (ValueError, OSError, KeyError) as e:  # written by another version: start afresh
      print(f"checkpoints not used ({e}); {len(cont)} trials start again", file=sys.stderr)

  def parked(ids, saved):
    if park is not None:
      park([jobs[i] for i in ids], rollout.checkpoint_to_arrays(saved))

  try:
    result = rollout.run(prep, backend=backend, record_every=chunk.record_every, progress=inner,
                         chunk_steps=POOL_CHUNK_STEPS, pool=chunk.size,
                         on_finished=finished, record_arenas=n_rec or None, resume=resume,
                         on_interrupt=parked)
  except KeyboardInterrupt:
    flush()
    raise
  rest = np.flatnonzero(~emitted)
  df = frame(rest, {k: v[rest] for k, v in result.table.items()})
  traj = None
  if n_rec and result.recording is not None:
    traj = trajectories(result, jobs[:n_rec], np.asarray(prep.params.control_dt))
  return df, traj, result


def _group_models(sweep: Sweep, group: Group) -> dict:
  models = {}
  for pid in group.point_ids:
    s = sweep.points[pid].scenario
    if s not in models:
      models[s] = scene.build_model(s, sweep.n_slots)
  return models


@dataclasses.dataclass
class SweepRun:
  """What ``run_sweep`` did."""

  trials: pd.DataFrame
  trajectories: pd.DataFrame
  paths: list[Path]
  backend: str
  ran: int  # trials run by this call
  reused: int  # finished trials found on disk
  wall_s: float  # this call
  compile_s: float  # this call
  provenance: dict


def _load_state(out: Path) -> dict | None:
  f = out / PARTS / STATE
  if not f.is_file():
    return None
  try:
    return json.loads(f.read_text())
  except (OSError, json.JSONDecodeError):
    return None


def _is_main_process() -> bool:
  return jax.process_index() == 0


LOCK = store.LOCK


def check_run(sweep: Sweep, *, force: bool = False, restart: bool = False,
              chunk: int | None = None, concurrent: int = 1,
              points: Sequence[int] | None = None, **_kw) -> list[int]:
  """Checks a sweep command's options (before any folder or lock is created); returns the
  selected point ids."""
  if force and restart:
    raise SweepError("--force and --restart: give one of them, not both")
  if chunk is not None:
    _checked(config.check_count, "--chunk", chunk)
  _checked(lambda w, v: config.check_int(w, v, 1, max(1, os.cpu_count() or 1) * 64),
           "--concurrent", concurrent)
  return select_points(sweep, points)


def run_sweep(sweep: Sweep, out: str | Path, **kw) -> SweepRun:
  """``_run_sweep`` as the one owner of ``out`` (``store.open_folder``): the options are checked
  first, then the folder is created, locked and claimed (two sweeps writing one results folder
  would interleave their parts and state, so a second one is refused, as is a folder holding
  another kind of result). The operating system drops the lock when the process ends, however
  it ends (Ctrl-C, kill -9)."""
  out = Path(out)
  check_run(sweep, **kw)
  if not _is_main_process():
    return _run_sweep(sweep, out, **kw)
  force = kw.get("force", False) or kw.get("restart", False)
  with contextlib.ExitStack() as stack:
    try:
      stack.enter_context(store.open_folder(out, "sweep", force=force))
    except store.OutputError as e:
      raise SweepError(str(e)) from None
    return _run_sweep(sweep, out, **kw)


def _run_sweep(sweep: Sweep, out: str | Path, *, backend: str | None = None, csv: bool = False,
               force: bool = False, restart: bool = False, chunk: int | None = None,
               concurrent: int = 1, points: Sequence[int] | None = None,
               jobs: Collection[tuple[int, int]] | None = None, extra: dict | None = None,
               progress_factory: Callable[[int], Callable[[int, int], None]] | None = None,
               log: Callable[[str], None] | None = None) -> SweepRun:
  """Runs every trial of ``sweep`` not already finished in ``out``; writes the results.

  Args:
    sweep: from ``load`` or ``parse``.
    out: results folder.
    backend: overrides the sweep's backend ("auto", "mjx" or "mujoco").
    csv: write trials.csv instead of trials.parquet.
    force: resume although the sweep changed, keeping finished trials still in the sweep.
    restart: discard every result in ``out`` first.
    chunk: arenas per chunk (default: sized to device memory).
    concurrent: chunks run at once, each driven by its own thread (mjx). A GPU stepping one
      small batch waits on kernel launches, so the batches of several compile groups (say,
      the shapes of a Table I sweep) overlap. Results do not depend on it.
    points: run only these point ids now (``--points``); the table then holds their trials
      alone, and a later run without it runs the rest. Results do not depend on it.
    jobs: run only these (point_id, trial) pairs (a ``--shard``, ``shard.plan``); the table
      then holds them alone. Results do not depend on it.
    extra: more provenance entries (a shard's index, count and jobs).
    progress_factory: called with the number of trials to run; returns progress(done, total).
    log: called with one-line messages.

  Returns:
    A ``SweepRun``.
  """
  t0 = time.perf_counter()
  log = log or (lambda _m: None)
  selected = check_run(sweep, force=force, restart=restart, chunk=chunk, concurrent=concurrent,
                       points=points)
  if jobs is not None:
    jobs = {(int(p), int(t)) for p, t in jobs}
    selected = [p for p in selected if any(j[0] == p for j in jobs)]
  backend = rollout.resolve_backend(sweep.backend if backend is None else backend)
  out = Path(out)
  resolved = sweep.resolved(backend)
  fp = _hash(resolved)
  state = _load_state(out)
  old_parts = _part_files(out)
  writer = _is_main_process()
  if restart:
    if writer:
      if (out / PARTS).is_dir():
        shutil.rmtree(out / PARTS)
      for f in ("trials.parquet", "trials.csv", "trajectories.parquet", "provenance.json"):
        (out / f).unlink(missing_ok=True)
    state, old_parts = None, []
  elif old_parts and (state is None or state.get("hash") != fp) and not force:
    old = "an unknown sweep" if state is None else (
        f"sweep {state.get('sweep', {}).get('name')!r} with hash {state.get('hash')}")
    raise SweepError(
        f"--out: {out} holds results of {old}, and this sweep (hash {fp}) differs; pass "
        "--restart to discard them, or --force to keep the finished trials that are still "
        "part of this sweep")
  sessions = list(state.get("sessions", [])) if state and state.get("hash") == fp else []
  if state and state.get("hash") != fp:
    sessions = [dict(s, previous_hash=state.get("hash")) for s in state.get("sessions", [])]

  # Finished trials: every (point, trial) of this sweep found on disk, with the same physics.
  old_trials = _read_parts(out)[0] if old_parts else None
  hashes = {p.point_id: point_hash(sweep, p.point_id, backend) for p in sweep.points}
  done: set[tuple[int, int]] = set()
  if old_trials is not None:
    ok = old_trials["point_hash"].eq(old_trials["point_id"].map(hashes)) & (
        old_trials["trial"] < sweep.trials)
    kept = old_trials[ok].drop_duplicates(["point_id", "trial"], keep="first")
    done = set(zip(kept["point_id"].astype(int), kept["trial"].astype(int), strict=True))
  n_total = len(selected) * sweep.trials if jobs is None else len(jobs)
  reused = sum(pid in selected and (jobs is None or (pid, tr) in jobs) for pid, tr in done)
  if writer and (out / PARTS).is_dir():
    _prune_inflight(out, hashes, done)
  inflight = _read_inflight(out, hashes, done)
  chunks = plan(sweep, backend, done, chunk, share=concurrent, inflight=list(inflight),
                points=selected, only=jobs)
  n_todo = n_total - reused
  only = "" if len(selected) == len(sweep.points) else f" (--points {_id_list(selected)})"
  if jobs is not None:
    only = f" (a shard: {n_total} of their trials)"
  log(f"sweep {sweep.name}: {len(selected)} point(s){only} x {sweep.trials} trials = {n_total}; "
      f"{reused} finished on disk, {n_todo} to run in {len(chunks)} chunk(s) on {backend} "
      f"({n_devices(backend)} device(s)), {len(groups(sweep))} compile group(s), "
      f"n_slots {sweep.n_slots}" + (f"; {len(inflight)} continue from checkpoints"
                                    if inflight else ""))
  if writer:
    (out / PARTS).mkdir(parents=True, exist_ok=True)
  # The code that runs is the code imported now: a resumed or long sweep may finish under
  # another commit, so each session records its own.
  session = dict(started=_now(), backend=backend, trials_run=0, wall_s=0.0, compile_s=0.0,
                 device=api.device_info(), git_commit=api.git_commit(),
                 git_dirty=api.git_dirty())

  def save_state():
    if writer:
      _atomic_text(json.dumps(dict(hash=fp, sweep=resolved, sessions=sessions + [session]),
                              indent=1, default=str), out / PARTS / STATE)

  save_state()
  written = _part_files(out) + sorted((out / PARTS).glob(INFLIGHT))
  seq = 1 + max([int(p.name.split("-")[1].split(".")[0]) for p in written] or [0])
  raw_bar = progress_factory(n_todo) if (progress_factory and n_todo) else None
  shown = [0]

  def bar(k, total):  # monotone: a pool's trials are counted when they finish and when written
    if k > shown[0]:
      shown[0] = k
      raw_bar(k, total)
  bar = None if raw_bar is None else bar
  compile_s, ran = 0.0, 0
  group_list = groups(sweep)
  models_cache: dict[int, dict] = {}
  session_frames = []  # what this call ran (what a process other than 0 returns)
  lock = threading.Lock()  # pools of several threads write parts

  def record(df: pd.DataFrame, traj: pd.DataFrame | None):
    """Writes finished trials as one part (from any thread)."""
    nonlocal seq, ran
    if df.empty and traj is None:
      return
    df["point_hash"] = df["point_id"].map(hashes)
    if traj is not None:
      traj["point_hash"] = traj["point_id"].map(hashes)
    with lock:
      session_frames.append((df, traj))
      if writer:
        _write_part(out, seq, df, traj)
      seq += 1
      ran += len(df)
      session.update(trials_run=ran, compile_s=compile_s, wall_s=time.perf_counter() - t0)
      save_state()
      if bar is None:
        log(f"{sweep.name}: {ran}/{n_todo} trials written ({len(df)} in part {seq - 1}), "
            f"{time.perf_counter() - t0:.0f} s")
      if bar is not None:
        bar(ran, n_todo)

  def park(jobs: list[tuple[int, int]], arrays: dict):
    """Writes the checkpoints of trials in flight at an interrupt (from any thread)."""
    nonlocal seq
    pids = np.array([j[0] for j in jobs])
    meta = dict(point_id=pids, trial=np.array([j[1] for j in jobs]),
                point_hash=np.array([hashes[int(p)] for p in pids]))
    with lock:
      if writer:
        path = out / PARTS / f"inflight-{seq:06d}.npz"
        with store.atomic(path) as tmp, open(tmp, "wb") as fh:
          np.savez(fh, **meta, **arrays)
        log(f"{sweep.name}: {len(jobs)} trials in flight saved to {path.name}")
      seq += 1

  def one(c: Chunk, models: dict, prog=None):
    return run_chunk(sweep, c, backend, models, prog, emit=lambda df: record(df, None),
                     inflight=inflight, park=park)

  def finished_chunks():
    """(chunk, result of run_chunk) in the order the chunks finish."""
    nonlocal models_cache
    if concurrent == 1 or len(chunks) == 1:
      for c in chunks:
        if c.group not in models_cache:
          models_cache = {c.group: _group_models(sweep, group_list[c.group])}
        prog = None if bar is None else (lambda d, _n, o=ran: bar(o + d, n_todo))
        yield c, one(c, models_cache[c.group], prog)
      return
    from concurrent.futures import ThreadPoolExecutor, as_completed
    pool = ThreadPoolExecutor(max_workers=concurrent, thread_name_prefix="chunk")
    futures = {pool.submit(lambda c: one(c, _group_models(sweep, group_list[c.group])), c): c
               for c in chunks}
    try:
      for f in as_completed(futures):
        yield futures[f], f.result()
    except KeyboardInterrupt:
      # The other threads' pools write what has finished at their next chunk, then stop.
      _STOP.set()
      for f in futures:
        try:
          f.result(timeout=STOP_WAIT_S)
        except BaseException:  # noqa: BLE001 (every chunk stops with an interrupt)
          pass
      raise
    finally:
      _STOP.clear()
      pool.shutdown(wait=False, cancel_futures=True)

  for _c, (df, traj, result) in finished_chunks():
    with lock:
      compile_s += result.compile_s
    record(df, traj)
  session.update(wall_s=time.perf_counter() - t0, finished=_now())
  save_state()
  if not writer:  # multi-host: process 0 writes; the others return what they ran
    frames = [f for f, _ in session_frames]
    trajs = [t for _, t in session_frames if t is not None]
    return SweepRun(
        trials=pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(),
        trajectories=pd.concat(trajs, ignore_index=True) if trajs else pd.DataFrame(),
        paths=[], backend=backend, ran=ran, reused=reused, wall_s=time.perf_counter() - t0,
        compile_s=compile_s, provenance={})
  return _finish(sweep, out, backend, fp, resolved, sessions + [session], csv, ran, reused,
                 time.perf_counter() - t0, compile_s, selected, jobs, extra or {})


def select_points(sweep: Sweep, points: Sequence[int] | None) -> list[int]:
  """The point ids a run covers: all, or ``points`` (checked against the sweep's ids)."""
  if points is None:
    return [p.point_id for p in sweep.points]
  ids = sorted(set(points))
  bad = [p for p in ids if isinstance(p, bool) or not isinstance(p, int)
         or not 0 <= p < len(sweep.points)]
  if bad or not ids:
    raise SweepError(f"--points: {bad or 'none given'} not point ids of sweep {sweep.name!r}; "
                     f"allowed: 0..{len(sweep.points) - 1} (comma-separated)")
  return ids


def _id_list(ids: Sequence[int]) -> str:
  return ",".join(str(i) for i in ids)


def _now() -> str:
  return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def _finish(sweep, out, backend, fp, resolved, sessions, csv, ran, reused, wall_s,
            compile_s, selected, jobs=None, extra=None) -> SweepRun:
  trials, traj = _read_parts(out)
  if trials is None:  # nothing to run (a shard without trials)
    trials = pd.DataFrame({"point_id": [], "trial": [], "point_hash": []})
  hashes = {p.point_id: point_hash(sweep, p.point_id, backend) for p in sweep.points
            if p.point_id in selected}
  ok = trials["point_hash"].eq(trials["point_id"].map(hashes)) & (trials["trial"] < sweep.trials)
  if jobs is not None:
    ok &= pd.Series([j in jobs for j in zip(trials["point_id"], trials["trial"], strict=True)],
                    index=trials.index)
  trials = (trials[ok].drop_duplicates(["point_id", "trial"], keep="first")
            .sort_values(["point_id", "trial"]).drop(columns="point_hash")
            .reset_index(drop=True))
  want = len(selected) * sweep.trials if jobs is None else len(jobs)
  got = set(zip(trials["point_id"], trials["trial"], strict=True))
  if len(trials) != want or len(got) != want:
    raise RuntimeError(f"sweep {sweep.name}: {len(got)} distinct trials on disk, expected {want}")
  if traj is None:
    traj = pd.DataFrame({c: [] for c in TRAJECTORY_COLUMNS})
  else:
    # Poses of trials run with the physics of this sweep (a --force resume may leave others).
    sel = traj["point_hash"].eq(traj["point_id"].map(hashes)) & (
        traj["trial"] < min(sweep.trajectory_trials, sweep.trials))
    if jobs is not None:
      sel &= pd.Series([j in jobs for j in zip(traj["point_id"], traj["trial"], strict=True)],
                       index=traj.index)
    traj = (traj[sel].drop_duplicates(["point_id", "trial", "t_s"])
            .sort_values(["point_id", "trial", "t_s"]).drop(columns="point_hash")
            .reset_index(drop=True))
  prov = api.provenance(
      sweep=resolved, sweep_name=sweep.name, sweep_file=sweep.source, sweep_hash=fp,
      description=sweep.description, n_trials=len(trials), n_points=len(sweep.points),
      trials_per_point=sweep.trials, n_slots=sweep.n_slots, backend=backend,
      points_run=None if len(selected) == len(sweep.points) else list(selected),
      compile_groups=len(groups(sweep)),
      wall_s=sum(s.get("wall_s", 0.0) for s in sessions),
      compile_s=sum(s.get("compile_s", 0.0) for s in sessions), sessions=sessions,
      created=_now(), **(extra or {}))
  table = out / ("trials.csv" if csv else "trials.parquet")
  other = out / ("trials.parquet" if csv else "trials.csv")
  if csv:
    with store.atomic(table) as tmp:
      trials.to_csv(tmp, index=False)
  else:
    _atomic_parquet(trials, table)
  other.unlink(missing_ok=True)  # a stale table of the other format would be read first
  _atomic_parquet(traj, out / "trajectories.parquet")
  _atomic_text(json.dumps(prov, indent=2, default=str), out / "provenance.json")
  for f in (out / PARTS).glob(INFLIGHT):  # every trial has finished: checkpoints are spent
    f.unlink(missing_ok=True)
  paths = [table, out / "trajectories.parquet", out / "provenance.json"]
  return SweepRun(trials=trials, trajectories=traj, paths=paths, backend=backend, ran=ran,
                  reused=reused, wall_s=wall_s, compile_s=compile_s, provenance=prov)


def replay(sweep: Sweep, point_id: int, trial: int, *, backend: str | None = None) -> pd.Series:
  """Runs one trial of a sweep alone (same seed, same n_slots) and returns its row.

  On mjx the trial runs as the sweep ran it: with its group's model stack (one in_axes tree) in a
  batch of max(2, devices) arenas, padded with copies. A batch of one arena compiles to a
  different program whose rounding differs (measured on CPU: path_length_m 7e-11 m vs 0).
  """
  sweep.point(point_id)
  if isinstance(trial, bool) or not isinstance(trial, int) or not 0 <= trial < sweep.trials:
    raise SweepError(f"--trial: {trial!r} is not a trial of sweep {sweep.name!r}; allowed: "
                     f"0..{sweep.trials - 1} (--trials raises the count)")
  backend = rollout.resolve_backend(sweep.backend if backend is None else backend)
  gi, group = next((i, g) for i, g in enumerate(groups(sweep)) if point_id in g.point_ids)
  size = 1 if backend == "mujoco" else max(2, n_devices(backend))
  chunk = Chunk(group=gi, jobs=[(point_id, trial)], size=size, record_every=0)
  df, _, _ = run_chunk(sweep, chunk, backend, _group_models(sweep, group))
  return df.iloc[0]


# --- command line ----------------------------------------------------------------------------

def format_value(v) -> str:
  """A sweep variable or metric for the terminal: floats to 6 significant digits (0.8544 for
  0.8544003745317531), lists of points likewise; the trials table keeps every digit."""
  if isinstance(v, (bool, np.bool_)):
    return str(bool(v))
  if isinstance(v, (float, np.floating)):
    return f"{float(v):.6g}"
  if isinstance(v, (list, tuple)):
    return "[" + ", ".join(format_value(x) for x in v) + "]"
  return str(v)


def _mean_sd(x: pd.Series, digits: int) -> str:
  if not len(x):
    return "-"
  sd = f" ± {x.std(ddof=1):.{digits}f}" if len(x) > 1 else ""
  return f"{x.mean():.{digits}f}{sd}"


def per_point_summary(sweep: Sweep, df: pd.DataFrame) -> str:
  """One line per point (never pooled over points): successes, timeouts, diverged trials, and
  mean ± sd over its successful trials of time, path efficiency and angular error."""
  lines = [f"{'point':>5}  {'succ':>9}  {'tout':>4}  {'div':>4}  {'time_s':>13}  "
           f"{'path_eff':>13}  {'ang_err_deg':>13}  varied",]
  for pid, g in df.groupby("point_id"):
    ok = g[g["status"] == "success"]
    values = sweep.points[int(pid)].values
    varied = ", ".join(f"{k}={format_value(v)}" for k, v in values.items()) or "base"
    lines.append(f"{pid:>5}  {len(ok):>4}/{len(g):<4}  {(g['status'] == 'timeout').sum():>4}  "
                 f"{(g['status'] == 'diverged').sum():>4}  {_mean_sd(ok['time_s'], 1):>13}  "
                 f"{_mean_sd(ok['path_efficiency'], 3):>13}  "
                 f"{_mean_sd(ok['angular_error_deg'], 1):>13}  {varied}")
  lines.append("means ± sd over each point's successful trials; diverged trials are excluded")
  return "\n".join(lines)
