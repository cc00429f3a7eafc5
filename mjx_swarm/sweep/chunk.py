"""Running one chunk: a pool of arena slots over a compile group's trials (``run_chunk``), its
trajectories, and ``replay`` of a single trial as the sweep ran it."""

from __future__ import annotations

import dataclasses
import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import jax
import numpy as np
import pandas as pd

from mjx_swarm import api, rollout, scene
from mjx_swarm.sweep.parts import TRAJECTORY_COLUMNS, _load_checkpoints
from mjx_swarm.sweep.plan import Chunk, Group, groups, n_devices
from mjx_swarm.sweep.spec import Sweep, SweepError

POOL_CHUNK_STEPS = 50  # control steps between refills of a pool (mjx)
FLUSH_S = 10.0  # a pool writes its finished trials to parts/ at least this often [s]


def enable_compilation_cache() -> str | None:
  """Switches on JAX's persistent compilation cache unless one is configured already."""
  if jax.config.jax_compilation_cache_dir:
    return jax.config.jax_compilation_cache_dir
  path = os.environ.get("MJX_SWARM_JAX_CACHE", str(Path.home() / ".cache" / "mjx_swarm" / "jax"))
  if path in ("", "0", "off"):
    return None
  try:
    Path(path).mkdir(parents=True, exist_ok=True)
  except OSError:
    return None
  jax.config.update("jax_compilation_cache_dir", path)
  jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
  return path


def trajectories(
  result: rollout.Result, jobs: Sequence[tuple[int, int]], control_dt: np.ndarray
) -> pd.DataFrame:
  """Object poses of each job's arena from a recording, one row per distinct control step."""
  rec = result.recording
  rows = []
  for a, (pid, tr) in enumerate(jobs):
    steps = np.asarray(rec["steps"][:, a])
    keep = np.concatenate([[True], steps[1:] != steps[:-1]])
    pose = np.asarray(rec["obj_pose"][keep, a], np.float64)
    rows.append(
      pd.DataFrame(
        {
          "point_id": pid,
          "trial": tr,
          "t_s": steps[keep] * float(control_dt[a]),
          "x_m": pose[:, 0],
          "y_m": pose[:, 1],
          "theta_rad": pose[:, 2],
        }
      )
    )
  if not rows:
    return pd.DataFrame({c: [] for c in TRAJECTORY_COLUMNS})
  return pd.concat(rows, ignore_index=True)


_STOP = threading.Event()  # set on an interrupt: pools write what has finished, then stop


def run_chunk(
  sweep: Sweep,
  chunk: Chunk,
  backend: str,
  models: dict | None = None,
  progress: Callable[[int, int], None] | None = None,
  emit: Callable[[pd.DataFrame], None] | None = None,
  inflight: dict | None = None,
  park: Callable[[list[tuple[int, int]], dict], None] | None = None,
):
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
  prep = rollout.prepare(scenarios, seeds, n_slots=sweep.slots(jobs[0][0], backend))
  if models is not None:
    # One model list per group, so every chunk of the group has one in_axes tree (and program).
    keys = list(models)
    prep = dataclasses.replace(
      prep,
      models=[models[k] for k in keys],
      model_index=np.array([keys.index(sweep.points[pid].scenario) for pid, _ in jobs]),
    )
  n = len(jobs)

  def frame(ids, table):
    res = rollout.Result(
      table=table, recording=None, compile_s=0.0, wall_s=0.0, backend=backend, n_control_steps=0
    )
    return api.trials_frame(
      [scenarios[i] for i in ids],
      [jobs[i][0] for i in ids],
      [jobs[i][1] for i in ids],
      [seeds[i] for i in ids],
      res,
      prep.static.n_slots,
    )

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
    cont = jobs[n_rec : n_rec + chunk.n_resume]
    try:
      resume = dict(
        ids=np.arange(n_rec, n_rec + len(cont)), saved=_load_checkpoints(cont, inflight, prep)
      )
    except (ValueError, OSError, KeyError) as e:  # written by another version: start afresh
      print(f"checkpoints not used ({e}); {len(cont)} trials start again", file=sys.stderr)

  def parked(ids, saved):
    if park is not None:
      park([jobs[i] for i in ids], rollout.checkpoint_to_arrays(saved))

  try:
    result = rollout.run(
      prep,
      backend=backend,
      record_every=chunk.record_every,
      progress=inner,
      chunk_steps=POOL_CHUNK_STEPS,
      pool=chunk.size,
      on_finished=finished,
      record_arenas=n_rec or None,
      resume=resume,
      on_interrupt=parked,
    )
  except KeyboardInterrupt:
    flush()
    raise
  rest = np.flatnonzero(~emitted)
  df = frame(rest, {k: v[rest] for k, v in result.table.items()})
  traj = None
  if n_rec and result.recording is not None:
    traj = trajectories(result, jobs[:n_rec], np.asarray(prep.params.control_period_s))
  return df, traj, result


def _group_models(sweep: Sweep, group: Group) -> dict:
  models = {}
  for pid in group.point_ids:
    s = sweep.points[pid].scenario
    if s not in models:
      models[s] = scene.build_model(s, group.static.n_slots)
  return models


def replay(sweep: Sweep, point_id: int, trial: int, *, backend: str | None = None) -> pd.Series:
  """Runs one trial of a sweep alone (same seed, same n_slots) and returns its row.

  On the C engine the controller runs in blocks of a fixed size whatever the pool's
  (``MujocoStepper``), so the trial alone gives the row its pool gave. On mjx the trial runs as
  the sweep ran it: with its group's model stack (one in_axes tree) in a batch of
  max(2, devices) arenas, padded with copies. A batch of one arena compiles to a different
  program whose rounding differs (measured on CPU: path_length_m 7e-11 m vs 0); a batch of
  thousands, as a GPU sweep runs, may too (not measured).
  """
  sweep.point(point_id)
  if isinstance(trial, bool) or not isinstance(trial, int) or not 0 <= trial < sweep.trials:
    raise SweepError(
      f"--trial: {trial!r} is not a trial of sweep {sweep.name!r}; allowed: "
      f"0..{sweep.trials - 1} (--trials raises the count)"
    )
  backend = rollout.resolve_backend(sweep.backend if backend is None else backend)
  gi, group = next((i, g) for i, g in enumerate(groups(sweep, backend)) if point_id in g.point_ids)
  size = 1 if backend == "mujoco" else max(2, n_devices(backend))
  chunk = Chunk(group=gi, jobs=[(point_id, trial)], size=size, record_every=0)
  df, _, _ = run_chunk(sweep, chunk, backend, _group_models(sweep, group))
  return df.iloc[0]
