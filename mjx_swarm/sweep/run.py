"""Running a sweep into a results folder: the options checked, the folder owned, finished trials
reused, the chunks run (one thread each with ``--concurrent``), and the tables and provenance
written once every trial has finished.

Just over 400 lines since `ruff format` (one argument a line): the interrupt handling,
resume and finish steps share the folder state and stay together.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import json
import os
import shutil
import threading
import time
from collections.abc import Callable, Collection, Sequence
from pathlib import Path

import jax
import numpy as np
import pandas as pd

from mjx_swarm import api, config, results, rollout, store
from mjx_swarm.engines import mjx as mjx_engine
from mjx_swarm.engines import mujoco as mujoco_engine
from mjx_swarm.engines import warp as warp_engine
from mjx_swarm.sweep.chunk import _STOP, _group_models, run_chunk
from mjx_swarm.sweep.parts import (
  INFLIGHT,
  PARTS,
  STATE,
  TRAJECTORY_COLUMNS,
  _adopt_table,
  _atomic_parquet,
  _atomic_text,
  _load_state,
  _part_files,
  _prune_inflight,
  _read_inflight,
  _read_parts,
  _write_part,
)
from mjx_swarm.sweep.plan import Chunk, groups, merge_controllers, n_devices, plan
from mjx_swarm.sweep.spec import Sweep, SweepError, _checked, _hash, point_hash, select_points

STOP_WAIT_S = 120.0  # on an interrupt, how long each running chunk may take to write and stop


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


def _is_main_process() -> bool:
  return jax.process_index() == 0


def check_run(
  sweep: Sweep,
  *,
  force: bool = False,
  restart: bool = False,
  chunk: int | None = None,
  concurrent: int = 1,
  points: Sequence[int] | None = None,
  backend: str | None = None,
  **_kw,
) -> list[int]:
  """Checks a sweep command's options (before any folder or lock is created); returns the
  selected point ids."""
  if force and restart:
    raise SweepError("--force and --restart: give one of them, not both")
  if chunk is not None:
    _checked(config.check_count, "--chunk", chunk)
  _checked(
    lambda w, v: config.check_int(w, v, 1, max(1, os.cpu_count() or 1) * 64),
    "--concurrent",
    concurrent,
  )
  engine = rollout.resolve_backend(sweep.backend if backend is None else backend)
  settings = [warp_engine.graph_setting] if engine == warp_engine.NAME else []
  if engine != mujoco_engine.NAME:
    settings += [mjx_engine.pool_floor, lambda: merge_controllers(engine)]
  for read in settings:  # the MJX_SWARM_* settings the engine reads, checked before any compile
    try:
      read()
    except ValueError as e:
      raise SweepError(str(e)) from None
  if engine == warp_engine.NAME and (
    why := warp_engine.concurrent_refusal(concurrent, jax.default_backend())
  ):
    raise SweepError(why)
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


def _run_sweep(
  sweep: Sweep,
  out: str | Path,
  *,
  backend: str | None = None,
  csv: bool = False,
  force: bool = False,
  restart: bool = False,
  chunk: int | None = None,
  concurrent: int = 1,
  points: Sequence[int] | None = None,
  jobs: Collection[tuple[int, int]] | None = None,
  extra: dict | None = None,
  progress_factory: Callable[[int], Callable[[int, int], None]] | None = None,
  log: Callable[[str], None] | None = None,
) -> SweepRun:
  """Runs every trial of ``sweep`` not already finished in ``out``; writes the results.

  Args:
    sweep: from ``load`` or ``parse``.
    out: results folder.
    backend: overrides the sweep's backend ("auto", "mjx" or "mujoco").
    csv: write trials.csv instead of trials.parquet.
    force: resume although the sweep changed, keeping finished trials still in the sweep.
    restart: discard every result in ``out`` first.
    chunk: arenas per chunk (default: sized to device memory).
    concurrent: chunks run at once, each driven by its own thread (mjx, mjx-warp). A GPU
      stepping one small batch waits on kernel launches, so the batches of several compile
      groups (say, the shapes of a Table I sweep) overlap. Results do not depend on it.
      mjx-warp on a GPU refuses it unless its CUDA graphs are off (``engines.warp.graph_mode``).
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
  selected = check_run(
    sweep,
    force=force,
    restart=restart,
    chunk=chunk,
    concurrent=concurrent,
    points=points,
    backend=backend,
  )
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
  hashes = {p.point_id: point_hash(sweep, p.point_id, backend) for p in sweep.points}
  adopted = None
  if not restart and not old_parts:
    try:
      adopted = _adopt_table(out, sweep, backend, hashes)
    except ValueError as e:
      raise SweepError(f"--out: {e}; pass --restart to discard it") from None
    if adopted is not None:
      state = adopted[2]
  if restart:
    if writer:
      if (out / PARTS).is_dir():
        shutil.rmtree(out / PARTS)
      for f in ("trials.parquet", "trials.csv", "trajectories.parquet", "provenance.json"):
        (out / f).unlink(missing_ok=True)
    state, old_parts = None, []
  elif (
    (old_parts or adopted is not None) and (state is None or state.get("hash") != fp) and not force
  ):
    old = (
      "an unknown sweep"
      if state is None
      else (f"sweep {state.get('sweep', {}).get('name')!r} with hash {state.get('hash')}")
    )
    raise SweepError(
      f"--out: {out} holds results of {old}, and this sweep (hash {fp}) differs; pass "
      "--restart to discard them, or --force to keep the finished trials that are still "
      "part of this sweep"
    )
  sessions = list(state.get("sessions", [])) if state and state.get("hash") == fp else []
  if state and state.get("hash") != fp:
    sessions = [dict(s, previous_hash=state.get("hash")) for s in state.get("sessions", [])]

  # Finished trials: every (point, trial) of this sweep found on disk, with the same physics.
  old_trials = _read_parts(out)[0] if old_parts else None
  if adopted is not None:
    old_trials = adopted[0]
  done: set[tuple[int, int]] = set()
  if old_trials is not None:
    ok = old_trials["point_hash"].eq(old_trials["point_id"].map(hashes)) & (
      old_trials["trial"] < sweep.trials
    )
    kept = old_trials[ok].drop_duplicates(["point_id", "trial"], keep="first")
    done = set(zip(kept["point_id"].astype(int), kept["trial"].astype(int), strict=True))
  n_total = len(selected) * sweep.trials if jobs is None else len(jobs)
  reused = sum(pid in selected and (jobs is None or (pid, tr) in jobs) for pid, tr in done)
  if writer and (out / PARTS).is_dir():
    _prune_inflight(out, hashes, done)
  inflight = _read_inflight(out, hashes, done)
  chunks = plan(
    sweep,
    backend,
    done,
    chunk,
    share=concurrent,
    inflight=list(inflight),
    points=selected,
    only=jobs,
  )
  n_todo = n_total - reused
  only = "" if len(selected) == len(sweep.points) else f" (--points {_id_list(selected)})"
  if jobs is not None:
    only = f" (a shard: {n_total} of their trials)"
  log(
    f"sweep {sweep.name}: {len(selected)} point(s){only} x {sweep.trials} trials = {n_total}; "
    f"{reused} finished on disk, {n_todo} to run in {len(chunks)} chunk(s) on {backend} "
    f"({n_devices(backend)} device(s)), {len(groups(sweep, backend))} compile group(s), "
    f"n_slots {sweep.slot_counts(backend)}"
    + (f"; {len(inflight)} continue from checkpoints" if inflight else "")
  )
  if adopted is not None:
    kept = int(adopted[0]["point_hash"].ne("").sum())
    why = ", ".join(f"{n} in {name}" for name, n in adopted[3].items())
    log(
      f"--out: {out} holds a finished table and no parts/: {kept} of its {len(adopted[0])} "
      "trials are this sweep's, kept as finished"
      + (f" (the rest stay in parts/, unused; they differ from it: {why})" if why else "")
    )
  if writer:
    (out / PARTS).mkdir(parents=True, exist_ok=True)
    if adopted is not None:
      _write_part(out, 0, adopted[0], adopted[1])
  # The code that runs is the code imported now: a resumed or long sweep may finish under
  # another commit, so each session records its own.
  session = dict(
    started=_now(),
    backend=backend,
    trials_run=0,
    wall_s=0.0,
    compile_s=0.0,
    device=api.device_info(),
    git_commit=api.git_commit(),
    git_dirty=api.git_dirty(),
  )

  def save_state():
    if writer:
      _atomic_text(
        json.dumps(
          dict(hash=fp, sweep=resolved, sessions=sessions + [session]), indent=1, default=str
        ),
        out / PARTS / STATE,
      )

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
  group_list = groups(sweep, backend)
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
        log(
          f"{sweep.name}: {ran}/{n_todo} trials written ({len(df)} in part {seq - 1}), "
          f"{time.perf_counter() - t0:.0f} s"
        )
      if bar is not None:
        bar(ran, n_todo)

  def park(jobs: list[tuple[int, int]], arrays: dict):
    """Writes the checkpoints of trials in flight at an interrupt (from any thread)."""
    nonlocal seq
    pids = np.array([j[0] for j in jobs])
    meta = dict(
      point_id=pids,
      trial=np.array([j[1] for j in jobs]),
      point_hash=np.array([hashes[int(p)] for p in pids]),
    )
    with lock:
      if writer:
        path = out / PARTS / f"inflight-{seq:06d}.npz"
        with store.atomic(path) as tmp, open(tmp, "wb") as fh:
          np.savez(fh, **meta, **arrays)
        log(f"{sweep.name}: {len(jobs)} trials in flight saved to {path.name}")
      seq += 1
      # The session's time goes on record although its trials finish in a later one: a pool
      # that is interrupted before any trial ends has still run them this far.
      saved = session.get("trials_in_flight_saved", 0) + len(jobs)
      session.update(trials_in_flight_saved=saved, wall_s=time.perf_counter() - t0)
      save_state()

  def one(c: Chunk, models: dict, prog=None):
    return run_chunk(
      sweep,
      c,
      backend,
      models,
      prog,
      emit=record,
      inflight=inflight,
      park=park,
      static=group_list[c.group].static,
    )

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
    futures = {
      pool.submit(lambda c: one(c, _group_models(sweep, group_list[c.group])), c): c for c in chunks
    }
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
      paths=[],
      backend=backend,
      ran=ran,
      reused=reused,
      wall_s=time.perf_counter() - t0,
      compile_s=compile_s,
      provenance={},
    )
  return _finish(
    sweep,
    out,
    backend,
    fp,
    resolved,
    sessions + [session],
    csv,
    ran,
    reused,
    time.perf_counter() - t0,
    compile_s,
    selected,
    jobs,
    extra or {},
  )


def _id_list(ids: Sequence[int]) -> str:
  return ",".join(str(i) for i in ids)


def _now() -> str:
  return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def _finish(
  sweep,
  out,
  backend,
  fp,
  resolved,
  sessions,
  csv,
  ran,
  reused,
  wall_s,
  compile_s,
  selected,
  jobs=None,
  extra=None,
) -> SweepRun:
  trials, traj = _read_parts(out)
  if trials is None:  # nothing to run (a shard without trials)
    trials = pd.DataFrame({"point_id": [], "trial": [], "point_hash": []})
  hashes = {
    p.point_id: point_hash(sweep, p.point_id, backend)
    for p in sweep.points
    if p.point_id in selected
  }
  ok = trials["point_hash"].eq(trials["point_id"].map(hashes)) & (trials["trial"] < sweep.trials)
  if jobs is not None:
    ok &= pd.Series(
      [j in jobs for j in zip(trials["point_id"], trials["trial"], strict=True)], index=trials.index
    )
  trials = (
    trials[ok]
    .drop_duplicates(["point_id", "trial"], keep="first")
    .sort_values(["point_id", "trial"])
    .drop(columns="point_hash")
    .reset_index(drop=True)
  )
  want = len(selected) * sweep.trials if jobs is None else len(jobs)
  got = set(zip(trials["point_id"], trials["trial"], strict=True))
  if len(trials) != want or len(got) != want:
    raise RuntimeError(f"sweep {sweep.name}: {len(got)} distinct trials on disk, expected {want}")
  if traj is None:
    traj = pd.DataFrame({c: [] for c in TRAJECTORY_COLUMNS})
  else:
    # Poses of trials run with the physics of this sweep (a --force resume may leave others).
    sel = traj["point_hash"].eq(traj["point_id"].map(hashes)) & (
      traj["trial"] < min(sweep.trajectory_trials, sweep.trials)
    )
    if jobs is not None:
      sel &= pd.Series(
        [j in jobs for j in zip(traj["point_id"], traj["trial"], strict=True)], index=traj.index
      )
    traj = (
      traj[sel]
      .drop_duplicates(["point_id", "trial", "t_s"])
      .sort_values(["point_id", "trial", "t_s"])
      .drop(columns="point_hash")
      .reset_index(drop=True)
    )
  # The commit is the code that ran, read as each session started: the checkout may have moved
  # on by the time the results are written. Older sessions may not have recorded one, and a
  # session that only found every trial on disk ran none.
  known = [x for x in sessions if x.get("git_commit")]
  ran_any = [x for x in known if x.get("trials_run", 1)]
  last = (ran_any or known or [{}])[-1]
  commit = dict(git_commit=last["git_commit"], git_dirty=last.get("git_dirty")) if last else {}
  prov = api.provenance(
    **commit,
    session_commits=sorted({str(x["git_commit"]) for x in ran_any}),
    sweep=resolved,
    sweep_name=sweep.name,
    sweep_file=sweep.source,
    sweep_hash=fp,
    description=sweep.description,
    n_trials=len(trials),
    n_points=len(sweep.points),
    trials_per_point=sweep.trials,
    n_slots=sweep.slot_counts(backend),
    backend=backend,
    points_run=None if len(selected) == len(sweep.points) else list(selected),
    compile_groups=len(groups(sweep, backend)),
    wall_s=sum(s.get("wall_s", 0.0) for s in sessions),
    compile_s=sum(s.get("compile_s", 0.0) for s in sessions),
    sessions=sessions,
    created=_now(),
    **(extra or {}),
  )
  table = results.write_trials(trials, out, csv=csv)
  _atomic_parquet(traj, out / "trajectories.parquet")
  _atomic_text(json.dumps(prov, indent=2, default=str), out / "provenance.json")
  for f in (out / PARTS).glob(INFLIGHT):  # every trial has finished: checkpoints are spent
    f.unlink(missing_ok=True)
  paths = [table, out / "trajectories.parquet", out / "provenance.json"]
  return SweepRun(
    trials=trials,
    trajectories=traj,
    paths=paths,
    backend=backend,
    ran=ran,
    reused=reused,
    wall_s=wall_s,
    compile_s=compile_s,
    provenance=prov,
  )
