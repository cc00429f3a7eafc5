"""Throughput benchmark: MJX batches against the CPU MuJoCo baseline, in one invocation.

Each case steps ``--steps`` control steps of the real scenario (Chen et al. circle, ``timeout``
long enough that no arena finishes), from states ``--warmup-s`` simulated seconds into trials
(``warm_states``: robots pushing and touching each other, as for most of a trial; the C
engine's cost grows with the contacts that touch, MJX's does not), and prints one row:
arena-steps/s (physics steps), robot-steps/s (robots x physics steps), simulated arena-seconds
per wall second, compile time and peak device memory. The baseline is the same MJCF stepped
by MuJoCo's C engine on every CPU core (``mujoco.batch``), with the same JAX controller between
control steps, and physics alone.
"""

from __future__ import annotations

import os
import time

import jax
import numpy as np

from mjx_swarm import config, rollout
from mjx_swarm.engines import mjx as mjx_engine
from mjx_swarm.engines import warp as warp_engine


def _scenario(n_robots: int, **kw) -> config.Scenario:
  # Larger counts need a larger start region; keep the Chen scenario otherwise.
  extra = {}
  if n_robots > 60:
    extra = dict(
      arena_width_m=6.0,
      arena_height_m=4.0,
      init_x_min_m=-1.0,
      init_x_max_m=1.0,
      init_y_min_m=-1.9,
      init_y_max_m=1.9,
    )
  return config.make(n_robots=n_robots, timeout_s=1e5, **{**extra, **kw})


def parse_solver(text: str) -> tuple[str, int | None]:
  """``--solver``: a name of ``config.SOLVERS``, optionally ":N" iterations (default: the
  solver's checked count, the scenario's ``solver_iterations`` = 0).

  Raises:
    ValueError: naming the allowed values.
  """
  hi = config.FIELDS["solver_iterations"].metadata["hi"]
  name, _, iters = str(text).strip().lower().partition(":")
  n = None
  if iters:
    n = int(iters) if iters.isdigit() else 0
  if name not in config.SOLVERS or (n is not None and not 1 <= n <= hi):
    raise ValueError(
      f"--solver: {text!r} is not a solver; allowed: {' or '.join(config.SOLVERS)}, optionally "
      f"with ':N' iterations (1 <= N <= {hi}), e.g. cg:30"
    )
  return name, n


def _prepare(n_robots: int, n_arenas: int, mixed: bool = False, **kw):
  """The bench's batch: ``n_arenas`` trials of the scenario. ``mixed``: in the program of a
  compile group of every controller (``controller.mixed``), its arenas still running the
  scenario's controller, so that the physics is the same and a row's difference from the
  one-controller row is the other policies' cost. ``solver`` (a keyword, ``parse_solver``'s
  pair): the scenario's ``solver`` and ``solver_iterations`` instead of its default Newton."""
  import dataclasses

  solver = kw.pop("solver", None)
  if solver is not None:
    kw.update(solver=solver[0], solver_iterations=solver[1] or 0)
  s = _scenario(n_robots, **kw)
  prep = rollout.prepare([s] * n_arenas, [rollout.trial_seed(0, 0, i) for i in range(n_arenas)])
  if mixed:
    both = dataclasses.replace(prep.static, controller=config.CONTROLLERS)
    prep = dataclasses.replace(prep, static=both)
  return s, prep


def _solver(prep) -> str:
  """A row's ``solver``: its constraint solver and iterations, e.g. "newton:8"."""
  return f"{prep.static.solver}:{prep.static.solver_steps}"


def _program(prep) -> str:
  """A row's ``program``: the controllers compiled into it, joined by '+'."""
  from mjx_swarm import params

  return "+".join(params.names(prep.static.controller))


def warm_states(
  n_robots: int, n_arenas: int, warmup_s: float, mixed: bool = False, **kw
) -> dict | None:
  """Physics and controller states ``warmup_s`` simulated seconds into ``n_arenas`` trials,
  stepped from their starts by the C engine with the controller (``mixed``: in the program of
  every controller, whose carry ``bench_mjx(mixed=True)`` takes). None for ``warmup_s`` 0.

  Returns:
    dict(qpos (n, nq), qvel (n, nv), carry (a rollout.Carry of numpy arrays), contacts: the
    mean number of contacts per arena, done: arenas that have finished, e.g. succeeded).
  """
  if warmup_s <= 0:
    return None
  s, prep = _prepare(n_robots, n_arenas, mixed, **kw)
  st = rollout.MujocoStepper(prep)
  ncon = st.batch.bind("ncon")  # an output field: bound before the steps that fill it
  for _ in range(round(warmup_s / (s.substeps * s.dt_s))):
    st.advance()
  return dict(
    qpos=np.array(st.qpos),
    qvel=np.array(st.qvel),
    carry=jax.tree_util.tree_map(np.asarray, st.carry),
    contacts=float(np.mean(ncon)),
    done=int(st.done.sum()),
  )


def _tile(warm: dict, batch: int):
  """The warm states repeated to ``batch`` arenas: (qpos, qvel, carry)."""
  idx = np.arange(batch) % len(warm["qpos"])
  return (
    warm["qpos"][idx],
    warm["qvel"][idx],
    jax.tree_util.tree_map(lambda x: x[idx], warm["carry"]),
  )


def bench_mjx(
  n_robots: int,
  batch: int,
  steps: int,
  unroll: bool | None = None,
  warm: dict | None = None,
  backend: str = "mjx",
  mixed: bool = False,
  **kw,
) -> dict:
  """Times ``steps`` control steps of ``batch`` arenas on the default JAX device with an MJX
  engine (``backend``: "mjx" or "mjx-warp"), from the start states or from ``warm``
  (``warm_states``, taken with the same ``mixed``). ``mixed``: in the program of a group of
  every controller (``_prepare``), as a sweep's group of both controllers runs.
  ``compile_s`` is XLA's compile; ``first_call_s`` the first (untimed) call, which on mjx-warp
  also loads or builds Warp's kernels."""
  import jax.numpy as jnp

  s, prep = _prepare(n_robots, batch, mixed, **kw)
  model, axes, p, state = rollout.mjx_setup(prep, backend)
  if warm is not None:
    qpos, qvel, carry = _tile(warm, batch)
    state = (
      state[0].replace(qpos=jnp.asarray(qpos, jnp.float32), qvel=jnp.asarray(qvel, jnp.float32)),
      jax.tree_util.tree_map(jnp.asarray, carry),
    )
  unroll = mjx_engine.unroll_default() if unroll is None else unroll
  unroll = unroll and backend == "mjx"
  chunk = rollout.make_mjx_chunk(prep.static, axes, steps, 0, unroll=unroll, backend=backend)
  t0 = time.perf_counter()
  compiled = chunk.lower(model, p, state).compile()
  compile_s = time.perf_counter() - t0
  t0 = time.perf_counter()
  state, _ = compiled(model, p, state)  # warm-up
  jax.block_until_ready(state)
  first_s = time.perf_counter() - t0
  t0 = time.perf_counter()
  state, _ = compiled(model, p, state)
  jax.block_until_ready(state)
  wall = time.perf_counter() - t0
  mem = jax.devices()[0].memory_stats() or {}
  n_phys = batch * steps * s.substeps
  name = "mjx-unrolled" if unroll else backend
  held = {}
  if backend == warp_engine.NAME:  # what naconmax is sized against, per world
    held = {
      f"warp_{k}_per_world": v / batch for k, v in warp_engine.contacts_held(state[0]).items()
    }
    held["warp_contacts_per_world_budget"] = warp_engine.contacts_per_world(
      prep.static.n_slots, prep.static.n_obstacles, prep.static.floor_feet
    )
  return dict(
    backend=name,
    program=_program(prep),
    solver=_solver(prep),
    warmup_s=_warm_s(warm, s),
    device=jax.devices()[0].device_kind,
    n_robots=n_robots,
    batch=batch,
    steps=steps,
    substeps=s.substeps,
    wall_s=wall,
    compile_s=compile_s,
    first_call_s=first_s,
    arena_steps_per_s=n_phys / wall,
    robot_steps_per_s=n_phys * n_robots / wall,
    ms_per_physics_step=1e3 * wall / (steps * s.substeps),
    sim_s_per_wall_s=batch * steps * s.substeps * s.dt_s / wall,
    peak_bytes=mem.get("peak_bytes_in_use"),
    contact_overflow_steps=int(np.asarray(state[1].overflow).sum()),
    diverged=int(np.asarray(state[1].m.diverged).sum()),
    **held,
  )


def kernel_profile(n_robots: int, batch: int, warm: dict | None = None, top: int = 0, **kw) -> dict:
  """Where one physics step of the mjx-warp engine goes: each MuJoCo Warp kernel's launches and
  wall time over one ``mjx.step`` of ``batch`` arenas (from ``warm``, or the start states).

  Warp's graphs are off for the profile (``MJX_SWARM_WARP_GRAPH=none``: every kernel launched on
  its own, so each launch can be timed) and the device is synchronised after each kernel, so a
  kernel's time includes its launch; the step's total is slower than a captured step. Empty
  launches (a zero dimension, which Warp skips) are not counted.

  Returns:
    dict(n_robots, batch, nv, device, step_s, kernels_s, launches, kernels: [dict(kernel,
    launches, seconds, share, dim)], largest first; ``top`` > 0 keeps that many).
  """
  import collections

  import jax.numpy as jnp
  import warp as wp
  from mujoco import mjx
  from warp._src import context as wp_context

  s, prep = _prepare(n_robots, batch, **kw)
  before = os.environ.get(warp_engine.GRAPH_ENV)
  os.environ[warp_engine.GRAPH_ENV] = "none"
  try:
    model, axes, _, state = rollout.mjx_setup(prep, warp_engine.NAME)
  finally:
    if before is None:
      os.environ.pop(warp_engine.GRAPH_ENV)
    else:
      os.environ[warp_engine.GRAPH_ENV] = before
  d = state[0]
  if warm is not None:
    qpos, qvel, _ = _tile(warm, batch)
    d = d.replace(qpos=jnp.asarray(qpos, jnp.float32), qvel=jnp.asarray(qvel, jnp.float32))
  step = jax.jit(jax.vmap(mjx.step, in_axes=(axes, 0)))
  for _ in range(2):  # compile, load the kernels, settle the warm start
    d = jax.block_until_ready(step(model, d))
  seconds, launches, dims = collections.defaultdict(float), collections.Counter(), {}
  launch = wp_context.launch

  def timed(kernel, dim=None, *args, **kwargs):
    size = kwargs.get("dim", dim)
    t0 = time.perf_counter()
    out = launch(kernel, dim, *args, **kwargs)
    wp.synchronize()
    if size is not None and int(np.prod(size)) > 0:
      name = getattr(kernel, "key", str(kernel)).split("__locals__")[0]
      seconds[name] += time.perf_counter() - t0
      launches[name] += 1
      dims[name] = [int(x) for x in np.atleast_1d(size)]
    return out

  wp_context.launch = wp.launch = timed
  try:
    t0 = time.perf_counter()
    jax.block_until_ready(step(model, d))
    step_s = time.perf_counter() - t0
  finally:
    wp_context.launch = wp.launch = launch
  total = sum(seconds.values())
  rows = [
    dict(kernel=k, launches=launches[k], seconds=v, share=v / total, dim=dims[k])
    for k, v in sorted(seconds.items(), key=lambda kv: -kv[1])
  ]
  return dict(
    n_robots=n_robots,
    batch=batch,
    nv=int(prep.models[0].nv),
    solver=_solver(prep),
    device=jax.devices()[0].device_kind,
    warmup_s=_warm_s(warm, s),
    step_s=step_s,
    kernels_s=total,
    launches=int(sum(launches.values())),
    kernels=rows[:top] if top > 0 else rows,
  )


def bench_mujoco(
  n_robots: int, batch: int, steps: int, physics_only: bool = False, warm: dict | None = None, **kw
) -> dict:
  """The CPU baseline: MuJoCo's C engine on every core, with or without the JAX controller,
  from the start states or from ``warm`` (``warm_states``)."""
  import jax.numpy as jnp

  s, prep = _prepare(n_robots, batch, **kw)
  st = rollout.MujocoStepper(prep)
  if warm is not None:
    qpos, qvel, carry = _tile(warm, batch)
    st.qpos[:], st.qvel[:] = qpos, qvel
    st._carry = jax.tree_util.tree_map(lambda x: jnp.asarray(x[st._pad]), carry)
  st.advance()  # warm-up
  t0 = time.perf_counter()
  if physics_only:
    st.ctrl[:, 0::3] = 0.5 * s.robot_max_speed_m_s
    for _ in range(steps):
      st.batch.step(nstep=s.substeps)
  else:
    for _ in range(steps):
      st.advance()
  wall = time.perf_counter() - t0
  n_phys = batch * steps * s.substeps
  return dict(
    backend="mujoco-physics" if physics_only else "mujoco",
    program=_program(prep),
    solver=_solver(prep),
    warmup_s=_warm_s(warm, s),
    device=f"{os.cpu_count()} CPU threads",
    n_robots=n_robots,
    batch=batch,
    steps=steps,
    substeps=s.substeps,
    wall_s=wall,
    compile_s=st.compile_s,
    arena_steps_per_s=n_phys / wall,
    robot_steps_per_s=n_phys * n_robots / wall,
    ms_per_physics_step=1e3 * wall / (steps * s.substeps),
    sim_s_per_wall_s=batch * steps * s.substeps * s.dt_s / wall,
    peak_bytes=None,
    diverged=int(np.asarray(st.carry.m.diverged).sum()),
  )


def _warm_s(warm: dict | None, s: config.Scenario) -> float:
  return 0.0 if warm is None else float(np.max(warm["carry"].m.steps)) * s.substeps * s.dt_s


def ceilings(reps: int = 20) -> dict:
  """The device's measured arithmetic and memory ceilings (METHOD.md): float32 FLOP/s of a large
  matrix product at full float32 precision, and bytes/s (read + write) of a device-to-device copy.
  Medians of ``reps`` timed runs after a warm-up, on random (not zero) inputs."""
  import jax.numpy as jnp

  def median_time(f, *args):
    jax.block_until_ready(f(*args))
    ts = []
    for _ in range(reps):
      t0 = time.perf_counter()
      jax.block_until_ready(f(*args))
      ts.append(time.perf_counter() - t0)
    return float(np.median(ts))

  n = 8192 if jax.default_backend() != "cpu" else 1024
  k1, k2 = jax.random.split(jax.random.PRNGKey(0))
  a = jax.random.normal(k1, (n, n), jnp.float32)
  b = jax.random.normal(k2, (n, n), jnp.float32)
  mm = jax.jit(lambda a, b: jnp.dot(a, b, precision=jax.lax.Precision.HIGHEST))
  flops = 2 * n**3 / median_time(mm, a, b)
  m = 2**28 if jax.default_backend() != "cpu" else 2**22  # floats: 1 GiB on a GPU
  x = jax.random.normal(k1, (m,), jnp.float32)
  cp = jax.jit(lambda x: x * 1.0000001)  # one read and one write per element
  bw = 2 * 4 * m / median_time(cp, x)
  return dict(
    device=jax.devices()[0].device_kind,
    matmul_f32_flop_per_s=flops,
    copy_bytes_per_s=bw,
    matmul_n=n,
    copy_floats=m,
  )


def _mjx_rows(m) -> int:
  """Constraint rows MJX's solver carries for this model (the contact budget x condim)."""
  from mujoco import mjx

  return int(jax.eval_shape(mjx.make_data, mjx.put_model(m))._impl.efc_J.shape[0])


def floor_counts(n_robots: int, **kw) -> dict:
  """FLOPs and minimum device-memory bytes of one MJX arena-step, from the model's sizes.

  Counted for the dense Newton solver MJX runs (per iteration: the Hessian M + J' D J, its
  Cholesky factor and solve, the gradient; per line-search step: three cost evaluations over
  the rows), plus the mass matrix, the constraint Jacobian, narrow phase over every candidate
  pair, and the controller (sensing is O(n^2) per control step, amortised over the substeps).
  The byte floor reads and writes each arena's state once (qpos, qvel, ctrl, warm start) and
  reads the per-arena model fields once; shared model fields are read once per batch.
  """
  from mjx_swarm import scene

  s = _scenario(n_robots, **kw)
  m = scene.build_model(s, n_robots)
  nv, nq = m.nv, m.nq
  n_pairs = m.npair
  nefc = _mjx_rows(m)
  it, ls = m.opt.iterations, m.opt.ls_iterations
  newton = it * (2 * nefc * nv * nv + nv**3 / 3 + 2 * nv * nv + 8 * nefc * nv)
  linesearch = it * (2 * nefc * nv + ls * 3 * 12 * nefc)
  smooth = nv**3 / 3 + 2 * nv * nv + 20 * nefc * nv
  collision = 100 * n_pairs
  controller = 60 * n_robots**2 / s.substeps
  flops = newton + linesearch + smooth + collision + controller
  bytes_ = 4 * 2 * (nq + 3 * nv + m.nu)
  return dict(
    n_robots=n_robots,
    nv=nv,
    nefc=nefc,
    candidate_pairs=n_pairs,
    newton_iterations=it,
    ls_iterations=ls,
    flop_per_arena_step=float(flops),
    bytes_per_arena_step=float(bytes_),
    flop_terms=dict(
      newton=newton,
      linesearch=linesearch,
      smooth=smooth,
      collision=collision,
      controller=controller,
    ),
  )


def summarize(rows: list[dict], ceil: dict | None, table1_wall_s: float | None = None) -> dict:
  """The issue's summary keys from bench rows (and the ceilings, for the floor): of the rows
  whose program holds one controller and whose solver is the arena's (``--mixed`` and other
  ``--solver`` rows are beside them, not in them)."""
  default = config.Scenario()
  shipped = f"{default.solver}:{default.solver_steps}"  # --solver rows are beside them too
  rows = [
    r for r in rows if "+" not in r.get("program", "") and r.get("solver", shipped) == shipped
  ]
  mjx = [r for r in rows if r["backend"].startswith("mjx")]
  base = [r for r in rows if r["backend"] == "mujoco"]
  by_n = {}
  for r in mjx:
    by_n[r["n_robots"]] = max(by_n.get(r["n_robots"], 0.0), r["robot_steps_per_s"])
  best20 = max(
    (r for r in mjx if r["n_robots"] == 20), key=lambda r: r["robot_steps_per_s"], default=None
  )
  cpu20 = max((r["robot_steps_per_s"] for r in base if r["n_robots"] == 20), default=None)
  out = dict(
    card=(best20 or (mjx[0] if mjx else {})).get("device"),
    backend=None if best20 is None else best20["backend"],
    robot_steps_per_s_20=None if best20 is None else best20["robot_steps_per_s"],
    best_batch_20=None if best20 is None else best20["batch"],
    best_backend_20=None if best20 is None else best20["backend"],
    cpu_baseline_robot_steps_per_s_20=cpu20,
    cpu_baseline=None if not base else base[0]["device"],
    ratio_vs_cpu=None if (best20 is None or not cpu20) else best20["robot_steps_per_s"] / cpu20,
    table1_1000_wall_s=table1_wall_s,
    robot_steps_per_s_by_n={str(k): v for k, v in sorted(by_n.items())},
    floor_ratio=None,
    floor=None,
    ceilings=ceil,
  )
  if ceil and best20:
    f = floor_counts(20)
    t_flop = f["flop_per_arena_step"] / ceil["matmul_f32_flop_per_s"]
    t_byte = f["bytes_per_arena_step"] / ceil["copy_bytes_per_s"]
    measured = 1.0 / best20["arena_steps_per_s"]
    out.update(
      floor_ratio=measured / max(t_flop, t_byte),
      floor=dict(
        f,
        floor_s_per_arena_step=max(t_flop, t_byte),
        flop_time_s=t_flop,
        byte_time_s=t_byte,
        bound="arithmetic" if t_flop >= t_byte else "memory",
        measured_s_per_arena_step=measured,
      ),
    )
  return out
