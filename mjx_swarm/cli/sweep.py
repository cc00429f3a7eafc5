"""``mjx-swarm sweep``, ``merge`` and ``replay``: a sweep file's trials, resumably; the shards of
a sweep joined into one folder; one trial of a sweep alone, against its stored row."""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from mjx_swarm import cluster, columns, config, store
from mjx_swarm import sweep as sweep_lib
from mjx_swarm.cli.options import tqdm_progress
from mjx_swarm.engines import pool as engine_pool
from mjx_swarm.sweep import chunk as sweep_chunk

# What replay prints and compares: the outcome and every measured metric column.
METRIC_COLUMNS = ("status", "success", *columns.MEASURED)


def register(sub) -> None:
  p = sub.add_parser(
    "sweep",
    help="run every point x trial of a sweep file (sweeps/*.toml), resumably",
    description="Runs every point x trial of a TOML sweep file as batched device work and "
    "writes DIR/trials.parquet, DIR/trajectories.parquet and DIR/provenance.json. Running "
    "the same command again after an interrupt resumes. See the mjx_swarm.sweep docstring.",
  )
  p.add_argument("file", type=Path, help="sweep file (TOML)")
  p.add_argument(
    "--trials",
    type=int,
    default=None,
    help="trials per point, overriding the file's (e.g. 2 for a quick CPU run)",
  )
  p.add_argument("--out", type=Path, default=None, help="results folder (default runs/NAME)")
  p.add_argument("--csv", action="store_true", help="write trials.csv instead of parquet")
  p.add_argument(
    "--backend",
    choices=config.BACKENDS,
    default=None,
    help="override the file's backend: mjx-warp (GPU engine), mjx (MJX's JAX "
    "backend), mujoco (CPU engine), auto",
  )
  g = p.add_mutually_exclusive_group()
  g.add_argument(
    "--force",
    action="store_true",
    help="resume although the sweep changed: keep finished trials still in it",
  )
  g.add_argument("--restart", action="store_true", help="discard earlier results in --out")
  p.add_argument(
    "--chunk",
    type=int,
    default=None,
    help="arenas per chunk (default: sized to free device memory)",
  )
  p.add_argument(
    "--concurrent",
    type=int,
    default=1,
    help="chunks run at once, one thread each (mjx, mjx-warp: overlaps the batches of "
    "several compile groups on one GPU; mjx-warp on a GPU only with MJX_SWARM_WARP_GRAPH=none, "
    "since its captured CUDA graphs fail when another thread syncs the device)",
  )
  p.add_argument(
    "--points",
    type=_point_ids,
    default=None,
    metavar="P,Q,...",
    help="run only these point ids (the table holds their trials alone; a later "
    "run without --points runs the rest)",
  )
  p.add_argument(
    "--shard",
    type=_shard,
    default=None,
    metavar="I/N",
    help="run shard I of N (0 <= I < N) into OUT/shard-I-of-N, for a scheduler's "
    "array job; `mjx-swarm merge` joins the shards (README: on a cluster)",
  )
  p.add_argument(
    "--distributed",
    action="store_true",
    help="one job of several processes: jax.distributed.initialize() first "
    "(JAX_COORDINATOR_ADDRESS, JAX_NUM_PROCESSES, JAX_PROCESS_ID or SLURM)",
  )
  p.add_argument("--quiet", action="store_true", help="no progress bar")
  p.set_defaults(func=cmd_sweep)
  register_merge(sub)
  r = sub.add_parser(
    "replay",
    help="replay one trial of a sweep alone and print its metrics",
    description="Runs trial T of point P of a sweep file alone, with the "
    "sweep's seed and robot slots, and prints its metrics.",
  )
  r.add_argument("file", type=Path, help="sweep file (TOML)")
  r.add_argument("--point", type=int, required=True, help="point id")
  r.add_argument("--trial", type=int, required=True, help="trial index")
  r.add_argument(
    "--trials",
    type=int,
    default=None,
    help="trials per point, if the sweep ran with --trials above the file's",
  )
  r.add_argument(
    "--backend",
    choices=config.BACKENDS,
    default=None,
    help="override the backend (default: the results' backend, else the file's)",
  )
  r.add_argument(
    "--results",
    type=Path,
    default=None,
    help="results folder of the sweep: compare with its row (exit 1 if different)",
  )
  r.set_defaults(func=cmd_replay)


def _point_ids(text: str) -> list[int]:
  try:
    return [int(x) for x in text.split(",")]
  except ValueError:
    raise argparse.ArgumentTypeError(
      f"expected comma-separated point ids such as 1,3,5, got {text!r}"
    ) from None


def _interrupt(_signum, _frame):
  # Recorded before it is raised: a KeyboardInterrupt raised while Python runs a finaliser (a
  # weakref callback during garbage collection, say) is printed and dropped, and the sweep would
  # run on; the pools' next check (every chunk of control steps) stops it all the same.
  sweep_chunk._STOP.set()
  raise KeyboardInterrupt


def sigint_note() -> str | None:
  """What to say when this process ignores SIGINT, or None. A shell without job control (a
  script) starts a job run with ``&`` with SIGINT and SIGQUIT ignored (POSIX), and Python keeps
  an ignored SIGINT: ``kill -INT`` and ``timeout -s INT`` then do nothing, and only SIGTERM
  stops the sweep with its trials saved."""
  if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
    return None
  return (
    "note: this process ignores SIGINT (a script's job started with &), so Ctrl-C, kill -INT "
    f"and timeout -s INT do not stop it; SIGTERM (kill {os.getpid()}) stops it with its "
    "finished trials and trials in flight saved"
  )


def cmd_sweep(args) -> int:
  if args.distributed:
    cluster.init_distributed()
  sweep = sweep_lib.load(args.file, trials=args.trials)
  out = args.out or Path("runs") / sweep.name
  jobs = extra = None
  if args.shard is not None:
    out, jobs, extra = cluster.prepare(sweep, args.shard, out, points=args.points)
  sweep_lib.enable_compilation_cache()
  factory = (
    None if args.quiet else (lambda total: tqdm_progress(total, sweep.name, in_flight=False))
  )
  pending = sigint_note()

  def log(m: str) -> None:
    nonlocal pending
    print(m, file=sys.stderr)
    if pending:  # after the sweep's first line (its plan), so a bad input stays one line
      print(pending, file=sys.stderr)
      pending = None

  # A scheduler's SIGTERM (SLURM, timeout, kill) stops the sweep as Ctrl-C does: the pools
  # write what has finished before the process ends.
  signal.signal(signal.SIGTERM, _interrupt)
  sweep_chunk._STOP.clear()
  engine_pool._LATE.clear()
  try:
    res = sweep_lib.run_sweep(
      sweep,
      out,
      backend=args.backend,
      csv=args.csv,
      force=args.force,
      restart=args.restart,
      chunk=args.chunk,
      concurrent=args.concurrent,
      points=args.points,
      jobs=jobs,
      extra=extra,
      progress_factory=factory,
      log=log,
    )
  except KeyboardInterrupt:
    print(
      f"\ninterrupted: finished trials are saved in {out}; run the same command to resume",
      file=sys.stderr,
    )
    if args.concurrent > 1:  # chunk threads cannot be stopped; do not wait for them
      sys.stderr.flush()
      os._exit(130)
    return 130
  finally:
    sweep_chunk._STOP.clear()
    engine_pool._LATE.clear()  # a signal after the last pool: the sweep has finished anyway
  print(sweep_lib.per_point_summary(sweep, res.trials))
  print(
    f"{sweep.name}: {len(res.trials)} trials ({res.ran} run now, {res.reused} resumed) on "
    f"{res.backend}, compile {res.compile_s:.1f} s, wall {res.wall_s:.1f} s"
  )
  if res.paths:
    print("wrote", *res.paths)
  return 0


def _shard(text: str) -> cluster.Spec:
  try:
    return cluster.parse_spec(text)
  except cluster.ShardError as e:
    raise argparse.ArgumentTypeError(str(e)) from None


def register_merge(sub) -> None:
  m = sub.add_parser(
    "merge",
    help="merge the shards of a sweep (sweep --shard I/N) into one results folder",
    description="Checks that the shard folders (DIR/shard-I-of-N, or the DIRs themselves) are "
    "one sweep (same sweep hash and shard count) with every shard once and every (point, "
    "trial) once, then writes OUT/trials.parquet, trajectories.parquet and provenance.json "
    "(naming every shard's host and device).",
  )
  m.add_argument(
    "dirs",
    type=Path,
    nargs="+",
    metavar="DIR",
    help="a shard folder, or a folder holding shard-I-of-N folders",
  )
  m.add_argument("--out", type=Path, required=True, help="merged results folder")
  m.set_defaults(func=cmd_merge)


def cmd_merge(args) -> int:
  try:
    prov = cluster.merge(args.dirs, args.out)
  except (cluster.ShardError, store.OutputError) as e:
    print(f"merge: {e}", file=sys.stderr)
    return 1
  hosts = ", ".join(f"{s['index']}: {s['host']}" for s in prov["shards"])
  print(
    f"{prov['sweep_name']}: {prov['n_trials']} trials from {len(prov['shards'])} shards "
    f"(hosts {hosts}) written to {args.out}"
  )
  if len(prov["shard_commits"]) > 1:
    print(
      f"note: the shards ran different commits: {', '.join(prov['shard_commits'])}", file=sys.stderr
    )
  return 0


def cmd_replay(args) -> int:
  sweep = sweep_lib.load(args.file, trials=args.trials)
  backend = args.backend
  stored = None
  if args.results is not None:
    table = next(
      (args.results / n for n in ("trials.parquet", "trials.csv") if (args.results / n).is_file()),
      None,
    )
    if table is None:
      raise sweep_lib.SweepError(f"--results: {args.results} holds no trials.parquet or trials.csv")
    df = pd.read_parquet(table) if table.suffix == ".parquet" else pd.read_csv(table)
    row = df[(df["point_id"] == args.point) & (df["trial"] == args.trial)]
    if row.empty:
      raise sweep_lib.SweepError(
        f"--results: {table} has no row for point {args.point} trial {args.trial}"
      )
    stored = row.iloc[0]
    if backend is None and "backend" in stored:
      backend = str(stored["backend"])
    if args.trials is None and args.trial >= sweep.trials:
      sweep = sweep.with_trials(args.trial + 1)
  sweep_lib.enable_compilation_cache()
  got = sweep_lib.replay(sweep, args.point, args.trial, backend=backend)
  p = sweep.point(args.point)
  varied = ", ".join(f"{k}={sweep_lib.format_value(v)}" for k, v in p.values.items()) or "base"
  print(
    f"sweep {sweep.name} point {args.point} ({varied}) trial {args.trial} "
    f"seed {got['seed']} backend {got['backend']} n_slots {sweep.slots(args.point, got['backend'])}"
  )
  metric_cols = [c for c in got.index if c in METRIC_COLUMNS]
  for c in metric_cols:
    print(f"  {c:<24} {sweep_lib.format_value(got[c])}")
  if stored is None:
    return 0
  diff = [c for c in metric_cols if not _same(got[c], stored[c])]
  if diff:
    print(
      "differs from the stored row in: "
      + ", ".join(  # every digit: the difference may be
        f"{c} (stored {stored[c]!r}, replayed {got[c]!r})" for c in diff
      )
    )  # in the 16th
    note = _nondeterminism_note(got["backend"])
    if note:
      print(note, file=sys.stderr)
    return 1
  print(f"matches the stored row of {args.results} exactly")
  return 0


def _nondeterminism_note(backend: str) -> str | None:
  """Why a replay on Warp on a GPU may differ from its row: Warp's floating-point atomics apply
  in thread order there, and Warp's deterministic mode does not compile MuJoCo Warp's kernels
  (README, replay)."""
  import jax

  from mjx_swarm.engines import warp

  if backend != warp.NAME or jax.default_backend() != "gpu":
    return None
  return (
    f"note: on a GPU, {warp.NAME} does not repeat a trial bit for bit: Warp's atomics apply in "
    "thread order, which changes the rounding, and a chaotic trial its outcome (README, replay)"
  )


def _same(a, b) -> bool:
  if isinstance(a, (float, np.floating)) and isinstance(b, (float, np.floating)):
    return (np.isnan(a) and np.isnan(b)) or a == b
  return a == b
