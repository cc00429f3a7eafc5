"""Batched rollout: one arena's control step, vmapped over arenas, on MJX or CPU MuJoCo.

Both backends share the controller and metrics (pure JAX, one arena, vmapped once here):
- ``mjx``: the whole control step (controller + ``substeps`` of ``mjx.step``) is jitted, vmapped
  over arenas and scanned over time in chunks. This is the GPU path.
- ``mujoco``: MuJoCo's C engine steps the arenas on a thread pool (``mujoco.batch``); the JAX
  controller runs vmapped on the host between control steps. It is the fast path on a CPU.

A batch ends when every arena has finished (success, timeout or divergence); an arena freezes its
state and metrics when it finishes. Each arena's randomness comes from its own trial seed, so a
trial gives the same result alone as inside a batch.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import mujoco
import mujoco.batch
import numpy as np

from mjx_swarm import config, controller, metrics, scene, sensing
from mjx_swarm import params as params_lib


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Carry:
  """What a control step carries for one arena (physics lives apart on the mujoco backend)."""

  cs: controller.ControllerState
  m: metrics.Metrics
  overflow: jax.Array  # () int32, control steps whose last physics step filled the contact budget
  goal_s: jax.Array  # () m, how far the moving goal has come along its waypoints


def split_qpos(qpos: jax.Array, n_slots: int):
  """Robot poses (n_slots, 3), object pose (3,) and object height [m] from qpos."""
  robot = qpos[: 3 * n_slots].reshape(n_slots, 3)
  o = qpos[3 * n_slots: 3 * n_slots + 7]
  w, x, y, z = o[3], o[4], o[5], o[6]
  yaw = jnp.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
  return robot, jnp.stack([o[0], o[1], yaw]), o[2]


def control_step(p: params_lib.Params, static: params_lib.Static, carry: Carry,
                 qpos: jax.Array, qvel: jax.Array):
  """Metrics at the current state, then the controller. One arena.

  Returns:
    (ctrl (3 n_slots,), new carry). ctrl is zero once the arena has finished.
  """
  robot, obj, obj_z = split_qpos(qpos, static.n_slots)
  finite = jnp.all(jnp.isfinite(qpos)) & jnp.all(jnp.isfinite(qvel))
  m = metrics.update(p, static, carry.m, obj, obj_z, robot, finite)  # against the final goal
  safe_robot = jnp.where(jnp.isfinite(robot), robot, 0.0)
  safe_obj = jnp.where(jnp.isfinite(obj), obj, 0.0)
  sense_p, goal_s = p, carry.goal_s
  if static.n_waypoints:  # robots sense the moving goal where it is now
    goal_now = sensing.point_on_path(p.waypoints, carry.goal_s)
    sense_p = dataclasses.replace(p, goal_xy=goal_now)
    go = jnp.linalg.norm(safe_obj[:2] - goal_now) <= p.goal_wait
    goal_s = jnp.where(go, carry.goal_s + p.goal_speed * p.control_dt, carry.goal_s)
    goal_s = jnp.minimum(goal_s, sensing.path_length(p.waypoints))
  cs = carry.cs
  if static.faults:
    cs = controller.update_faults(cs, safe_robot, m.steps * p.control_dt)
  obs = controller.observe(sense_p, static, safe_robot, safe_obj)
  if static.noise:
    obs = controller.add_noise(p, obs, cs.key, safe_robot)
  if static.faults:
    obs = controller.blind(p, cs, obs, safe_robot)
  v, w, cs = controller.policy(static)(sense_p, safe_robot, obs, cs)
  if static.faults:
    halt = controller.stopped(p, cs)
    v, w = jnp.where(halt, 0.0, v), jnp.where(halt, 0.0, w)
    m = dataclasses.replace(m, n_failed=jnp.where(
        m.done, m.n_failed, jnp.sum(cs.failed).astype(jnp.int32)))
  m = metrics.count_behaviours(p, m, cs.behaviour)
  live = ~m.done
  ctrl = jnp.stack([v, jnp.zeros_like(v), w], axis=1).reshape(-1) * live
  cs = jax.tree_util.tree_map(lambda new, old: jnp.where(live, new, old), cs, carry.cs)
  goal_s = jnp.where(live, goal_s, carry.goal_s)
  return ctrl, Carry(cs=cs, m=m, goal_s=goal_s, overflow=carry.overflow)


def hold_stopped(mask, pose, qpos, qvel, xp=jnp):
  """Holds robots stopped by a fault where they failed, as static obstacles.

  Applied after every physics substep on both backends, so a stopped robot's pose never changes
  whatever pushes it: within a substep it is a heavy body, and then it is put back, at rest.

  Args:
    mask: (..., n_slots) bool, the stopped robots (``controller.stopped``).
    pose: (..., n_slots, 3) their poses at the failure.
    qpos, qvel: (..., nq), (..., nv); robots are the first 3 n_slots coordinates of each.
    xp: jax.numpy or numpy.

  Returns:
    (qpos, qvel).
  """
  n3 = 3 * mask.shape[-1]
  m3 = xp.repeat(mask, 3, axis=-1)
  q = xp.where(m3, pose.reshape(pose.shape[:-2] + (n3,)).astype(qpos.dtype), qpos[..., :n3])
  v = xp.where(m3, xp.zeros((), qvel.dtype), qvel[..., :n3])
  return (xp.concatenate([q, qpos[..., n3:]], axis=-1),
          xp.concatenate([v, qvel[..., n3:]], axis=-1))


def record_frame(static: params_lib.Static, carry: Carry, qpos: jax.Array):
  """What the renderer needs of one arena at one control step."""
  robot, obj, _ = split_qpos(qpos, static.n_slots)
  return dict(robot_pose=robot, obj_pose=obj, behaviour=carry.cs.behaviour,
              done=carry.m.done, path_len=carry.m.path_len, ang_err=carry.m.ang_err,
              steps=carry.m.steps, failed=carry.cs.failed, goal_s=carry.goal_s)


@dataclasses.dataclass
class Result:
  """Outcome of a batch: per-arena metric columns, an optional recording, and timings."""

  table: dict[str, np.ndarray]
  recording: dict[str, np.ndarray] | None  # (n_frames, n_arenas, ...) arrays
  compile_s: float
  wall_s: float
  backend: str
  n_control_steps: int


def trial_seed(seed: int, *ids: int) -> int:
  """A 32-bit trial seed derived from (seed, point, trial...), independent of batching."""
  return int(np.random.SeedSequence([seed, *ids]).generate_state(1)[0])


def resolve_backend(backend: str) -> str:
  if backend not in config.BACKENDS:
    raise config.ScenarioError(f"backend: {backend!r} is not one of {list(config.BACKENDS)}")
  if backend == "auto":
    return "mjx" if jax.default_backend() != "cpu" else "mujoco"
  return backend


@dataclasses.dataclass
class Prepared:
  """A batch ready to run: static config, stacked params, models and initial states."""

  static: params_lib.Static
  params: params_lib.Params  # numpy, (n_arenas, ...)
  models: list[mujoco.MjModel]  # one per distinct scenario
  model_index: np.ndarray  # (n_arenas,) int, which model each arena uses
  qpos0: np.ndarray  # (n_arenas, nq)
  keys: np.ndarray  # (n_arenas, 2) uint32 raw PRNG keys


def prepare(scenarios: Sequence[config.Scenario], seeds: Sequence[int],
            n_slots: int | None = None) -> Prepared:
  """Builds models, parameters and initial states for one arena per (scenario, seed)."""
  if len(scenarios) != len(seeds) or not scenarios:
    raise ValueError("need one seed per scenario, and at least one arena")
  n_slots = max(s.n_robots for s in scenarios) if n_slots is None else n_slots
  n_slots = max(n_slots, 1)
  statics = {params_lib.static_of(s, n_slots) for s in scenarios}
  if len(statics) != 1:
    raise ValueError(f"one batch needs one static configuration, got {statics}")
  unique: dict[config.Scenario, int] = {}
  for s in scenarios:
    unique.setdefault(s, len(unique))
  models = [scene.build_model(s, n_slots) for s in unique]
  index = np.array([unique[s] for s in scenarios])
  qpos0 = np.stack([scene.initial_qpos(s, n_slots, np.random.default_rng(sd))
                    for s, sd in zip(scenarios, seeds, strict=True)])
  keys = np.stack([np.asarray(jax.random.key_data(jax.random.PRNGKey(sd))) for sd in seeds])
  per_model = [params_lib.params_of(s) for s in unique]
  p = params_lib.stack([per_model[i] for i in index])
  return Prepared(static=statics.pop(), params=p, models=models, model_index=index,
                  qpos0=qpos0, keys=keys)


def _init_carry(prep: Prepared, static: params_lib.Static) -> Carry:
  def one(key, qpos, p):
    _, obj, _ = split_qpos(qpos, static.n_slots)
    return Carry(cs=controller.init_state(static.n_slots, key, p), m=metrics.init(obj),
                 goal_s=jnp.zeros((), jnp.float32), overflow=jnp.array(0, jnp.int32))
  return jax.vmap(one)(jnp.asarray(prep.keys), jnp.asarray(prep.qpos0, jnp.float32),
                       params_lib.to_device(prep.params))


def run(prep: Prepared, *, backend: str = "auto", record_every: int = 0,
        chunk_steps: int = 100, progress: Callable[[int, int], None] | None = None) -> Result:
  """Runs every arena of a prepared batch to success, timeout or divergence.

  Args:
    prep: from ``prepare``.
    backend: "mjx", "mujoco" or "auto" (mjx on an accelerator, mujoco on a CPU).
    record_every: record a frame every this many control steps (0: no recording).
    chunk_steps: control steps per jitted chunk (mjx) between progress checks.
    progress: called as progress(n_done, n_arenas) after each chunk.

  Returns:
    A ``Result``.
  """
  backend = resolve_backend(backend)
  fn = _run_mjx if backend == "mjx" else _run_mujoco
  return fn(prep, record_every=record_every, chunk_steps=chunk_steps, progress=progress)


def _finish(prep, carry, frames, compile_s, t0, backend):
  table = metrics.to_table(carry.m, prep.params)
  table["contact_overflow_steps"] = np.asarray(carry.overflow).astype(np.int64)
  rec = None
  if frames:
    rec = {k: np.stack([f[k] for f in frames]) for k in frames[0]}
  return Result(table=table, recording=rec, compile_s=compile_s,
                wall_s=time.perf_counter() - t0, backend=backend,
                n_control_steps=int(np.max(np.asarray(carry.m.steps))))


class MujocoStepper:
  """Steps a prepared batch on the CPU engine, one control step at a time.

  ``run`` uses it to go to the end; the live UI uses it to advance a few steps per frame.

  The JAX controller runs on the batch padded to a multiple of ``LANES`` arenas (copies of the
  first): XLA's CPU kernels evaluate transcendental functions in SIMD lanes and the leftover
  elements by another code path, whose last-bit differences would make a trial depend on the
  size of its batch. Padded, every arena takes the SIMD path, so a replayed trial is identical.
  """

  LANES = 16

  def __init__(self, prep: Prepared):
    self.prep, self.static = prep, prep.static
    self.t0 = time.perf_counter()
    n = len(prep.model_index)
    self.batch = mujoco.batch.Batch(prep.models[0], nsim=n,
                                    nthread=min(n, os.cpu_count() or 1))
    if len(prep.models) > 1:
      self.batch.set_models([prep.models[i] for i in prep.model_index])
    self.qpos, self.qvel = self.batch.bind("qpos"), self.batch.bind("qvel")
    self.ctrl = self.batch.bind("ctrl")
    self.qpos[:] = prep.qpos0
    self.qvel[:] = 0.0
    self.n = n
    self._pad = np.concatenate([np.arange(n), np.zeros((-n) % self.LANES, int)])
    padded = dataclasses.replace(
        prep, params=jax.tree_util.tree_map(lambda x: np.asarray(x)[self._pad], prep.params),
        keys=prep.keys[self._pad], qpos0=prep.qpos0[self._pad])
    self.params = params_lib.to_device(padded.params)
    static = self.static
    self._step = jax.jit(jax.vmap(lambda p, c, q, v: control_step(p, static, c, q, v)))
    self._frame = jax.jit(jax.vmap(lambda c, q: record_frame(static, c, q)))
    self._carry = _init_carry(padded, static)
    tc = time.perf_counter()
    self._control()  # compiles; the carry it returns is discarded
    self.compile_s = time.perf_counter() - tc
    self.n_steps = 0

  def _substeps(self, live, nstep):
    try:
      self.batch.step(ids=live, nstep=nstep)
    except mujoco.batch.SimulationError:
      # The engine gave up on an arena (it would reset it): poison its state so that the
      # metrics record the divergence instead of a silent restart.
      bad = [i for i in live if self.batch.error(int(i))]
      self.qpos[bad] = np.nan

  def _control(self):
    q = jnp.asarray(self.qpos[self._pad], jnp.float32)
    v = jnp.asarray(self.qvel[self._pad], jnp.float32)
    return self._step(self.params, self._carry, q, v)

  @property
  def carry(self) -> Carry:
    """Controller state and metrics of the batch's arenas (without the padding)."""
    return jax.tree_util.tree_map(lambda x: x[: self.n], self._carry)

  @property
  def done(self) -> np.ndarray:
    return np.asarray(self.carry.m.done)

  def frame(self) -> dict[str, np.ndarray]:
    """The current state of every arena, as ``record_frame`` gives it."""
    return jax.tree_util.tree_map(np.asarray, self._frame(self.carry, jnp.asarray(self.qpos)))

  def advance(self) -> bool:
    """One control step of every live arena. Returns whether every arena has finished."""
    u, self._carry = self._control()
    done = self.done
    if done.all():
      return True
    self.ctrl[:] = np.asarray(u)[: self.n]
    live = np.flatnonzero(~done)
    if self.static.faults:  # stopped robots are held after every substep
      cs = self.carry.cs
      mask = np.asarray(jax.vmap(controller.stopped)(self.params, self._carry.cs))[: self.n]
      pose = np.asarray(cs.fail_pose)
      for _ in range(self.static.substeps):
        self._substeps(live, 1)
        self.qpos[:], self.qvel[:] = hold_stopped(mask, pose, self.qpos, self.qvel, xp=np)
    else:
      self._substeps(live, self.static.substeps)
    self.n_steps += 1
    return False


def _run_mujoco(prep: Prepared, *, record_every, chunk_steps, progress) -> Result:
  del chunk_steps
  st = MujocoStepper(prep)
  n = len(prep.model_index)
  frames = []
  while True:
    if record_every and st.n_steps % record_every == 0:
      frames.append(st.frame())
    finished = st.advance()
    if finished:
      if record_every:
        frames.append(st.frame())
      break
    if progress and st.n_steps % 50 == 0:
      progress(int(st.done.sum()), n)
  if progress:
    progress(n, n)
  return _finish(prep, st.carry, frames, st.compile_s, st.t0, "mujoco")


def batched_mjx_model(models: Sequence[mujoco.MjModel], index: np.ndarray):
  """One mjx.Model for many arenas, and its vmap in_axes tree.

  Leaves that differ between the models (masses, sizes, friction, parked slots...) are stacked
  and gathered per arena (in_axes 0); the rest are shared (in_axes None). Models must share one
  structure, which ``prepare`` guarantees by building them from one static configuration.
  """
  from mujoco import mjx

  mx = [mjx.put_model(m) for m in models]
  leaves0, treedef = jax.tree_util.tree_flatten(mx[0])
  others = [jax.tree_util.tree_flatten(x) for x in mx[1:]]
  for _, td in others:
    if td != treedef:
      raise ValueError("models of one batch differ in structure; split the batch by shape")
  leaves, axes = [], []
  for i, leaf in enumerate(leaves0):
    vals = [leaf] + [o[0][i] for o in others]
    same = all(v.shape == leaf.shape and np.array_equal(np.asarray(v), np.asarray(leaf))
               for v in vals[1:])
    if same:
      leaves.append(leaf)
      axes.append(None)
    else:
      leaves.append(jnp.stack(vals)[jnp.asarray(index)])
      axes.append(0)
  return (jax.tree_util.tree_unflatten(treedef, leaves),
          jax.tree_util.tree_unflatten(treedef, axes))


def mjx_setup(prep: Prepared):
  """One-device MJX inputs of a prepared batch.

  Returns:
    (batched mjx.Model, its in_axes tree, device params, initial (data, carry) state).
  """
  from mujoco import mjx

  model, axes = batched_mjx_model(prep.models, prep.model_index)
  data = jax.jit(jax.vmap(lambda m, q: mjx.make_data(m).replace(qpos=q), in_axes=(axes, 0)))(
      model, jnp.asarray(prep.qpos0, jnp.float32))
  return model, axes, params_lib.to_device(prep.params), (data, _init_carry(prep, prep.static))


def unroll_default() -> bool:
  """The stock solver loops: unrolled, a 20-robot step ran 1.2x faster at 64 arenas on an H200
  but took 381 s to compile instead of 27 (BENCHMARKS.md), so unrolling is opt-in."""
  return False


def make_mjx_chunk(static: params_lib.Static, model_axes, n_steps: int, record_every: int,
                   mesh=None, unroll: bool | None = None):
  """A jitted function advancing every arena by ``n_steps`` control steps.

  With a ``mesh`` (a 1-D ``jax.sharding.Mesh`` with axis "arena"), the arena axis of the params,
  the state, the per-arena model leaves (in_axes 0) and the recorded frames is sharded over the
  mesh's devices, and the shared model leaves are replicated. Arenas never talk to each other,
  so the partitioned program needs no communication.

  ``unroll`` (default off: ``unroll_default``) traces ``mjx.step`` with the solver's loops
  unrolled (``mjx_swarm.unrolled``): the same function, fewer launches per physics step, a much
  longer compile.
  """
  from mujoco import mjx

  from mjx_swarm import unrolled
  unroll = unroll_default() if unroll is None else unroll

  def arena_step(model, p, state):
    data, carry = state
    u, carry = control_step(p, static, carry, data.qpos, data.qvel)
    if static.faults:  # stopped robots are held after every substep
      mask, pose = controller.stopped(p, carry.cs), carry.cs.fail_pose

      def substep(_, d):
        d = mjx.step(model, d)
        qpos, qvel = hold_stopped(mask, pose, d.qpos, d.qvel)
        return d.replace(qpos=qpos, qvel=qvel)
    else:
      substep = lambda _, d: mjx.step(model, d)
    stepped = jax.lax.fori_loop(0, static.substeps, substep, data.replace(ctrl=u))
    data = jax.tree_util.tree_map(lambda a, b: jnp.where(carry.m.done, a, b), data, stepped)
    # Every one of the budget's contacts touching: more may have touched and been dropped.
    dist = stepped._impl.contact.dist
    full = (dist.shape[0] >= static.contact_budget) & jnp.all(dist < 0) & ~carry.m.done
    carry = dataclasses.replace(carry, overflow=carry.overflow + full.astype(jnp.int32))
    return data, carry

  batched = jax.vmap(arena_step, in_axes=(model_axes, 0, 0))
  frame = jax.vmap(lambda c, q: record_frame(static, c, q))

  def chunk(model, p, state):
    def body(state, k):
      out = frame(state[1], state[0].qpos) if record_every else None
      return batched(model, p, state), out
    with unrolled.solver(unroll):
      return jax.lax.scan(body, state, jnp.arange(n_steps))

  if mesh is None:
    return jax.jit(chunk, donate_argnums=(2,))
  from jax.sharding import NamedSharding
  from jax.sharding import PartitionSpec as P
  arena, shared = NamedSharding(mesh, P("arena")), NamedSharding(mesh, P())
  model_sharding = jax.tree_util.tree_map(lambda a: shared if a is None else arena, model_axes,
                                          is_leaf=lambda a: a is None)
  frames = NamedSharding(mesh, P(None, "arena")) if record_every else None
  return jax.jit(chunk, donate_argnums=(2,), in_shardings=(model_sharding, arena, arena),
                 out_shardings=(arena, frames))


def _run_mjx(prep: Prepared, *, record_every, chunk_steps, progress) -> Result:
  """The mjx path. With several devices, the arena axis is sharded over all of them.

  The arena count is padded to a multiple of the device count with copies of the first arenas,
  which are dropped from the results. Every arena computes exactly what it would on one device.
  Inputs are built with ``jax.make_array_from_callback`` from host data and outputs gathered with
  ``process_allgather``, so the same code runs after ``jax.distributed.initialize()`` on several
  hosts (each host prepares the same batch).
  """
  from mujoco import mjx

  static = prep.static
  t0 = time.perf_counter()
  n = len(prep.model_index)
  devices = jax.devices()
  mesh = None
  if len(devices) > 1:
    from jax.sharding import Mesh, NamedSharding
    from jax.sharding import PartitionSpec as P
    mesh = Mesh(np.asarray(devices), ("arena",))
    idx = np.concatenate([np.arange(n), np.arange(-n % len(devices)) % n])
    run_prep = dataclasses.replace(
        prep, params=jax.tree_util.tree_map(lambda x: np.asarray(x)[idx], prep.params),
        model_index=prep.model_index[idx], qpos0=prep.qpos0[idx], keys=prep.keys[idx])
    arena, shared = NamedSharding(mesh, P("arena")), NamedSharding(mesh, P())

    def put(tree, sharding):
      def one(x, s):
        if not hasattr(x, "shape"):
          return x
        h = np.asarray(x)
        return jax.make_array_from_callback(h.shape, s, lambda i: h[i])
      if isinstance(sharding, NamedSharding):
        return jax.tree_util.tree_map(lambda x: one(x, sharding), tree)
      return jax.tree_util.tree_map(one, tree, sharding)

    def host(x):
      if x is None or getattr(x, "is_fully_addressable", True):
        return None if x is None else np.asarray(x)
      from jax.experimental import multihost_utils
      return np.asarray(multihost_utils.process_allgather(x, tiled=True))
  else:
    run_prep = prep

    def put(tree, _sharding):
      return tree

    def host(x):
      return None if x is None else np.asarray(x)

  model, axes = batched_mjx_model(run_prep.models, run_prep.model_index)
  if mesh is not None:
    model = put(model, jax.tree_util.tree_map(lambda a: shared if a is None else arena, axes,
                                              is_leaf=lambda a: a is None))
    p = put(run_prep.params, arena)
  else:
    p = params_lib.to_device(run_prep.params)

  def init_data(m, qpos):
    return mjx.make_data(m).replace(qpos=qpos)
  qpos0 = put(np.asarray(run_prep.qpos0, np.float32), arena) if mesh is not None else (
      jnp.asarray(run_prep.qpos0, jnp.float32))
  data = jax.jit(jax.vmap(init_data, in_axes=(axes, 0)))(model, qpos0)
  carry0 = _init_carry(run_prep, static)
  if mesh is not None:
    carry0 = put(jax.tree_util.tree_map(np.asarray, carry0), arena)
    data = jax.jit(lambda d: d, out_shardings=arena)(data)
  state = (data, carry0)
  chunk = make_mjx_chunk(static, axes, chunk_steps, record_every, mesh)
  tc = time.perf_counter()
  compiled = chunk.lower(model, p, state).compile()
  compile_s = time.perf_counter() - tc
  frames = []
  while True:
    state, out = compiled(model, p, state)
    if record_every:
      out = jax.tree_util.tree_map(lambda x: host(x)[:, :n], out)
      for k in range(0, chunk_steps, record_every):
        frames.append({key: v[k] for key, v in out.items()})
    done = host(state[1].m.done)[:n]
    if progress:
      progress(int(done.sum()), n)
    if done.all():
      break
  carry = jax.tree_util.tree_map(lambda x: host(x)[:n], state[1])
  return _finish(prep, carry, frames, compile_s, t0, "mjx")
