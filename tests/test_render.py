"""Rendering: videos of short trials, colours at the robots, determinism, replay from results."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import BEHIND, TRANSPORT
from PIL import Image

from mjx_swarm import api, cli, config, controller, render, rollout

SCENARIO = dict(n_robots=6, timeout_s=4.0)
EVERY = 2


@pytest.fixture(scope="module")
def trial():
  """One short trial (seed 0, point 0, trial 0, as `render` picks by default), recorded."""
  s = config.make(**SCENARIO)
  job = render.job_from_scenario(s, 0, 0, [0])
  result = render.simulate(job, EVERY)
  geom = render.geometry(s, 640, job.labels[0])
  return s, job, result, geom


@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")  # imageio-ffmpeg's fork + exec
def test_video_has_the_expected_frames_and_size(trial, tmp_path, capsys):
  import imageio.v2 as iio

  s, _, result, geom = trial
  fps, hold = 10, 0.5
  rc = cli.main(
    [
      "render",
      "--n-robots",
      str(s.n_robots),
      "--timeout-s",
      str(s.timeout_s),
      "--every",
      str(EVERY),
      "--fps",
      str(fps),
      "--hold",
      str(hold),
      "--out",
      str(tmp_path),
    ]
  )
  assert rc == 0
  out = capsys.readouterr().out
  video = tmp_path / "render_p0_t0.mp4"
  assert video.exists() and video.stat().st_size > 0 and str(video) in out
  with iio.get_reader(video, format="FFMPEG") as reader:
    frames = [f for f in reader.iter_data()]
  n_rec = result.recording["steps"].shape[0]
  assert len(frames) == n_rec + round(hold * fps)
  h16, w16 = -(-geom.height // 16) * 16, -(-geom.width // 16) * 16
  assert frames[0].shape == (h16, w16, 3)
  still = np.asarray(Image.open(tmp_path / "render_p0_t0.png").convert("RGB"))
  assert still.shape == frames[0].shape
  # The decoded video is the drawn frames up to codec loss.
  drawn = render.render_frames([geom], result.recording, result.table)
  mid = n_rec // 2
  assert np.abs(frames[mid].astype(int) - drawn[mid].astype(int)).mean() < 6


def test_gif_holds_every_frame(trial, tmp_path):
  s, _, result, geom = trial
  frames = render.render_frames([geom], result.recording, result.table, hold_frames=3)
  path = render.write_video(frames, tmp_path / "t.gif", fps=20)
  with Image.open(path) as im:
    total_ms, n = 0, 0
    for k in range(im.n_frames):
      im.seek(k)
      total_ms += im.info["duration"]
      n += 1
    assert im.size == (frames[0].shape[1], frames[0].shape[0])
  assert n <= len(frames)  # Pillow merges identical frames into a longer one
  assert total_ms == pytest.approx(len(frames) * 50, abs=len(frames))


def test_robots_are_drawn_in_their_behaviour_colours(trial):
  s, _, result, geom = trial
  rec = result.recording
  beh = rec["behaviour"][:, 0, : s.n_robots]
  i = int(np.argmax([len(set(b.tolist())) for b in beh]))  # the most varied frame
  frame = render.frame_of(rec, i, 0)
  img = render.draw_frame(geom, frame, rec["obj_pose"][: i + 1, 0, :2])
  assert img.shape == (geom.height, geom.width, 3) and img.dtype == np.uint8
  for (x, y, th), b in zip(
    frame["robot_pose"][: s.n_robots], frame["behaviour"][: s.n_robots], strict=True
  ):
    # Half a radius behind the centre: inside the disc, clear of the heading line.
    p = (x - 0.5 * s.robot_radius_m * math.cos(th), y - 0.5 * s.robot_radius_m * math.sin(th))
    r, c = geom.pixel_index(p)
    want = controller.BEHAVIOUR_COLOURS[controller.BEHAVIOURS[int(b)]]
    assert tuple(img[r, c]) == want, (i, b)


def test_synthetic_frame_colours_and_transform():
  s = config.make(n_robots=5, camera_range_m=0.01)
  geom = render.geometry(s, 480)
  poses = np.array(
    [[-1.5, 0.9, 0.0], [-0.5, 0.9, 1.0], [0.5, 0.9, 2.0], [1.5, 0.9, -1.0], [0.0, -0.9, 3.0]]
  )
  frame = dict(
    robot_pose=poses,
    obj_pose=np.array([-1.25, 0.0, 0.3]),
    behaviour=np.arange(5),
    done=False,
    path_length_m=0.0,
    angular_error_rad=0.0,
    steps=0,
  )
  img = render.draw_frame(geom, frame, np.zeros((0, 2)))
  for (x, y, th), b in zip(poses, range(5), strict=True):
    r, c = geom.pixel_index(
      (x - 0.5 * s.robot_radius_m * math.cos(th), y - 0.5 * s.robot_radius_m * math.sin(th))
    )
    assert tuple(img[r, c]) == render.behaviour_colour(b)
  assert tuple(img[geom.pixel_index(s.goal_pos)]) == render.GOAL_FILL
  # Inside the object, off its orientation line.
  assert tuple(img[geom.pixel_index((-1.25, -0.1))]) == render.OBJECT_FILL
  # The transform: arena corners on the walls' inner edge, y up, x right.
  (c0, r0), (c1, r1) = geom.world_to_px([(-2.0, 1.25), (2.0, -1.25)])
  assert c0 < c1 and r0 < r1 and r0 > geom.header
  assert c1 - c0 == pytest.approx(geom.scale * s.arena_width_m)
  assert tuple(img[int(r0) + 4, int(c0) - 2]) == render.WALL
  assert tuple(img[int(r0) + 4, int(c0) + 4]) == render.FLOOR


def test_rendering_is_deterministic(trial):
  s, job, result, geom = trial
  a = render.render_frames([geom], result.recording, result.table)
  b = render.render_frames([geom], result.recording, result.table)
  assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
  # Simulating and rendering the same trial again gives the same frames.
  c, again = render.render_job(job, every=EVERY, width=geom.width)
  assert len(c) == len(a) and all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))
  assert again.table["time_s"][0] == result.table["time_s"][0]


def test_recording_does_not_change_the_simulation(trial):
  s, job, result, _ = trial
  prep = rollout.prepare(job.scenarios, job.seeds)
  plain = rollout.run(prep, backend="mujoco", record_every=0)
  for k in ("status", "time_s", "path_length_m", "angular_error_deg"):
    assert np.array_equal(plain.table[k], result.table[k]), k


def test_grid_tiles_arenas(trial):
  s, _, result, geom = trial
  rec = {k: np.repeat(v, 3, axis=1) for k, v in result.recording.items()}
  table = {k: np.repeat(v, 3) for k, v in result.table.items()}
  frames = render.render_frames([geom] * 3, rec, table, grid=(2, 2))
  h = 2 * geom.height + 4
  w = 2 * geom.width + 4
  assert frames[0].shape == (-(-h // 16) * 16, -(-w // 16) * 16, 3)
  left = frames[0][: geom.height, : geom.width]
  alone = render.draw_frame(
    geom, render.frame_of(result.recording, 0, 0), result.recording["obj_pose"][:1, 0, :2]
  )
  assert np.array_equal(left, alone)
  assert render.grid_shape(1) == (1, 1) and render.grid_shape(4) == (2, 2)
  assert render.grid_shape(5) == (2, 3)
  with pytest.raises(ValueError):
    render.render_frames([geom] * 3, rec, table, grid=(1, 2))


def test_replay_from_results_table(tmp_path, capsys):
  """Rows of a table with two robot counts replay with the table's padding and their seed."""
  s4, s6 = config.make(n_robots=4, timeout_s=3.0), config.make(n_robots=6, timeout_s=3.0)
  df, _ = api.run_trials([s4, s4, s6], [0, 0, 1], [0, 1, 0], seed=7, backend="mujoco")
  api.write_results(df, tmp_path / "res")
  rc = cli.main(
    [
      "render",
      "--results",
      str(tmp_path / "res"),
      "--point",
      "0",
      "--trials",
      "2",
      "--every",
      "5",
      "--hold",
      "0",
      "--gif",
      "--out",
      str(tmp_path / "video"),
    ]
  )
  captured = capsys.readouterr()
  assert rc == 0, captured.err
  assert "warning" not in captured.err, captured.err  # the replay matched the table
  assert (tmp_path / "video" / "render_p0_t0-1.gif").exists()
  job = render.job_from_results(tmp_path / "res" / "trials.parquet", 0, [1])
  assert job.n_slots == 6 == df["n_slots"][1] and job.scenarios == [s4]  # run_trials pads to 6
  assert job.seeds == [rollout.trial_seed(7, 0, 1)] == [int(df["seed"][1])]
  # Errors: a missing row, and scenario options together with --results.
  assert (
    cli.main(
      ["render", "--results", str(tmp_path / "res"), "--point", "5", "--out", str(tmp_path / "v")]
    )
    == 2
  )
  assert (
    cli.main(
      [
        "render",
        "--results",
        str(tmp_path / "res"),
        "--n-robots",
        "3",
        "--out",
        str(tmp_path / "v"),
      ]
    )
    == 2
  )
  err = capsys.readouterr().err
  assert "no row with point_id 5" in err and "--n-robots" in err


def test_scenario_of_row_reads_polygon_vertices():
  import pandas as pd

  s = config.make(object_shape="polygon", object_vertices=((0, 0), (1, 0), (0.2, 0.8)))
  row = pd.Series(s.as_row())
  assert render.scenario_of_row(row) == s
  row = pd.Series(config.Scenario().as_row())
  assert render.scenario_of_row(row) == config.Scenario()


@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")
def test_default_render_shows_the_first_successful_trial(tmp_path, capsys):
  """Without --trial, render shows the first of trials 0-7 that succeeds, and says so; the
  title names its outcome."""
  s = config.make(**TRANSPORT)
  df, _ = api.run_trials([s] * 8, [0] * 8, list(range(8)), 0, backend="mujoco")
  first = int(df.trial[df.status == "success"].iloc[0])
  assert first > 0  # trial 0 times out: the default must look past it
  assert render.first_success(s, 0, 0) == first
  args = [f"--{k.replace('_', '-')}={v}" for k, v in TRANSPORT.items()]
  rc = cli.main(["render", *args, "--every", "10", "--hold", "0", "--out", str(tmp_path)])
  assert rc == 0
  out = capsys.readouterr()
  assert (tmp_path / f"render_p0_t{first}.mp4").exists()
  assert f"rendering trial {first}, the first of trials 0-7 that succeeds" in out.err
  time_s = float(df.time_s[df.trial == first].iloc[0])
  assert f"point 0 trial {first}: SUCCESS" in out.out
  assert render.outcome(dict(status="success", time_s=time_s)) == f"success at {time_s:.1f} s"
  assert render.outcome(dict(status="diverged", time_s=np.nan, diverged_at_s=3.0)) == (
    "diverged at 3.0 s"
  )


def test_header_legend_names_the_object_and_the_goal(trial):
  """The header's second line carries a legend: a box in the object's colour and a disc in the
  goal's, beside the words."""
  s, _, result, geom = trial
  frame = {k: v[0, 0] for k, v in result.recording.items()}
  img = render.draw_frame(geom, frame, np.zeros((0, 2)), supersample=1)
  band = img[: geom.header].reshape(-1, 3)
  for colour in (render.OBJECT_FILL, render.GOAL_FILL):
    assert (band == np.asarray(colour, np.uint8)).all(axis=1).sum() > 10, colour


@pytest.mark.slow
def test_render_replays_a_warp_row_on_its_own_engine(tmp_path, capsys):
  """A row of an mjx-warp run renders on mjx-warp (its backend column), padded as replay pads
  it, to the row's own status and time."""
  from mjx_swarm.engines import warp

  if not warp.available():
    pytest.skip("warp-lang is not installed")
  # The robots start behind the object (the goal hidden), so they push it within the 3 s.
  s = config.make(**{**TRANSPORT, **BEHIND, "timeout_s": 3.0})
  df, _ = api.run_trials([s] * 2, [0] * 2, [0, 1], seed=3, backend="mjx-warp")
  assert df.path_length_m[1] > 1e-4  # the row's metrics say which engine computed it
  api.write_results(df, tmp_path / "res")
  assert render.job_from_results(tmp_path / "res", 0, [1]).backend == "mjx-warp"
  rc = cli.main(
    [
      "render",
      "--results",
      str(tmp_path / "res"),
      "--point",
      "0",
      "--trial",
      "1",
      "--every",
      "10",
      "--hold",
      "0",
      "--gif",
      "--out",
      str(tmp_path / "video"),
    ]
  )
  captured = capsys.readouterr()
  assert rc == 0, captured.err
  assert "warning" not in captured.err, captured.err  # the replay matched the row
  assert (tmp_path / "video" / "render_p0_t1.gif").exists()
