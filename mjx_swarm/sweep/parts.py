"""The on-disk state of a results folder: ``parts/`` (finished trials as part files, in-flight
checkpoints of interrupted pools, ``sweep.json``), written atomically, and read back on resume."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import numpy as np
import pandas as pd

from mjx_swarm import config, results, rollout, store

TRAJECTORY_COLUMNS = ("point_id", "trial", "t_s", "x_m", "y_m", "theta_rad")
PARTS = "parts"
STATE = "sweep.json"
INFLIGHT = "inflight-*.npz"
LOCK = store.LOCK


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
      return list(
        zip(z["point_id"].tolist(), z["trial"].tolist(), z["point_hash"].tolist(), strict=True)
      )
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
  """The checkpoint rows of ``jobs`` (in order), as ``rollout.run(resume=...)`` takes them.

  Each file is read into ``prep``'s program on its own (``rollout.checkpoint_from_arrays``), so
  that files saved by groups of other controllers (each of its own carry) join one resume."""
  by_file: dict = {}
  for pos, j in enumerate(jobs):
    f, row = inflight[j]
    by_file.setdefault(f, []).append((pos, row))
  pieces, order = [], []
  for f, items in by_file.items():
    rows = [r for _, r in items]
    with np.load(f) as z:
      arrays = {k: z[k][rows] for k in z.files if k.startswith(("physics.", "carry."))}
    pieces.append(rollout.checkpoint_from_arrays(arrays, prep))
    order += [pos for pos, _ in items]
  joined = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *pieces)
  back = np.argsort(order)  # the jobs' order
  return jax.tree_util.tree_map(lambda x: np.asarray(x)[back], joined)


def _load_trajectories(jobs, inflight: dict) -> pd.DataFrame:
  """The trajectories so far of recorded ``jobs`` (in order), from the ``traj.*`` arrays their
  checkpoints were saved with (none for a job checkpointed without them)."""
  frames = []
  for pid, tr in jobs:
    f, row = inflight[(pid, tr)]
    with np.load(f) as z:
      if "traj.row" not in z.files:
        continue
      sel = z["traj.row"] == row
      cols = {c: z[f"traj.{c}"][sel] for c in TRAJECTORY_COLUMNS[2:]}
    frames.append(pd.DataFrame({"point_id": pid, "trial": tr, **cols}))
  if not frames:
    return pd.DataFrame({c: [] for c in TRAJECTORY_COLUMNS})
  return pd.concat(frames, ignore_index=True)


def _load_state(out: Path) -> dict | None:
  f = out / PARTS / STATE
  if not f.is_file():
    return None
  try:
    return json.loads(f.read_text())
  except (OSError, json.JSONDecodeError):
    return None


def _matches(col: pd.Series, value) -> pd.Series:
  """Rows of a table column equal to a scenario value (None matches a missing value)."""
  if value is None:
    return col.isna()
  return col.eq(value).fillna(False).astype(bool)


def _adopt_table(out: Path, sweep, backend: str, hashes: dict) -> tuple | None:
  """The finished trials of a results folder that holds a table but no ``parts/`` (a committed
  ``data/`` folder, whose parts are not kept), as the first part of a resume: ``(trials,
  trajectories, state, differ)`` with a ``point_hash`` column, or None if ``out`` holds no
  table. ``differ`` counts the rows not reused by the first column in which each differs.

  A row is a trial of this sweep's physics (it gets its point's hash) only if it is what this
  sweep would have run: every scenario column equals the point's scenario (a variable added
  since, ``config.HASHED_OFF_DEFAULT``, may be missing while at its default: absent from the
  table, or empty in the rows written before it existed, as in a table that joins an older run
  to a newer one), and its seed,
  backend and robot slots are the sweep's. The other rows get an empty hash: they are kept on
  disk but never reused. The state is the table's provenance (its sweep hash and sessions), so
  a changed sweep is refused as it is for a resume from parts, unless ``--force``."""
  try:
    table = results.find_trials(out)
  except FileNotFoundError:
    return None
  df = results.read_trials(table)
  missing = sorted({"point_id", "trial"} - set(df.columns))
  if missing:
    raise ValueError(f"{table}: not a sweep's trials table (no column {', '.join(missing)})")
  if not {"seed", "backend", "n_slots"} <= set(df.columns):  # older than the run it would join
    df = df.assign(
      **{c: df.get(c, pd.Series(None, index=df.index)) for c in ("seed", "backend", "n_slots")}
    )
  ok = pd.Series(False, index=df.index)
  by_id = {p.point_id: p for p in sweep.points}
  differ: dict[str, int] = {}  # why rows are not reused: column -> rows that differ in it

  def check(m: pd.Series, name: str, same: pd.Series) -> pd.Series:
    same = same.astype(bool)
    if n := int((m & ~same).sum()):
      differ[name] = differ.get(name, 0) + n
    return m & same

  for pid, g in df.groupby("point_id"):
    point = by_id.get(int(pid))
    if point is None:
      key = "point_id (not a point of this sweep)"
      differ[key] = differ.get(key, 0) + len(g)
      continue
    seeds = [rollout.trial_seed(sweep.seed, int(pid), int(t)) for t in g["trial"]]
    m = pd.Series(True, index=g.index)
    m = check(m, "backend", g["backend"].eq(backend))
    m = check(m, "n_slots", g["n_slots"].eq(sweep.slots(int(pid), backend)))
    m = check(m, "seed", g["seed"].eq(pd.Series(seeds, index=g.index)))
    for name, value in point.scenario.as_row().items():
      unset_ok = name in config.HASHED_OFF_DEFAULT and value == config.FIELDS[name].default
      if name in g.columns:
        m = check(m, name, _matches(g[name], value) | (g[name].isna() if unset_ok else False))
      elif name in config.FIELDS and not unset_ok:
        m = check(m, f"{name} (no column)", pd.Series(False, index=g.index))
    ok[g.index] = m
  trials = df.assign(point_hash=np.where(ok, df["point_id"].map(hashes).fillna(""), ""))
  traj = None
  if (out / "trajectories.parquet").is_file():
    traj = pd.read_parquet(out / "trajectories.parquet")
    pairs = zip(trials["point_id"], trials["trial"], strict=True)
    kept = dict(zip(pairs, trials["point_hash"], strict=True))
    keys = zip(traj["point_id"], traj["trial"], strict=True)
    traj = traj.assign(point_hash=[kept.get(k, "") for k in keys])
  state = None
  if (out / "provenance.json").is_file():
    try:
      prov = json.loads((out / "provenance.json").read_text())
      state = dict(hash=prov.get("sweep_hash"), sweep=prov.get("sweep"), sessions=prov["sessions"])
    except (OSError, json.JSONDecodeError, KeyError, TypeError):
      state = None
  return trials, traj, state, differ
