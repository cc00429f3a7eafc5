"""Sweeps: files, grid, padding, resume, validation, divergence, replay (CPU, tiny arenas)."""

import dataclasses
import importlib
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mjx_swarm import api, cli, config, render, rollout, shapes, sweep

# A small arena where 2-3 robots reach the object within a few seconds.
TINY_VALUES = dict(
  n_robots=3,
  timeout_s=4.0,
  arena_width_m=1.6,
  arena_height_m=1.0,
  goal_distance_m=0.8,
  object_size_m=0.2,
  init_x_min_m=-0.3,
  init_x_max_m=0.1,
  init_y_min_m=-0.35,
  init_y_max_m=0.35,
)


def base_table(**changes) -> str:
  """A TOML [base] table of the tiny arena, with some values changed."""
  values = {**TINY_VALUES, **changes}
  return "\n[base]\n" + "".join(f"{k} = {v!r}\n" for k, v in values.items())


TINY = base_table()
METRICS = [
  "status",
  "success",
  "time_s",
  "path_efficiency",
  "path_length_m",
  "angular_error_deg",
  "net_rotation_deg",
  "share_push_to_goal",
  "share_approach_object",
  "share_circle_object",
  "share_avoid_obstacle",
  "share_random_walk",
]
GRID = (
  """
name = "grid"
seed = 3
trials = 2
backend = "mujoco"
trajectory_trials = 1
"""
  + TINY
  + """
[axes]
n_robots = [2, 3]
object_density_kg_m2 = [0.5, 1.0]
"""
)


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
  path = tmp_path / name
  path.write_text(text)
  return path


@pytest.fixture(scope="module")
def grid_run(tmp_path_factory):
  d = tmp_path_factory.mktemp("grid")
  s = sweep.load(write(d, GRID))
  return s, sweep.run_sweep(s, d / "out"), d / "out"


def test_grid_rows_and_columns(grid_run):
  s, res, out = grid_run
  df = pd.read_parquet(out / "trials.parquet")
  assert len(df) == 4 * 2
  ids = list(zip(df.point_id, df.trial, strict=True))
  assert sorted(ids) == [(p, t) for p in range(4) for t in range(2)]
  for col in ["point_id", "trial", "seed", "backend", *config.FIELDS, *METRICS]:
    assert col in df.columns, col
  # point ids: grid in file order, last axis fastest
  want = [(2, 0.5), (2, 1.0), (3, 0.5), (3, 1.0)]
  got = df.groupby("point_id")[["n_robots", "object_density_kg_m2"]].first()
  assert [tuple(r) for r in got.itertuples(index=False)] == want
  assert list(df.seed) == [rollout.trial_seed(3, p, t) for p, t in ids]
  # A count sweep: one compile group on MJX (3 slots, the unused parked); on the C engine each
  # count has its own arenas and compile group, and every row says which slots it ran in.
  assert len(sweep.groups(s, "mjx")) == 1 and s.n_slots == s.slot_counts("mjx") == 3
  assert len(sweep.groups(s, "mujoco")) == 2 and s.slot_counts("mujoco") == [2, 2, 3, 3]
  assert list(df.n_slots) == list(df.n_robots) and res.provenance["n_slots"] == [2, 2, 3, 3]
  assert set(df.status) <= {"success", "timeout", "diverged"}
  traj = pd.read_parquet(out / "trajectories.parquet")
  assert list(traj.columns) == list(sweep.TRAJECTORY_COLUMNS)
  assert set(zip(traj.point_id, traj.trial, strict=True)) == {(p, 0) for p in range(4)}
  t = traj[(traj.point_id == 0)].t_s.to_numpy()
  assert t[0] == 0 and np.all(np.diff(t) > 0) and t[-1] == pytest.approx(4.0)
  prov = res.provenance
  for key in (
    "sweep",
    "sweep_name",
    "git_commit",
    "package_version",
    "versions",
    "device",
    "n_trials",
    "wall_s",
    "compile_s",
    "created",
  ):
    assert key in prov, key
  assert prov["sweep_name"] == "grid" and prov["n_trials"] == 8
  assert prov["package_version"] != "unknown" and prov["device"]["cpu_threads"] >= 1
  assert {"jax", "jaxlib", "mujoco", "mujoco_mjx"} <= set(prov["versions"])


def test_package_version_without_install(monkeypatch):
  """A tree run from PYTHONPATH (not installed) still records its version: pyproject's."""
  import importlib.metadata as md

  installed = md.version("mjx_swarm")

  def missing(name):
    raise md.PackageNotFoundError(name)

  monkeypatch.setattr(md, "version", missing)
  assert api.package_version() == installed


def test_replay_equals_sweep_row(grid_run, capsys):
  """A row replayed alone (same seed, same n_slots) gives exactly the sweep's metrics."""
  s, res, out = grid_run
  for pid, tr in [(0, 1), (3, 0)]:
    row = res.trials[(res.trials.point_id == pid) & (res.trials.trial == tr)].iloc[0]
    got = sweep.replay(s, pid, tr, backend="mujoco")
    for c in METRICS:
      assert got[c] == row[c] or (pd.isna(got[c]) and pd.isna(row[c])), c
  rc = cli.main(["replay", s.source, "--point", "3", "--trial", "1", "--results", str(out)])
  assert rc == 0
  assert "matches the stored row" in capsys.readouterr().out
  # A rendered replay takes the row's slots: its own count on the C engine; a table written
  # before the n_slots column was padded to its largest count.
  assert render.job_from_results(out, 0, [1]).n_slots == 2
  old = res.trials.drop(columns="n_slots")
  old.to_parquet(out.parent / "old.parquet")
  assert render.job_from_results(out.parent / "old.parquet", 0, [1]).n_slots == 3


def test_padding_matches_unpadded():
  """k active robots in K slots vs an arena built with k slots (mujoco backend).

  Parked slots touch nothing, but they add degrees of freedom to the one constraint problem
  MuJoCo solves per step. A solver tolerance scaled by nv would stop it after a different number
  of iterations; the scene runs a fixed number (tolerance 0), so only the rounding of sums over
  the extra zeros remains (~1e-7 m in path length). The controller's random turns are the same
  (threefry bits are prefix-stable in the slot count).
  """
  s = config.make(**{**TINY_VALUES, "timeout_s": 6.0, "object_density_kg_m2": 0.5})
  n = 4
  ref, _ = api.run_trials([s] * n, [0] * n, list(range(n)), 0, backend="mujoco", n_slots=3)
  assert ref.path_length_m.max() > 0.01  # the object is pushed: contacts are exercised
  for k_slots in (4, 9):
    df, _ = api.run_trials([s] * n, [0] * n, list(range(n)), 0, backend="mujoco", n_slots=k_slots)
    assert list(df.status) == list(ref.status)
    for c in METRICS[2:]:
      np.testing.assert_allclose(df[c], ref[c], rtol=1e-6, atol=1e-6, err_msg=c)


def test_concurrent_chunks_give_the_sequential_results(grid_run, tmp_path):
  """Chunks run by two threads at once (in whatever order they finish) give the same table."""
  s, res, _ = grid_run
  conc = sweep.run_sweep(s, tmp_path / "conc", chunk=3, concurrent=2)
  assert conc.ran == len(res.trials)
  cols = ["point_id", "trial", "seed", *METRICS]
  pd.testing.assert_frame_equal(conc.trials[cols], res.trials[cols])
  pd.testing.assert_frame_equal(conc.trajectories, res.trajectories)


def test_points_subset_then_the_rest_give_the_full_results(grid_run, tmp_path):
  """--points runs those points alone (their rows equal the full sweep's); the same command
  without it runs only the other points and writes the whole table."""
  s, res, _ = grid_run
  cols = ["point_id", "trial", "seed", *METRICS]
  part = sweep.run_sweep(s, tmp_path / "o", points=[3, 1])
  assert part.ran == 4 and sorted(set(part.trials["point_id"])) == [1, 3]
  assert part.provenance["points_run"] == [1, 3]
  full = res.trials[res.trials["point_id"].isin([1, 3])].reset_index(drop=True)
  pd.testing.assert_frame_equal(part.trials[cols], full[cols])
  assert set(zip(part.trajectories.point_id, part.trajectories.trial, strict=True)) == {
    (1, 0),
    (3, 0),
  }
  rest = sweep.run_sweep(s, tmp_path / "o")
  assert (rest.ran, rest.reused) == (4, 4) and rest.provenance["points_run"] is None
  pd.testing.assert_frame_equal(rest.trials[cols], res.trials[cols])
  for bad in ([4], [-1], []):
    with pytest.raises(sweep.SweepError, match=r"--points: .*allowed: 0\.\.3"):
      sweep.run_sweep(s, tmp_path / "o", points=bad)


def test_a_second_sweep_into_a_busy_folder_is_refused(tmp_path):
  """While one process holds the results folder, another sweep into it stops before running."""
  import fcntl

  s = sweep.load(write(tmp_path, GRID))
  out = tmp_path / "busy"
  out.mkdir()
  with open(out / sweep.LOCK, "a+") as f:  # as a running sweep holds it
    fcntl.flock(f, fcntl.LOCK_EX)
    with pytest.raises(sweep.SweepError, match="--out: .* in use by another running sweep"):
      sweep.run_sweep(s, out)
  assert not (out / "parts").exists()


def test_resume_after_crash_loses_and_duplicates_nothing(tmp_path, monkeypatch):
  text = GRID.replace('name = "grid"', 'name = "resume"').replace("trials = 2", "trials = 3")
  s = sweep.load(write(tmp_path, text))
  calls = []
  real = sweep._write_part

  def crash_after_two(*a, **k):
    if len(calls) == 2:
      raise KeyboardInterrupt  # as Ctrl-C (or kill -9) during the third chunk
    calls.append(1)
    return real(*a, **k)

  monkeypatch.setattr(sweep.run, "_write_part", crash_after_two)
  monkeypatch.setattr(sweep.chunk, "FLUSH_S", 0.0)  # a part whenever trials finish
  with pytest.raises(KeyboardInterrupt):
    sweep.run_sweep(s, tmp_path / "out", chunk=3)
  parts = sweep._part_files(tmp_path / "out")
  assert len(parts) == 2
  saved = sum(len(pd.read_parquet(p)) for p in parts)
  assert not (tmp_path / "out" / "trials.parquet").exists()
  monkeypatch.setattr(sweep.run, "_write_part", real)
  res = sweep.run_sweep(s, tmp_path / "out", chunk=3)
  assert res.reused == saved and res.ran == 12 - saved
  df = pd.read_parquet(tmp_path / "out" / "trials.parquet")
  assert len(df) == 12 and not df.duplicated(["point_id", "trial"]).any()
  fresh = sweep.run_sweep(s, tmp_path / "fresh", chunk=12)
  pd.testing.assert_frame_equal(
    df[["point_id", "trial", "seed", *METRICS]],
    fresh.trials[["point_id", "trial", "seed", *METRICS]],
  )
  traj = pd.read_parquet(tmp_path / "out" / "trajectories.parquet")
  pd.testing.assert_frame_equal(traj, fresh.trajectories)
  # A changed sweep is refused, then --force keeps the trials that still belong to it.
  changed = sweep.load(write(tmp_path, text.replace("[0.5, 1.0]", "[0.5, 2.0]"), "c.toml"))
  with pytest.raises(sweep.SweepError, match="--restart"):
    sweep.run_sweep(changed, tmp_path / "out")
  forced = sweep.run_sweep(changed, tmp_path / "out", force=True)
  assert forced.reused == 6 and forced.ran == 6  # points 0 and 2 kept (density 0.5)
  assert len(forced.trials) == 12 and not forced.trials.duplicated(["point_id", "trial"]).any()
  restarted = sweep.run_sweep(changed, tmp_path / "out", restart=True)
  assert restarted.reused == 0 and restarted.ran == 12
  assert sum(len(pd.read_parquet(f)) for f in sweep._part_files(tmp_path / "out")) == 12
  cols = ["point_id", "trial", "seed", "object_density_kg_m2", *METRICS]
  pd.testing.assert_frame_equal(forced.trials[cols], restarted.trials[cols])
  pd.testing.assert_frame_equal(forced.trajectories, restarted.trajectories)


def _committed_grid(tmp_path: Path) -> Path:
  """GRID's results folder as committed: its table, trajectories and provenance, no parts/."""
  sweep.run_sweep(sweep.load(write(tmp_path, GRID)), tmp_path / "full")
  committed = tmp_path / "committed"
  committed.mkdir()
  for f in ("trials.parquet", "trajectories.parquet", "provenance.json"):
    shutil.copy(tmp_path / "full" / f, committed / f)
  return committed


def test_a_committed_table_without_parts_is_extended_not_rerun(tmp_path):
  """A results folder as committed (trials, trajectories and provenance, no parts/): a run
  with more trials keeps its trials, runs only the new ones, and equals one full run. A row
  this sweep would not have produced (here an edited friction) is not reused but run again,
  and stays on disk in parts/."""
  committed = _committed_grid(tmp_path)  # 2 trials per point
  bigger = sweep.load(write(tmp_path, GRID.replace("trials = 2", "trials = 3"), "b.toml"))
  with pytest.raises(sweep.SweepError, match="--force"):  # a changed sweep, as from parts/
    sweep.run_sweep(bigger, committed)
  assert not (committed / "parts").exists()
  df = pd.read_parquet(committed / "trials.parquet")
  edited = df.index[(df["point_id"] == 1) & (df["trial"] == 0)]
  df.loc[edited, "object_friction"] = 0.5
  df.to_parquet(committed / "trials.parquet", index=False)
  logs = []
  res = sweep.run_sweep(bigger, committed, force=True, log=logs.append)
  assert res.reused == 7 and res.ran == 5  # 8 committed, one edited; 4 new trials
  assert any("7 of its 8 trials are this sweep's" in m for m in logs)
  assert any("they differ from it: 1 in object_friction)" in m for m in logs), logs
  fresh = sweep.run_sweep(bigger, tmp_path / "fresh")
  cols = ["point_id", "trial", "seed", "object_friction", *METRICS]
  pd.testing.assert_frame_equal(res.trials[cols], fresh.trials[cols])
  pd.testing.assert_frame_equal(res.trajectories, fresh.trajectories)
  on_disk = pd.concat([pd.read_parquet(f) for f in sweep._part_files(committed)])
  assert (on_disk["object_friction"] == 0.5).sum() == 1  # the edited row, kept but unused
  sessions = json.loads((committed / "provenance.json").read_text())["sessions"]
  assert len(sessions) == 2 and sessions[0]["previous_hash"]  # the table's run, then this one


def test_a_committed_table_joining_older_rows_keeps_them(tmp_path):
  """A committed table whose first rows predate a variable (``solver``, in
  config.HASHED_OFF_DEFAULT) holds it empty in those rows once a newer run's rows join them:
  they are still this sweep's trials while the sweep leaves the variable at its default, and
  are not run again. A row holding another value than the sweep's is run again."""
  assert "solver" in config.HASHED_OFF_DEFAULT and config.FIELDS["solver"].default == "newton"
  committed = _committed_grid(tmp_path)  # 2 trials per point, 4 points
  df = pd.read_parquet(committed / "trials.parquet")
  assert (df["solver"] == "newton").all()
  df.loc[df["trial"] == 0, "solver"] = None  # the older run's rows
  df.loc[(df["point_id"] == 2) & (df["trial"] == 1), "solver"] = "cg"  # not this sweep's
  df.to_parquet(committed / "trials.parquet", index=False)
  bigger = sweep.load(write(tmp_path, GRID.replace("trials = 2", "trials = 3"), "b.toml"))
  logs = []
  res = sweep.run_sweep(bigger, committed, force=True, log=logs.append)
  assert res.reused == 7 and res.ran == 5, logs
  assert any("7 of its 8 trials are this sweep's" in m for m in logs)
  assert any("they differ from it: 1 in solver)" in m for m in logs), logs
  fresh = sweep.run_sweep(bigger, tmp_path / "fresh")
  cols = ["point_id", "trial", "seed", *METRICS]
  pd.testing.assert_frame_equal(res.trials[cols], fresh.trials[cols])


def test_superseded_checkpoint_files_are_pruned(tmp_path):
  """A checkpoint file goes once each of its rows has finished (same physics) or been
  checkpointed again in a newer file; one with any row still needed stays."""
  parts = tmp_path / sweep.PARTS
  parts.mkdir()

  def ckpt(seq, rows):
    pid, tr, h = zip(*rows, strict=True)
    np.savez(
      parts / f"inflight-{seq:06d}.npz",
      point_id=np.array(pid),
      trial=np.array(tr),
      point_hash=np.array(h),
    )

  ckpt(1, [(0, 1, "a"), (0, 2, "a")])  # 0/1 finished, 0/2 checkpointed again in 3: pruned
  ckpt(2, [(0, 4, "a")])  # 0/4 still in flight only here: kept
  ckpt(3, [(0, 2, "a"), (1, 0, "a")])  # the newest of 0/2: kept
  ckpt(4, [(1, 1, "b")])  # finished, but with other physics (hash b): kept
  (parts / "inflight-000005.npz").write_bytes(b"not a checkpoint")  # unreadable: left alone
  sweep._prune_inflight(tmp_path, {0: "a", 1: "a"}, done={(0, 1), (1, 1)})
  assert sorted(p.name for p in parts.iterdir()) == [
    "inflight-000002.npz",
    "inflight-000003.npz",
    "inflight-000004.npz",
    "inflight-000005.npz",
  ]
  found = sweep._read_inflight(tmp_path, {0: "a", 1: "a"}, done={(0, 1), (1, 1)})
  assert {k: v[0].name for k, v in found.items()} == {
    (0, 2): "inflight-000003.npz",
    (0, 4): "inflight-000002.npz",
    (1, 0): "inflight-000003.npz",
  }


def test_interrupted_pool_writes_its_finished_trials(tmp_path, monkeypatch):
  """Ctrl-C in the middle of a pool (3 slots, 16 trials): the trials finished by then are
  written before it stops and those in flight checkpointed; the resumed sweep continues them
  and runs the others, to exactly the table of an uninterrupted run."""
  text = (
    GRID.replace('name = "grid"', 'name = "pool"')
    .replace("trials = 2", "trials = 4")
    .replace("trajectory_trials = 1", "trajectory_trials = 0")
  )
  s = sweep.load(write(tmp_path, text))
  monkeypatch.setattr(sweep.chunk, "FLUSH_S", 1e9)  # no periodic writes: only the interrupt's
  at = []

  def factory(_total):
    def bar(done, _n):
      if done >= 5:
        at.append(done)
        raise KeyboardInterrupt

    return bar

  with pytest.raises(KeyboardInterrupt):
    sweep.run_sweep(s, tmp_path / "out", chunk=3, progress_factory=factory)
  parts = sweep._part_files(tmp_path / "out")
  assert len(parts) == 1 and len(pd.read_parquet(parts[0])) == at[0]
  # The trials in flight were checkpointed, and the resumed pool continues them.
  flights = sorted((tmp_path / "out" / "parts").glob(sweep.INFLIGHT))
  assert len(flights) == 1
  with np.load(flights[0]) as z:
    assert 1 <= len(z["trial"]) <= 3 and z["carry.0"].shape[0] == len(z["trial"])
    n_flight = len(z["trial"])
  logs = []
  res = sweep.run_sweep(s, tmp_path / "out", chunk=3, log=logs.append)
  assert res.reused == at[0] and res.ran == 16 - at[0]
  assert f"{n_flight} continue from checkpoints" in logs[0]
  assert not list((tmp_path / "out" / "parts").glob(sweep.INFLIGHT))  # spent once finished
  fresh = sweep.run_sweep(s, tmp_path / "fresh")
  cols = ["point_id", "trial", "seed", *METRICS]
  pd.testing.assert_frame_equal(res.trials[cols], fresh.trials[cols])


def _stop_after(monkeypatch, n_steps: int) -> None:
  """Interrupts a C-engine sweep at its pool's first progress check after ``n_steps`` control
  steps (as a signal would, between control steps)."""
  import threading

  from mjx_swarm.engines import mujoco as mj

  stop = threading.Event()
  monkeypatch.setattr(sweep.chunk, "_STOP", stop)
  advance, calls = mj.MujocoStepper.advance, [0]

  def counted(self):
    calls[0] += 1
    if calls[0] == n_steps:
      stop.set()
    return advance(self)

  monkeypatch.setattr(mj.MujocoStepper, "advance", counted)


def _assert_same_results(res, fresh) -> pd.DataFrame:
  """``res`` has ``fresh``'s trials and trajectories exactly; returns its trajectories, sorted."""
  cols = ["point_id", "trial", "seed", *METRICS]
  pd.testing.assert_frame_equal(res.trials[cols], fresh.trials[cols])
  key = ["point_id", "trial", "t_s"]
  got, want = (
    t.sort_values(key).reset_index(drop=True) for t in (res.trajectories, fresh.trajectories)
  )
  pd.testing.assert_frame_equal(got[want.columns], want)
  return got


def test_interrupted_pool_keeps_its_recorded_trials_and_their_frames(tmp_path, monkeypatch):
  """Ctrl-C with recorded (trajectory) trials in flight, off their frame grid (stopped at
  the pool's check after 25 steps, so 30 control steps in, with a frame every 4): they are
  checkpointed with their frames so far, and the resumed sweep continues them on the same
  grid, so its trials and trajectories are exactly an uninterrupted run's. A recorded trial
  that ends before an interrupt is written then, with its trajectory (the second interrupt
  below)."""
  text = (
    GRID.replace('name = "grid"', 'name = "recpool"')
    .replace("trials = 2", "trials = 3")
    .replace("trajectory_trials = 1", "trajectory_trials = 2\ntrajectory_every_s = 0.4")
  )
  s = sweep.load(write(tmp_path, text))
  monkeypatch.setattr(sweep.chunk, "FLUSH_S", 1e9)
  fresh = sweep.run_sweep(s, tmp_path / "fresh")
  n_rec = int((fresh.trials.trial < 2).sum())
  out = tmp_path / "out"

  with monkeypatch.context() as m:
    _stop_after(m, 25)
    with pytest.raises(KeyboardInterrupt):
      sweep.run_sweep(s, out, chunk=3)
  assert not sweep._part_files(out)  # nothing had ended
  (flight,) = sorted((out / "parts").glob(sweep.INFLIGHT))
  with np.load(flight) as z:
    jobs = list(zip(z["point_id"].tolist(), z["trial"].tolist(), strict=True))
    rec_rows = [r for r, j in enumerate(jobs) if j[1] < 2]
    assert len(rec_rows) == 4 and len(jobs) == 4  # the first pool: its four recorded trials
    assert sorted(set(z["traj.row"].tolist())) == rec_rows
    assert z["traj.t_s"].max() == pytest.approx(2.8)  # frames at 0, 0.4, ..., 2.8 s
    n_frames = len(z["traj.t_s"])
  assert n_frames == 4 * 8
  # The session that finished no trial still records its time and what it left in flight.
  first = json.loads((out / "parts" / "sweep.json").read_text())["sessions"][-1]
  assert first["trials_run"] == 0 and first["trials_in_flight_saved"] == 4
  assert first["wall_s"] > 0

  # Resumed, then interrupted again after the recorded trials have ended (40 steps each).
  with monkeypatch.context() as m:
    _stop_after(m, 20)
    with pytest.raises(KeyboardInterrupt):
      sweep.run_sweep(s, out, chunk=3)
  written = pd.concat([pd.read_parquet(p) for p in sweep._part_files(out)])
  assert set(written.trial) == {0, 1} and len(written) == 4
  traj_parts = sorted((out / "parts").glob("part-*.traj.parquet"))
  assert len(traj_parts) == 1 and len(pd.read_parquet(traj_parts[0])) > n_frames

  res = sweep.run_sweep(s, out, chunk=3)
  assert res.reused == 4 and res.ran == len(fresh.trials) - 4
  prov = json.loads((out / "provenance.json").read_text())
  assert prov["sessions"][0]["wall_s"] == first["wall_s"]
  assert prov["wall_s"] == pytest.approx(sum(x["wall_s"] for x in prov["sessions"]))
  got = _assert_same_results(res, fresh)
  assert got.groupby(["point_id", "trial"]).t_s.min().eq(0).all()
  assert len(got.groupby(["point_id", "trial"])) == n_rec


def test_recorded_checkpoints_off_the_grid_of_fresh_recorded_trials_start_again(
  tmp_path, monkeypatch, capsys
):
  """Point 0 alone (``--points 0``) is interrupted 30 steps into its recorded trials (a frame
  every 4 steps); the full sweep then pools them with point 1's fresh recorded trials, whose
  grid starts at step 0, so no phase serves both: the checkpointed ones start again, recorded,
  it says so, and the results are an uninterrupted run's."""
  text = GRID.replace('name = "grid"', 'name = "offgrid"').replace(
    "trajectory_trials = 1", "trajectory_trials = 2\ntrajectory_every_s = 0.4"
  )
  s = sweep.load(write(tmp_path, text))
  monkeypatch.setattr(sweep.chunk, "FLUSH_S", 1e9)
  out = tmp_path / "out"
  with monkeypatch.context() as m:
    _stop_after(m, 25)
    with pytest.raises(KeyboardInterrupt):
      sweep.run_sweep(s, out, chunk=3, points=[0])
  (flight,) = sorted((out / "parts").glob(sweep.INFLIGHT))
  with np.load(flight) as z:
    assert sorted(zip(z["point_id"].tolist(), z["trial"].tolist(), strict=True)) == [(0, 0), (0, 1)]
  capsys.readouterr()
  res = sweep.run_sweep(s, out, chunk=3)
  assert "2 recorded trials start again" in capsys.readouterr().err
  fresh = sweep.run_sweep(s, tmp_path / "fresh")
  _assert_same_results(res, fresh)


def test_a_signal_after_a_pools_last_check_stops_the_next_pool():
  """A SIGTERM landing in a pool's final control step (after its last check) is not dropped:
  at the pool's exit its handler runs (the sweep's sets its stop flag) without raising out of
  the pool, whose finished trials are then returned, and the next pool stops at its first
  check, once. (Dropped, it let a sweep run on to the end: test_sigterm_stops_a_sweep_like_ctrl_c
  failed so, once, on a quiet machine.)"""
  import os
  import signal

  from mjx_swarm.engines import pool

  calls = []

  def handler(signum, _frame):
    calls.append(signum)
    raise KeyboardInterrupt

  old = signal.signal(signal.SIGTERM, handler)
  try:
    with pool.SafePoints() as safe:
      safe.check()
      os.kill(os.getpid(), signal.SIGTERM)  # after the last check
      [i for i in range(1000)]  # the handler runs between bytecodes
    assert calls == [signal.SIGTERM]  # at exit, and the KeyboardInterrupt held back
    with pytest.raises(KeyboardInterrupt), pool.SafePoints() as safe:
      safe.check()
    with pool.SafePoints() as safe:  # once only
      safe.check()
    assert signal.getsignal(signal.SIGTERM) is handler
  finally:
    signal.signal(signal.SIGTERM, old)
    pool._LATE.clear()


@pytest.mark.slow
def test_sigterm_stops_a_sweep_like_ctrl_c(tmp_path):
  """A scheduler's SIGTERM: the CLI writes the finished trials, says how to resume, exits 130;
  the same command then finishes the sweep with every trial once."""
  import os
  import signal
  import subprocess
  import sys

  text = (
    GRID.replace('name = "grid"', 'name = "term"')
    .replace("trials = 2", "trials = 20")
    .replace("trajectory_trials = 1", "trajectory_trials = 0")
    .replace("timeout_s = 4.0", "timeout_s = 60.0")
  )  # runs well past the first write (10 s)
  path = write(tmp_path, text)
  out = tmp_path / "out"
  cmd = [
    sys.executable,
    "-m",
    "mjx_swarm.cli",
    "sweep",
    str(path),
    "--out",
    str(out),
    "--chunk",
    "2",
    "--quiet",
  ]
  env = dict(os.environ, JAX_PLATFORMS="cpu")
  proc = subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, text=True)
  lines = []
  while not any("trials written" in x for x in lines):  # the first periodic write (10 s)
    line = proc.stderr.readline()
    assert line, "".join(lines)[-2000:]
    lines.append(line)
  proc.send_signal(signal.SIGTERM)
  _, err = proc.communicate(timeout=120)
  assert proc.returncode == 130, err[-2000:]
  assert "interrupted: finished trials are saved" in err
  saved = sum(len(pd.read_parquet(p)) for p in sweep._part_files(out))
  first = int(next(x for x in lines if "trials written" in x).split(": ")[1].split("/")[0])
  assert first <= saved < 80
  done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
  assert done.returncode == 0, done.stderr[-2000:]
  assert f"({80 - saved} run now, {saved} resumed)" in done.stdout
  df = pd.read_parquet(out / "trials.parquet")
  assert len(df) == 80 and not df.duplicated(["point_id", "trial"]).any()


def test_diverged_point_marked_and_others_unaffected(tmp_path):
  """A legitimate blow-up: at dt_s = 0.05 (the upper limit) MuJoCo cannot make a contact stiffer
  than a time constant of 2 dt, so a 5 mm thin object (in range) falls through the floor in its
  first control step and is marked diverged (flipped / left the floor). A 10 cm object sinks a
  few mm and is fine. Both points share dt_s, so they run in one batch; the normal point's
  trials equal those of a sweep without the absurd point."""
  head = 'name = "div"\nseed = 1\ntrials = 3\nbackend = "mujoco"\ntrajectory_trials = 0\n'
  base = base_table(timeout_s=3.0, dt_s=0.05)
  normal = "[[points]]\nobject_height_m = 0.10\n"
  absurd = "[[points]]\nobject_height_m = 0.005\n"
  both = sweep.load(write(tmp_path, head + base + normal + absurd))
  assert len(sweep.groups(both, "mujoco")) == 1
  res = sweep.run_sweep(both, tmp_path / "both")
  bad = res.trials[res.trials.point_id == 1]
  assert list(bad.status) == ["diverged"] * 3
  alone = sweep.run_sweep(
    sweep.load(write(tmp_path, head + base + normal, "n.toml")), tmp_path / "alone"
  )
  good = res.trials[res.trials.point_id == 0].reset_index(drop=True)
  assert (good.status != "diverged").all()
  pd.testing.assert_frame_equal(good[["seed", *METRICS]], alone.trials[["seed", *METRICS]])
  summary = api.summary(res.trials)
  assert summary.attrs["diverged"] == 3
  assert summary.loc["time_s", "n"] == (good.status == "success").sum()


BAD_FILES = [
  ("name = 'x'\nseed = 0\ntrials = [", "not valid TOML"),
  ("seed = 0\ntrials = 2\ncolour = 'red'", "colour"),
  ("seed = 0\ntrials = 2\n[base]\nn_robot = 3", "n_robot"),
  ("seed = 0\ntrials = 2\n[axes]\nwibble = [1, 2]", "wibble"),
  ("seed = 0\ntrials = 2\n[[points]]\nobject_colour = 'red'", "object_colour"),
  ("trials = 2", "seed"),
  ("seed = 0", "trials"),
  ("seed = 0\ntrials = 'many'", "trials"),
  ("seed = 0\ntrials = 0", "trials"),
  ("seed = -1\ntrials = 2", "seed"),
  ("seed = 0\ntrials = 2\nbackend = 'gpu'", "backend"),
  ("seed = 0\ntrials = 2\n[base]\nn_robots = 2.5", "n_robots"),
  ("seed = 0\ntrials = 2\n[base]\nobject_size_m = 'big'", "object_size_m"),
  ("seed = 0\ntrials = 2\n[base]\nobject_shape = 3", "object_shape"),
  ("seed = 0\ntrials = 2\n[base]\nobject_shape = 'star'", "object_shape"),
  ("seed = 0\ntrials = 2\n[base]\nrobot_collisions = 1", "robot_collisions"),
  ("seed = 0\ntrials = 2\n[base]\nobject_vertices = 'square'", "object_vertices"),
  ("seed = 0\ntrials = 2\n[base]\nobject_size_m = [0.2, 0.3]", "object_size_m"),
  ("seed = 0\ntrials = 2\n[axes]\nobject_size_m = []", "axes.object_size_m"),
  ("seed = 0\ntrials = 2\n[axes]\nobject_size_m = 0.3", "axes.object_size_m"),
  ("seed = 0\ntrials = 2\n[axes]\nobject_size_m = [0.3, 20.0]", "object_size_m"),
  ("seed = 0\ntrials = 2\n[axes]\ndt_s = [0.01, 0.5]", "dt_s"),
  ("seed = 0\ntrials = 2\n[base]\nobject_size_m = 3.0", "object_size_m"),  # > arena
  ("seed = 0\ntrials = 2\n[axes]\nn_robots = [20, 400]", "n_robots"),  # no room to start
  ("seed = 0\ntrials = 2\n[base]\ninit_x_min_m = 1.0", "init_x"),
  ("seed = 0\ntrials = 2\n[axes]\nn_robots = [2]\n[[points]]\nn_robots = 3", "n_robots"),
  ("seed = 0\ntrials = 2\n[[points]]\n", "points[0]"),
  ("seed = 0\ntrials = 2\npoints = 3", "points"),
  ("seed = 0\ntrials = 2\nname = 'a b'", "name"),
  ("seed = 0\ntrials = 2\ntrajectory_every_s = 0", "trajectory_every_s"),
]


@pytest.mark.parametrize("text,field", BAD_FILES)
def test_bad_sweep_files_are_refused(tmp_path, text, field):
  with pytest.raises(config.ScenarioError) as e:
    sweep.load(write(tmp_path, text))
  assert isinstance(e.value, sweep.SweepError)
  assert field in str(e.value)


def test_cli_refuses_bad_file_before_touching_results(tmp_path, capsys):
  out = tmp_path / "out"
  out.mkdir()
  (out / "trials.parquet").write_text("old")
  path = write(tmp_path, "seed = 0\ntrials = 2\n[axes]\nobject_size_m = [0.3, 20.0]")
  assert cli.main(["sweep", str(path), "--out", str(out)]) == 2
  err = capsys.readouterr().err
  assert err.startswith("error: ") and "object_size_m" in err and "[0.02, 10.0]" in err
  assert (out / "trials.parquet").read_text() == "old" and not (out / "parts").exists()
  assert cli.main(["sweep", str(path), "--trials", "0"]) == 2


def test_cli_sweep_trials_override_and_csv(tmp_path, capsys):
  path = write(tmp_path, GRID.replace("[2, 3]", "[2]").replace("[0.5, 1.0]", "[0.5]"))
  out = tmp_path / "out"
  assert cli.main(["sweep", str(path), "--trials", "1", "--out", str(out), "--csv", "--quiet"]) == 0
  df = pd.read_csv(out / "trials.csv")
  assert len(df) == 1 and not (out / "trials.parquet").exists()
  assert "1 trials" in capsys.readouterr().out


def test_shipped_sweep_files():
  root = Path(__file__).resolve().parents[1] / "sweeps"
  files = {p.stem: sweep.load(p) for p in root.glob("*.toml")}
  assert {"table1", "shape", "size", "robots", "density"} <= set(files)
  t1 = {p.scenario.object_shape: p.scenario for p in files["table1"].points}
  assert set(t1) == {"circle", "scalene_triangle", "rectangle"}
  assert all(p.scenario.n_robots == 20 for p in files["table1"].points)
  for shape, mass, height in [
    ("circle", 0.222, 0.10),
    ("scalene_triangle", 0.432, 0.14),
    ("rectangle", 0.160, 0.065),
  ]:
    assert t1[shape].object_mass_kg == pytest.approx(mass, rel=1e-9)
    assert t1[shape].object_height_m == height
  assert t1["circle"].object_size_m == 0.40
  tri = shapes.object_polygon("scalene_triangle", t1["scalene_triangle"].object_size_m)
  sides = sorted(np.linalg.norm(np.roll(tri, -1, axis=0) - tri, axis=1))
  np.testing.assert_allclose(sides, [0.45, 0.60, 0.75], rtol=1e-9)
  rect = shapes.object_polygon(
    "rectangle", t1["rectangle"].object_size_m, t1["rectangle"].object_aspect
  )
  np.testing.assert_allclose(np.ptp(rect, axis=0), [0.585, 0.135], rtol=1e-9)
  assert {p.scenario.object_shape for p in files["shape"].points} == set(shapes.SHAPES) - {
    "polygon",
    "random_polygon",
  }
  # One compile per shape on the MJX engines, whose programs run both controllers
  # (controller.mixed); one per (shape, controller) on the C engine, or with the merge off.
  for engine in ("mjx", "mjx-warp"):
    assert len(sweep.groups(files["shape"], engine)) == 6
    assert len(sweep.groups(files["shape"], engine, merge=False)) == 6 * len(config.CONTROLLERS)
  assert len(sweep.groups(files["shape"], "mujoco")) == 6 * len(config.CONTROLLERS)
  assert len(sweep.groups(files["shape"], "mujoco", merge=True)) == 6
  for name in ("shape", "size", "robots", "density"):  # the dissertation's four, both controllers
    assert {p.scenario.controller for p in files[name].points} == set(config.CONTROLLERS), name
  counts = [p.scenario.n_robots for p in files["robots"].points]
  # On MJX every count and controller share one compile (the unused robot slots are parked);
  # the C engine runs each count in arenas of its own size.
  assert min(counts) <= 2 and max(counts) >= 100
  assert len(sweep.groups(files["robots"], "mjx")) == 1
  assert len(sweep.groups(files["robots"], "mjx", merge=False)) == len(config.CONTROLLERS)
  assert len(sweep.groups(files["robots"], "mujoco")) == len(files["robots"].points)
  assert len({p.scenario.object_size_m for p in files["size"].points}) > 3
  assert len({p.scenario.object_density_kg_m2 for p in files["density"].points}) > 3
  for name, f in files.items():
    if name == "polygons":  # a cell is (controller, vertex count): 5 polygons x 4 aspects
      cells = {}
      for p in f.points:
        key = (p.scenario.controller, p.scenario.object_polygon_n_vertices)
        cells[key] = cells.get(key, 0) + f.trials
      assert min(cells.values()) >= 1000, cells
    else:
      assert f.trials >= 1000, name
    assert math.isfinite(f.seed)


def test_dt_convergence_repeats_table1_with_half_the_timestep():
  """The timestep rerun pairs with table1 trial by trial: the same points in the same order
  and the same seed, so every trial seed is table1's, and only dt_s differs (halved)."""
  root = Path(__file__).resolve().parents[1] / "sweeps"
  t1, fine = sweep.load(root / "table1.toml"), sweep.load(root / "dt_convergence.toml")
  assert len(t1.points) == len(fine.points) and fine.trials == t1.trials
  assert (fine.seed, fine.n_slots) == (t1.seed, t1.n_slots)
  for p, q in zip(t1.points, fine.points, strict=True):
    assert p.point_id == q.point_id
    assert q.scenario.dt_s == p.scenario.dt_s / 2 == config.Scenario().dt_s / 2
    assert q.scenario.control_dt_s == p.scenario.control_dt_s
    assert dataclasses.replace(q.scenario, dt_s=p.scenario.dt_s) == p.scenario


def test_robots_cg_repeats_the_robot_count_experiment_under_cg():
  """The CG twin of robots.toml pairs with it trial by trial: the same points in the same
  order and the same seed, so every trial seed is robots.toml's; only the solver differs, and
  it compiles as its own group (one per solver) on the MJX engines."""
  root = Path(__file__).resolve().parents[1] / "sweeps"
  newton, cg = sweep.load(root / "robots.toml"), sweep.load(root / "robots_cg.toml")
  assert len(newton.points) == len(cg.points) and cg.trials == newton.trials
  assert (cg.seed, cg.n_slots) == (newton.seed, newton.n_slots)
  for p, q in zip(newton.points, cg.points, strict=True):
    assert p.point_id == q.point_id and p.scenario.solver == "newton"
    assert (q.scenario.solver, q.scenario.solver_steps) == ("cg", 30)
    assert dataclasses.replace(q.scenario, solver="newton") == p.scenario
  assert sweep.groups(newton, "mjx-warp")[0].static.solver == "newton"
  assert [g.static.solver for g in sweep.groups(cg, "mjx-warp")] == ["cg"]


def test_provenance_names_the_commit_that_ran_not_the_one_at_the_end(tmp_path, monkeypatch):
  """A sweep that starts at one commit and is written after the checkout moved on records the
  commit it started from, at the top and in its session, and lists the sessions' commits."""
  calls = iter(["c0ffee1"] + ["beef002"] * 10)
  monkeypatch.setattr(api, "git_commit", lambda: next(calls))
  monkeypatch.setattr(api, "git_dirty", lambda: False)
  text = GRID.replace("trials = 2", "trials = 1").replace("[2, 3]", "[2]")
  res = sweep.run_sweep(sweep.load(write(tmp_path, text)), tmp_path / "out")
  prov = res.provenance
  assert [s["git_commit"] for s in prov["sessions"]] == ["c0ffee1"]
  assert prov["git_commit"] == "c0ffee1" and prov["git_dirty"] is False
  assert prov["session_commits"] == ["c0ffee1"]
  # Run again later: every trial is on disk, so the new session runs none and names no code.
  monkeypatch.setattr(api, "git_commit", lambda: "dead003")
  again = sweep.run_sweep(sweep.load(write(tmp_path, text)), tmp_path / "out").provenance
  assert [s["git_commit"] for s in again["sessions"]] == ["c0ffee1", "dead003"]
  assert again["git_commit"] == "c0ffee1" and again["session_commits"] == ["c0ffee1"]


def test_every_chunk_and_replay_of_a_group_runs_its_program(tmp_path, monkeypatch):
  """A group of both controllers (MJX engines) compiles one program, which runs both: a chunk
  that holds one controller's trials (``--points``) and a replay of one row run that program
  too, not the program of their own controller; with MJX_SWARM_MERGE_CONTROLLERS=off, and on
  the C engine, each controller has its own."""
  text = 'name = "mix"\nseed = 2\ntrials = 2\n' + base_table(timeout_s=1.0)
  text += '[axes]\ncontroller = ["seed", "chen2015"]\n'
  s = sweep.load(write(tmp_path, text))
  ran = []

  class Stop(Exception):
    pass

  def fake_run(prep, **_kw):
    ran.append(prep.static.controller)
    raise Stop

  monkeypatch.setattr(rollout, "run", fake_run)
  for backend in ("mjx", "mjx-warp"):
    with pytest.raises(Stop):
      sweep.run_sweep(s, tmp_path / backend, backend=backend, points=[1])
    with pytest.raises(Stop):
      sweep.replay(s, 0, 1, backend=backend)
  assert ran == [config.CONTROLLERS] * 4
  ran.clear()
  monkeypatch.setenv("MJX_SWARM_MERGE_CONTROLLERS", "off")
  with pytest.raises(Stop):
    sweep.replay(s, 1, 1, backend="mjx")
  monkeypatch.delenv("MJX_SWARM_MERGE_CONTROLLERS")
  with pytest.raises(Stop):
    sweep.replay(s, 1, 1, backend="mujoco")
  assert ran == ["chen2015", "chen2015"]


def test_checkpoints_resume_across_groupings_of_the_controllers(tmp_path, monkeypatch, capsys):
  """A pool of both controllers' trials (one group, as on the MJX engines; here the C engine
  with the merge forced, for speed), interrupted mid-run: its checkpoints hold every policy's
  memory, and the resumed run ends them exactly as an uninterrupted one. Resumed with one group
  per controller instead, and the reverse (one controller's group interrupted, resumed in the
  group of both: how a sweep checkpointed before the merge continues), each trial continues
  from its checkpoint with its own policy's memory; the program differs, so the trials end as
  the uninterrupted run's to rounding."""
  text = 'name = "mixc"\nseed = 4\ntrials = 4\nbackend = "mujoco"\ntrajectory_trials = 0\n'
  text += base_table(timeout_s=3.0) + '[axes]\ncontroller = ["seed", "chen2015"]\n'
  s = sweep.load(write(tmp_path, text))
  plan_mod = importlib.import_module("mjx_swarm.sweep.plan")
  cols = ["point_id", "trial", "seed", *METRICS]

  def interrupted(out, merge):
    with monkeypatch.context() as m:
      m.setattr(plan_mod, "merge_controllers", lambda _backend: merge)
      m.setattr(sweep.chunk, "FLUSH_S", 1e9)
      _stop_after(m, 12)
      with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(s, out, chunk=8)
    (flight,) = (out / "parts").glob(sweep.INFLIGHT)
    with np.load(flight) as z:
      return set(z["point_id"].tolist())

  def resumed(out, merge):
    monkeypatch.setattr(plan_mod, "merge_controllers", lambda _backend: merge)
    logs = []
    res = sweep.run_sweep(s, out, chunk=8, log=logs.append)
    assert "start again" not in capsys.readouterr().err
    return res, logs[0]

  assert interrupted(tmp_path / "out", True) == {0, 1}  # both controllers in flight
  shutil.copytree(tmp_path / "out", tmp_path / "split")
  res, log = resumed(tmp_path / "out", True)
  assert "8 continue from checkpoints" in log
  monkeypatch.setattr(plan_mod, "merge_controllers", lambda _backend: True)
  assert [g.static.controller for g in sweep.groups(s, "mujoco")] == [config.CONTROLLERS]
  fresh = sweep.run_sweep(s, tmp_path / "fresh", chunk=8)
  pd.testing.assert_frame_equal(res.trials[cols], fresh.trials[cols])
  split, log = resumed(tmp_path / "split", False)
  assert "8 continue from checkpoints" in log
  pd.testing.assert_frame_equal(split.trials[cols], fresh.trials[cols], rtol=1e-4)
  # One controller's group interrupted (the first group runs alone: 4 seed trials in flight),
  # resumed in the group of both.
  assert interrupted(tmp_path / "old", False) == {0}
  merged, log = resumed(tmp_path / "old", True)
  assert "4 continue from checkpoints" in log
  pd.testing.assert_frame_equal(merged.trials[cols], fresh.trials[cols], rtol=1e-4)


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # the dropped one
def test_a_sigterm_dropped_by_a_finaliser_still_stops_the_sweep(tmp_path):
  """The CLI's SIGTERM handler raises KeyboardInterrupt; raised inside a finaliser (a weakref
  callback during garbage collection) Python prints and drops it, and the sweep once ran on to
  its end (seen in CI). The handler records the interrupt first, so the pool stops at its next
  check: finished trials written, those in flight checkpointed."""
  import gc
  import signal
  import weakref

  from mjx_swarm.cli import sweep as cli_sweep

  class Doomed:
    pass

  d = Doomed()
  weakref.finalize(d, cli_sweep._interrupt, signal.SIGTERM, None)
  try:
    del d
    gc.collect()  # the handler ran; its KeyboardInterrupt was dropped
    assert sweep.chunk._STOP.is_set()
    s = sweep.load(write(tmp_path, GRID.replace("trials = 2", "trials = 3")))
    with pytest.raises(KeyboardInterrupt):
      sweep.run_sweep(s, tmp_path / "out", chunk=2)
  finally:
    sweep.chunk._STOP.clear()
  assert list((tmp_path / "out" / "parts").glob(sweep.INFLIGHT))  # in flight, checkpointed


def test_the_solver_variable_builds_each_engines_model_and_splits_compile_groups():
  """``solver`` and ``solver_iterations`` set the arena's MJCF option (the C engine's and MJX's
  model), 0 iterations meaning the count the physics checks pass with; a sweep over the solver
  has one compile group per solver on every engine, and its points hash apart."""
  import mujoco

  from mjx_swarm import scene

  def opt(**kw):
    m = scene.build_model(config.make(**kw))
    return m.opt.solver, m.opt.iterations

  assert opt() == (mujoco.mjtSolver.mjSOL_NEWTON, 8)
  assert opt(solver="cg") == (mujoco.mjtSolver.mjSOL_CG, 30)
  assert opt(solver="cg", solver_iterations=12) == (mujoco.mjtSolver.mjSOL_CG, 12)
  assert opt(solver_iterations=5) == (mujoco.mjtSolver.mjSOL_NEWTON, 5)
  sw = sweep.parse(
    {"name": "solvers", "seed": 0, "trials": 1, "axes": {"solver": ["newton", "cg"]}}
  )
  for backend in ("mujoco", "mjx", "mjx-warp"):
    assert len(sweep.groups(sw, backend)) == 2, backend
  hashes = {sweep.point_hash(sw, p.point_id, "mujoco") for p in sw.points}
  assert len(hashes) == 2
  with pytest.raises(config.ScenarioError, match=r"solver: 'pgs' is not one of \['newton', 'cg'\]"):
    config.make(solver="pgs")
  with pytest.raises(sweep.SweepError, match="solver"):
    sweep.parse({"name": "bad", "seed": 0, "trials": 1, "axes": {"solver": ["newton", "pgs"]}})


def test_a_new_variable_at_its_default_keeps_the_committed_hashes():
  """``Scenario.hashed`` leaves out the variables added after results were committed
  (``config.HASHED_OFF_DEFAULT``) while at their default, so the committed Warp runs of Table I
  and density still have this code's fingerprints, and the size study in progress (BENCHMARKS.md,
  twenty-second session) still resumes: its parts and checkpoints have this code's point hashes.
  A value off the default hashes apart."""
  import io
  import json
  import tarfile

  root = Path(__file__).resolve().parent.parent
  res = root / "analysis" / "results"
  if not (res / "benchmarks/s22/size_in_progress.tgz").is_file():
    pytest.skip("no committed results")
  for folder, name in (("table1_warp_h100", "table1"), ("density_warp", "density")):
    prov = json.loads((res / folder / "data" / "provenance.json").read_text())
    sw = sweep.load(root / "sweeps" / f"{name}.toml", trials=prov["trials_per_point"])
    assert sw.fingerprint("mjx-warp") == prov["sweep_hash"], folder
  size = sweep.load(root / "sweeps" / "size.toml")
  with tarfile.open(res / "benchmarks/s22/size_in_progress.tgz") as tar:
    pairs = set()
    for n in tar.getnames():
      raw = io.BytesIO(tar.extractfile(n).read()) if n.startswith("size/parts/") else None
      if raw is not None and n.endswith(".parquet"):
        t = pd.read_parquet(raw, columns=["point_id", "point_hash"])
        pairs |= set(zip(t.point_id.tolist(), t.point_hash.tolist(), strict=True))
      elif raw is not None and n.endswith(".npz"):
        z = np.load(raw)
        pairs |= set(zip(z["point_id"].tolist(), z["point_hash"].tolist(), strict=True))
  assert {pid for pid, _ in pairs} == {p.point_id for p in size.points}
  assert all(h == sweep.point_hash(size, pid, "mjx-warp") for pid, h in pairs)
  s = config.make()
  assert not set(config.HASHED_OFF_DEFAULT) & set(s.hashed())
  assert s.hashed() == {k: v for k, v in dataclasses.asdict(s).items() if k in s.hashed()}
  moved = dataclasses.replace(s, solver="cg")
  assert moved.hashed()["solver"] == "cg" and "solver_iterations" not in moved.hashed()
