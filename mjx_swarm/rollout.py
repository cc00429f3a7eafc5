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
import signal
import threading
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


def _one_carry(static: params_lib.Static, key, qpos, p) -> Carry:
  """The initial carry of one arena."""
  _, obj, _ = split_qpos(qpos, static.n_slots)
  return Carry(cs=controller.init_state(static.n_slots, key, p), m=metrics.init(obj),
               goal_s=jnp.zeros((), jnp.float32), overflow=jnp.array(0, jnp.int32))


def _select(mask: jax.Array, new: jax.Array, old: jax.Array) -> jax.Array:
  """``new`` in the arenas (leading axis) where ``mask``, ``old`` elsewhere."""
  return jnp.where(mask.reshape(mask.shape + (1,) * (old.ndim - 1)), new, old)


def _init_carry(prep: Prepared, static: params_lib.Static) -> Carry:
  return jax.vmap(lambda k, q, p: _one_carry(static, k, q, p))(
      jnp.asarray(prep.keys), jnp.asarray(prep.qpos0, jnp.float32),
      params_lib.to_device(prep.params))


def run(prep: Prepared, *, backend: str = "auto", record_every: int = 0,
        chunk_steps: int = 100, progress: Callable[[int, int], None] | None = None,
        pool: int | None = None,
        on_finished: Callable[[np.ndarray, dict[str, np.ndarray]], None] | None = None,
        record_arenas: int | None = None, resume: dict | None = None,
        on_interrupt: Callable[[np.ndarray, dict], None] | None = None) -> Result:
  """Runs every trial (arena) of a prepared batch to success, timeout or divergence.

  Args:
    prep: from ``prepare``.
    backend: "mjx", "mujoco" or "auto" (mjx on an accelerator, mujoco on a CPU).
    record_every: record a frame every this many control steps (0: no recording).
    chunk_steps: control steps per jitted chunk (mjx) between progress checks.
    progress: called as progress(n_done, n_arenas) after each chunk.
    pool: arena slots stepped at once, default all. With fewer slots than trials, a slot
      whose trial has finished takes the next waiting trial (mjx: ``make_refill``; mujoco:
      ``MujocoStepper.refill``), so that the device steps live trials
      instead of finished ones: trial lengths vary from seconds to the timeout. A trial's
      result does not depend on the pool (``tests/test_rollout.py``).
    on_finished: called as on_finished(indices, table) with the indices of trials that have
      just finished and their metric columns (after each chunk of a pool; mujoco without a
      pool: at the end).
    resume, on_interrupt: continue trials from a checkpoint taken at an interrupt: the
      physics integration state and the controller carry of each (``_run_mujoco_pool``,
      ``_run_mjx``).
    record_arenas: record only the first that many trials (default: all). In a pool they
      start in the first slots; a recorded trial's frames after its end repeat its last frame,
      as a finished arena's do.

  Returns:
    A ``Result``, its table in the order of ``prep``'s arenas.
  """
  backend = resolve_backend(backend)
  if backend == "mjx":
    return _run_mjx(prep, record_every=record_every, chunk_steps=chunk_steps,
                    progress=progress, pool=pool, on_finished=on_finished,
                    record_arenas=record_arenas, resume=resume, on_interrupt=on_interrupt)
  n = len(prep.model_index)
  if pool is not None:  # a pool also when it holds every trial: it reports and checkpoints
    pool = min(int(pool), n)
    n_rec = 0 if not record_every else (n if record_arenas is None else int(record_arenas))
    if n_rec > pool:
      raise ValueError(f"record_arenas: {n_rec} recorded trials need a slot each from the "
                       f"start; allowed: at most the pool, {pool}")
    return _run_mujoco_pool(prep, pool, progress=progress, on_finished=on_finished,
                            record_every=record_every, n_rec=n_rec, resume=resume,
                            on_interrupt=on_interrupt)
  res = _run_mujoco(prep, record_every=record_every, progress=progress)
  if on_finished is not None:
    on_finished(np.arange(len(prep.model_index)), res.table)
  return res


def _table(m: metrics.Metrics, overflow, p: params_lib.Params) -> dict[str, np.ndarray]:
  table = metrics.to_table(m, p)
  table["contact_overflow_steps"] = np.asarray(overflow).astype(np.int64)
  return table


def _finish(prep, carry, frames, compile_s, t0, backend):
  table = _table(carry.m, carry.overflow, prep.params)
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
    # What refill needs of each slot's trial: its params, raw key, start pose and model.
    self._host = dict(params=jax.tree_util.tree_map(np.array, prep.params),
                      keys=np.array(prep.keys), qpos0=np.array(prep.qpos0),
                      model=np.array(prep.model_index))
    static = self.static
    self._step = jax.jit(jax.vmap(lambda p, c, q, v: control_step(p, static, c, q, v)))
    self._fresh = jax.jit(
        lambda carry, keys, qpos, p, mask: jax.tree_util.tree_map(
            lambda new, old: _select(mask, new, old),
            jax.vmap(lambda k, q, pp: _one_carry(static, k, q, pp))(keys, qpos, p), carry))
    self._frame = jax.jit(jax.vmap(lambda c, q: record_frame(static, c, q)))
    self._carry = _init_carry(padded, static)
    tc = time.perf_counter()
    self._control()  # compiles; the carry it returns is discarded
    self.compile_s = time.perf_counter() - tc
    self.n_steps = 0

  def refill(self, slots: np.ndarray, source: Prepared, ids: np.ndarray) -> None:
    """Slots ``slots`` start trials ``ids`` of ``source`` (a batch of the same models and
    static configuration) from their beginning: model, physics state, params and controller
    carry become those of a batch that starts with them."""
    slots, ids = np.asarray(slots), np.asarray(ids)
    h = self._host
    self.batch.reset(ids=slots, stage=mujoco.mjtStage.mjSTAGE_NONE)
    for key in ("keys", "qpos0"):
      h[key][slots] = getattr(source, key)[ids]
    jax.tree_util.tree_map(lambda dst, src: dst.__setitem__(slots, np.asarray(src)[ids]),
                           h["params"], source.params)
    if len(self.prep.models) > 1:
      h["model"][slots] = source.model_index[ids]
      self.batch.set_models([self.prep.models[i] for i in h["model"]])
    self.qpos[slots] = h["qpos0"][slots]
    self.qvel[slots] = 0.0
    pad = self._pad
    self.params = params_lib.to_device(jax.tree_util.tree_map(lambda x: x[pad], h["params"]))
    self._carry = self._fresh(self._carry, jnp.asarray(h["keys"][pad]),
                              jnp.asarray(h["qpos0"][pad], jnp.float32), self.params,
                              jnp.asarray(np.isin(pad, slots)))

  # MuJoCo's integration state (mjSTATE_INTEGRATION): what the next step depends on.
  STATE_FIELDS = ("time", "qpos", "qvel", "act", "qacc_warmstart", "ctrl", "qfrc_applied",
                  "xfrc_applied", "eq_active", "mocap_pos", "mocap_quat", "userdata",
                  "plugin_state", "history")

  def checkpoint(self, slots: np.ndarray) -> dict:
    """The slots' whole state between control steps: the engine's integration state and the
    controller carry (numpy), from which ``restore`` continues them exactly."""
    slots = np.asarray(slots)
    return dict(physics={f: np.array(self.batch.bind(f)[slots]) for f in self.STATE_FIELDS},
                carry=jax.tree_util.tree_map(lambda x: np.asarray(x)[slots], self._carry))

  def restore(self, slots: np.ndarray, source: Prepared, ids: np.ndarray, saved: dict) -> None:
    """Slots ``slots`` continue trials ``ids`` of ``source`` from ``checkpoint`` rows."""
    slots = np.asarray(slots)
    self.refill(slots, source, ids)
    for f, v in saved["physics"].items():
      self.batch.bind(f)[slots] = v
    pos = [np.flatnonzero(self._pad == k) for k in slots]  # a slot and its padding copies
    rows = np.concatenate(pos)
    src = np.concatenate([np.full(len(q), i) for i, q in enumerate(pos)])
    carry = jax.tree_util.tree_map(np.array, self._carry)
    jax.tree_util.tree_map(lambda dst, v: dst.__setitem__(rows, np.asarray(v)[src]), carry,
                           saved["carry"])
    self._carry = jax.tree_util.tree_map(jnp.asarray, carry)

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
    return np.asarray(self._carry.m.done)[: self.n]  # one transfer, no per-leaf slicing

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


def _run_mujoco(prep: Prepared, *, record_every, progress) -> Result:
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


REFILL_EVERY = 10  # mujoco pool: control steps between refills


def checkpoint_to_arrays(saved: dict) -> dict[str, np.ndarray]:
  """A ``MujocoStepper.checkpoint`` as flat named arrays (for ``np.savez``)."""
  out = {f"physics.{k}": v for k, v in saved["physics"].items()}
  for i, leaf in enumerate(jax.tree_util.tree_leaves(saved["carry"])):
    out[f"carry.{i}"] = np.asarray(leaf)
  return out


def checkpoint_from_arrays(arrays, prep: Prepared) -> dict:
  """The inverse of ``checkpoint_to_arrays``, for trials of ``prep``'s static configuration.

  Raises:
    ValueError: the arrays do not fit this code's carry (saved by another version).
  """
  one = dataclasses.replace(prep, params=_take(prep.params, [0]), keys=prep.keys[:1],
                            qpos0=prep.qpos0[:1], model_index=prep.model_index[:1])
  template = jax.tree_util.tree_map(np.asarray, _init_carry(one, prep.static))
  leaves, treedef = jax.tree_util.tree_flatten(template)
  keys = sorted((k for k in arrays if k.startswith("carry.")), key=lambda k: int(k[6:]))
  saved = [np.asarray(arrays[k]) for k in keys]
  if len(saved) != len(leaves) or any(
      a.shape[1:] != t.shape[1:] or a.dtype != t.dtype for a, t in zip(saved, leaves,
                                                                        strict=True)):
    raise ValueError("checkpoint: its controller state does not match this version's")
  physics = {k[8:]: np.asarray(arrays[k]) for k in arrays if k.startswith("physics.")}
  if set(physics) != set(MujocoStepper.STATE_FIELDS):
    raise ValueError("checkpoint: its engine state fields do not match this version's")
  return dict(physics=physics, carry=jax.tree_util.tree_unflatten(treedef, saved))


class _SafePoints:
  """Ctrl-C (and a SIGTERM handler that raises it) during a control step takes effect at the
  next ``check``, between control steps, so that a checkpoint sees a consistent state. Main
  thread only; other threads stop at their own checks (``progress`` raising)."""

  def __enter__(self):
    self.pending, self.old = False, {}
    if threading.current_thread() is threading.main_thread():
      for sig in (signal.SIGINT, signal.SIGTERM):
        prev = signal.getsignal(sig)
        if callable(prev):  # a Python handler (Ctrl-C's raises KeyboardInterrupt)
          self.old[sig] = prev
          signal.signal(sig, self._defer)
    return self

  def _defer(self, _signum, _frame):
    self.pending = True

  def check(self):
    if self.pending:
      self.pending = False
      raise KeyboardInterrupt

  def __exit__(self, *exc):
    for sig, prev in self.old.items():
      signal.signal(sig, prev)
    return False


class _Slots:
  """Which trial each slot of a pool runs, and the results of the trials that have ended.

  Shared by both backends' pools. Slot i starts with trial i (slots past the last trial hold
  copies, -1 here); the first ``n_rec`` trials are recorded, and once one has ended its last
  frame stands for it in later frames (its slot then holds other trials).
  """

  def __init__(self, prep: Prepared, size: int, n_rec: int, on_finished):
    self.prep, self.n_rec, self.on_finished = prep, n_rec, on_finished
    self.n = len(prep.model_index)
    self.trial = np.where(np.arange(size) < self.n, np.arange(size), -1)
    self.waiting = min(size, self.n)  # the next trial to start
    self.columns: dict[str, np.ndarray] = {}
    self.finished = self.max_steps = 0
    self.ended_rec = np.zeros(n_rec, bool)
    self.final: dict[str, np.ndarray] = {}

  def collect(self, done: np.ndarray, metrics_of, frame_of) -> np.ndarray:
    """Records the trials whose slots are ``done`` and reports them; returns those slots.

    ``metrics_of(slots)`` gives their (Metrics, overflow) on the host; ``frame_of()`` the
    current frames of the recorded slots (called only when a recorded trial has ended).
    """
    ended = np.flatnonzero(done & (self.trial >= 0))
    if not ended.size:
      return ended
    ids = self.trial[ended]
    m, overflow = metrics_of(ended)
    table = _table(m, overflow, _take(self.prep.params, ids))
    for k, v in table.items():
      if k not in self.columns:
        self.columns[k] = np.empty((self.n,) + v.shape[1:], v.dtype)
      self.columns[k][ids] = v
    self.max_steps = max(self.max_steps, int(np.max(m.steps)))
    self.finished += ended.size
    newly = ended[ended < self.n_rec]
    newly = newly[~self.ended_rec[newly]]
    if newly.size:  # their last frames, before their slots are refilled
      for k, v in frame_of().items():
        self.final.setdefault(k, v.copy())[newly] = v[newly]
      self.ended_rec[newly] = True
    self.trial[ended] = -1
    if self.on_finished is not None:
      self.on_finished(ids, table)
    return ended

  def assign(self, ended: np.ndarray) -> np.ndarray:
    """Gives waiting trials to the slots ``ended``; returns the slots that got one."""
    new = ended[: max(0, min(ended.size, self.n - self.waiting))]
    self.trial[new] = np.arange(self.waiting, self.waiting + new.size)
    self.waiting += new.size
    return new

  def frame(self, f: dict) -> dict:
    """A frame of the recorded slots, with the ended recorded trials' last frames."""
    f = {k: v.copy() for k, v in f.items()}
    if self.ended_rec.any():
      for k in f:
        f[k][self.ended_rec] = self.final[k][self.ended_rec]
    return f

  @property
  def live(self) -> np.ndarray:
    """Slots running a trial that is not recorded (what a checkpoint holds)."""
    return np.flatnonzero(self.trial >= self.n_rec)

  @property
  def all_done(self) -> bool:
    return bool((self.trial < 0).all())

  def result(self, frames, compile_s, t0, backend) -> Result:
    rec = {k: np.stack([f[k] for f in frames]) for k in frames[0]} if frames else None
    return Result(table=self.columns, recording=rec, compile_s=compile_s,
                  wall_s=time.perf_counter() - t0, backend=backend,
                  n_control_steps=self.max_steps)


def _run_mujoco_pool(prep: Prepared, pool: int, *, progress, on_finished, record_every=0,
                     n_rec=0, resume=None, on_interrupt=None) -> Result:
  """The C engine with ``pool`` slots: every ``REFILL_EVERY`` control steps, slots whose trial
  has ended start the next waiting trials (``MujocoStepper.refill``). The first ``n_rec``
  trials, in the first slots, are recorded every ``record_every`` control steps.

  ``resume`` (dict(ids, saved)) continues trials ``ids`` (which start in slots ``ids``) from a
  ``MujocoStepper.checkpoint``. On an interrupt, the trials that have ended go to
  ``on_finished``, and the live ones (not recorded) to ``on_interrupt(ids, checkpoint)``.
  """
  first = np.arange(pool)
  st = MujocoStepper(dataclasses.replace(
      prep, params=_take(prep.params, first), model_index=prep.model_index[first],
      qpos0=prep.qpos0[first], keys=prep.keys[first]))
  if resume is not None and len(resume["ids"]):
    ids = np.asarray(resume["ids"])
    if ids.max() >= pool:
      raise ValueError("resume: the trials to continue must start in the first slots")
    st.restore(ids, prep, ids, resume["saved"])
  slots = _Slots(prep, pool, n_rec, on_finished)
  frames = []

  def metrics_of(idx):
    return _take(jax.tree_util.tree_map(np.asarray, (st._carry.m, st._carry.overflow)), idx)

  def recorded():
    return {k: v[:n_rec] for k, v in st.frame().items()}

  def collect():
    return slots.collect(st.done, metrics_of, recorded)

  with _SafePoints() as safe:
    try:
      while True:
        safe.check()
        if n_rec and st.n_steps % record_every == 0:
          frames.append(slots.frame(recorded()))
        all_done = st.advance()
        if not (all_done or st.n_steps % REFILL_EVERY == 0):
          continue
        new = slots.assign(collect())
        if new.size:
          st.refill(new, prep, slots.trial[new])
        if progress:
          progress(slots.finished, slots.n)
        if slots.all_done:
          break
    except KeyboardInterrupt:
      collect()
      if on_interrupt is not None and slots.live.size:
        on_interrupt(slots.trial[slots.live], st.checkpoint(slots.live))
      raise
  if n_rec:
    frames.append(slots.frame(recorded()))
  return slots.result(frames, st.compile_s, st.t0, "mujoco")


def batched_mjx_model(models: Sequence[mujoco.MjModel], index: np.ndarray):
  """One mjx.Model for many arenas, and its vmap in_axes tree.

  Leaves that differ between the models (masses, sizes, friction, parked slots...) are stacked
  and gathered per arena (in_axes 0); the rest are shared (in_axes None). Models must share one
  structure, which ``prepare`` guarantees by building them from one static configuration.
  """
  stacks, axes = model_stacks(models)
  return gather_model(stacks, axes, jnp.asarray(index)), axes


def model_stacks(models: Sequence[mujoco.MjModel]):
  """The mjx.Models of distinct scenarios: leaves they share once, the others stacked.

  Returns:
    (stacks, axes): an mjx.Model whose leaves with axis 0 in ``axes`` are stacked over the
    models (leading axis: model), and the in_axes tree (None: shared leaf).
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
    leaves.append(leaf if same else jnp.stack(vals))
    axes.append(None if same else 0)
  return (jax.tree_util.tree_unflatten(treedef, leaves),
          jax.tree_util.tree_unflatten(treedef, axes))


def _is_none(a):
  return a is None


def gather_model(stacks, axes, index):
  """The batched mjx.Model of arenas using models ``index`` (ints) of ``model_stacks``."""
  return jax.tree_util.tree_map(lambda a, x: x if a is None else x[index], axes, stacks,
                                is_leaf=_is_none)


def mjx_setup(prep: Prepared):
  """One-device MJX inputs of a prepared batch, built as ``_run_mjx`` builds a pool's first
  state (``make_refill``'s ``start``).

  Returns:
    (batched mjx.Model, its in_axes tree, device params, initial (data, carry) state).
  """
  stacks, axes = model_stacks(prep.models)
  model = gather_model(stacks, axes, jnp.asarray(prep.model_index))
  p = params_lib.to_device(prep.params)
  trials = dict(params=p, qpos0=jnp.asarray(prep.qpos0, jnp.float32),
                keys=jnp.asarray(prep.keys), model=jnp.asarray(prep.model_index, jnp.int32))
  start, _ = make_refill(prep.static, axes)
  return model, axes, p, start(model, p, trials, jnp.arange(len(prep.model_index)))


def unroll_default() -> bool:
  """The stock solver loops: unrolled, a 20-robot step ran 1.2x faster at 64 arenas on an H200
  but took 381 s to compile instead of 27 (BENCHMARKS.md), so unrolling is opt-in."""
  return False


def make_mjx_chunk(static: params_lib.Static, model_axes, n_steps: int, record_every: int,
                   mesh=None, unroll: bool | None = None, record_slots: int | None = None):
  """A jitted function advancing every arena by ``n_steps`` control steps.

  With a ``mesh`` (a 1-D ``jax.sharding.Mesh`` with axis "arena"), the arena axis of the params,
  the state, the per-arena model leaves (in_axes 0) and the recorded frames is sharded over the
  mesh's devices, and the shared model leaves are replicated. Arenas never talk to each other,
  so the partitioned program needs no communication.

  ``record_slots`` (default all) records frames of the first that many arenas only; their
  frames are then replicated over a mesh's devices.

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
      out = None
      if record_every:
        out = frame(state[1], state[0].qpos)
        if record_slots is not None:
          out = jax.tree_util.tree_map(lambda x: x[:record_slots], out)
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
  frames = None
  if record_every:
    frames = NamedSharding(mesh, P() if record_slots is not None else P(None, "arena"))
  return jax.jit(chunk, donate_argnums=(2,), in_shardings=(model_sharding, arena, arena),
                 out_shardings=(arena, frames))


def make_refill(static: params_lib.Static, model_axes, mesh=None):
  """Jitted (start, refill) functions of a slot pool.

  ``start(model, p, trials, src)`` builds every slot's initial (data, carry) for trial ``src[i]``
  of the ``trials`` arrays (params, qpos0, raw keys, model index). ``refill(model, p, state,
  trials, stacks, src, mask)`` gives each slot of ``mask`` trial ``src[i]``: its model leaves
  (from ``stacks``), params, and an initial state built by the same function. The other slots
  are left as they are.
  """
  from mujoco import mjx

  def start(model, p, trials, src):
    qpos = trials["qpos0"][src]
    data = jax.vmap(lambda m, q: mjx.make_data(m).replace(qpos=q), in_axes=(model_axes, 0))(
        model, qpos)
    carry = jax.vmap(lambda k, q, pp: _one_carry(static, k, q, pp))(trials["keys"][src], qpos, p)
    return data, carry

  def refill(model, p, state, trials, stacks, src, mask):
    def pick(new, old):
      return _select(mask, new, old)
    fresh_model = gather_model(stacks, model_axes, trials["model"][src])
    model = jax.tree_util.tree_map(lambda a, new, old: old if a is None else pick(new, old),
                                   model_axes, fresh_model, model, is_leaf=_is_none)
    p = jax.tree_util.tree_map(lambda t, old: pick(t[src], old), trials["params"], p)
    state = jax.tree_util.tree_map(pick, start(model, p, trials, src), state)
    return model, p, state

  if mesh is None:
    return jax.jit(start), jax.jit(refill, donate_argnums=(1, 2))
  from jax.sharding import NamedSharding
  from jax.sharding import PartitionSpec as P
  arena, shared = NamedSharding(mesh, P("arena")), NamedSharding(mesh, P())
  model_sharding = jax.tree_util.tree_map(lambda a: shared if a is None else arena, model_axes,
                                          is_leaf=_is_none)
  return (jax.jit(start, in_shardings=(model_sharding, arena, shared, arena),
                  out_shardings=arena),
          jax.jit(refill, donate_argnums=(1, 2),
                  in_shardings=(model_sharding, arena, arena, shared, shared, arena, arena),
                  out_shardings=(model_sharding, arena, arena)))


def _take(tree, index):
  return jax.tree_util.tree_map(lambda x: np.asarray(x)[index], tree)


def _run_mjx(prep: Prepared, *, record_every, chunk_steps, progress, pool=None,
             on_finished=None, record_arenas=None, resume=None, on_interrupt=None) -> Result:
  """The mjx path: ``pool`` arena slots (default: every trial at once) stepped in chunks of
  ``chunk_steps`` control steps; between chunks, the slots whose trial has finished take the
  waiting trials (``make_refill``). With several devices, the slot axis is sharded over all of
  them.

  ``resume``/``on_interrupt`` continue trials from, and write, checkpoints of their integration
  state and carry, as ``_run_mujoco_pool`` does.

  The slot count is a multiple of the device count; spare slots run copies of the first
  trials, whose results are dropped. Every trial computes exactly what it would on one device,
  in any slot. Inputs are built with ``jax.make_array_from_callback`` from host data and outputs
  gathered with ``process_allgather``, so the same code runs after
  ``jax.distributed.initialize()`` on several hosts (each host prepares the same batch).
  """
  static = prep.static
  t0 = time.perf_counter()
  n = len(prep.model_index)
  devices = jax.devices()
  size = n if pool is None else max(1, int(pool))
  n_rec = 0 if not record_every else (n if record_arenas is None else int(record_arenas))
  if n_rec > min(size, n):
    raise ValueError(f"record_arenas: {n_rec} recorded trials need a slot each from the start; "
                     f"allowed: at most min(pool, trials) = {min(size, n)}")
  size = -(-size // len(devices)) * len(devices)
  mesh = None
  if len(devices) > 1:
    from jax.sharding import Mesh, NamedSharding
    from jax.sharding import PartitionSpec as P
    mesh = Mesh(np.asarray(devices), ("arena",))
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
    arena = shared = None

    def put(tree, _sharding):
      return jax.tree_util.tree_map(jnp.asarray, tree)

    def host(x):
      return None if x is None else np.asarray(x)

  src = (np.arange(size) % n).astype(np.int32)
  stacks, axes = model_stacks(prep.models)
  model_sharding = None if mesh is None else jax.tree_util.tree_map(
      lambda a: shared if a is None else arena, axes, is_leaf=_is_none)
  model = put(gather_model(stacks, axes, np.asarray(prep.model_index)[src]), model_sharding)
  p = put(jax.tree_util.tree_map(lambda x: np.asarray(x)[src], prep.params), arena)
  trials = put(dict(params=prep.params, qpos0=np.asarray(prep.qpos0, np.float32),
                    keys=prep.keys, model=np.asarray(prep.model_index, np.int32)), shared)
  stacks = put(stacks, shared)
  start, refill = make_refill(static, axes, mesh)
  chunk = make_mjx_chunk(static, axes, chunk_steps, record_every if n_rec else 0, mesh,
                         record_slots=n_rec if n_rec else None)
  tc = time.perf_counter()
  state = start(model, p, trials, put(src, arena))
  compiled = chunk.lower(model, p, state).compile()
  refill_c = refill.lower(model, p, state, trials, stacks, put(src, arena),
                          put(np.zeros(size, bool), arena)).compile()
  compile_s = time.perf_counter() - tc

  slots = _Slots(prep, size, n_rec, on_finished)
  frames = []
  frame_now = jax.jit(lambda st: jax.vmap(lambda c, q: record_frame(static, c, q))(
      jax.tree_util.tree_map(lambda x: x[:n_rec], st[1]), st[0].qpos[:n_rec]))
  if resume is not None and len(resume["ids"]):  # continue trials from their checkpoints
    ids = np.asarray(resume["ids"])
    if ids.max() >= size:
      raise ValueError("resume: the trials to continue must start in the first slots")
    data, carry = state

    def put_rows(x, v):
      h = np.array(host(x))
      h[ids] = np.asarray(v, h.dtype)
      return put(h, arena)
    data = data.replace(**{f: put_rows(getattr(data, f), v)
                           for f, v in resume["saved"]["physics"].items()})
    state = (data, jax.tree_util.tree_map(put_rows, carry, resume["saved"]["carry"]))

  def collect(state) -> np.ndarray:
    return slots.collect(
        host(state[1].m.done),
        lambda idx: _take(jax.tree_util.tree_map(host, (state[1].m, state[1].overflow)), idx),
        lambda: jax.tree_util.tree_map(host, frame_now(state)))

  with _SafePoints() as safe:
    try:
      while True:
        safe.check()
        state, out = compiled(model, p, state)
        if n_rec:
          out = jax.tree_util.tree_map(host, out)
          for k in range(0, chunk_steps, record_every):
            frames.append(slots.frame({key: v[k] for key, v in out.items()}))
        new = slots.assign(collect(state))
        if new.size:
          src = np.zeros(size, np.int32)
          src[new] = slots.trial[new]
          mask = np.zeros(size, bool)
          mask[new] = True
          model, p, state = refill_c(model, p, state, trials, stacks, put(src, arena),
                                     put(mask, arena))
        if progress:
          progress(slots.finished, n)
        if slots.all_done:
          break
    except KeyboardInterrupt:
      # Between chunks (signals wait for it): report what has ended, checkpoint the rest.
      collect(state)
      live = slots.live
      if on_interrupt is not None and live.size:
        data, carry = state
        on_interrupt(slots.trial[live], dict(
            physics={f: host(getattr(data, f))[live] for f in MujocoStepper.STATE_FIELDS},
            carry=jax.tree_util.tree_map(lambda x: host(x)[live], carry)))
      raise
  if frames:
    frames.append(dict(slots.final))  # every recorded trial's end
  return slots.result(frames, compile_s, t0, "mjx")
