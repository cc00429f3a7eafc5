"""Beyond-the-dissertation analyses (faults, noise, scalability, random polygons, obstacle
course) on small synthetic trials tables, against independent pandas computations."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from analysis import beyond, report

Z = 1.959963984540054
N_BOOT = 40
WALL = str((((-0.1, -0.8), (0.1, -0.8), (0.1, 0.45), (-0.1, 0.45)),))
DEFAULTS = {
  "object_shape": "circle",
  "n_robots": 20,
  "object_size_m": 0.4,
  "arena_width_m": 4.0,
  "arena_height_m": 2.5,
  "goal_distance_m": 2.5,
  "goal_radius_m": 0.3,
  "fault_fraction": 0.0,
  "fault_kind": "stop",
  "fault_time_s": 0.0,
  "fault_time_spread_s": 0.0,
  **dict.fromkeys(beyond.NOISE_AXES, 0.0),
  "obstacles": None,
  "goal_waypoints": None,
  "object_polygon_seed": 0,
  "object_polygon_n_vertices": 6,
  "object_polygon_aspect": 1.0,
}

BEYOND_COLUMNS = [c for c in DEFAULTS if c.startswith(("fault_", "noise_", "object_polygon_"))]
BEYOND_COLUMNS += ["obstacles", "goal_waypoints"]


def make_trials(points: list[dict], n: int = 6, seed: int = 5, first_point: int = 0):
  """Trials of every point for both controllers; timeouts and one diverged trial."""
  rng = np.random.default_rng(seed)
  rows = []
  for i, (controller, values) in enumerate(itertools.product(("chen2015", "seed"), points)):
    for trial in range(n):
      ok = rng.random() < 0.7
      rows.append(
        {
          "source": "x",
          "point_id": first_point + i,
          "trial": trial,
          "seed": 100 * i + trial,
          "controller": controller,
          **DEFAULTS,
          **values,
          "status": "success" if ok else "timeout",
          "success": ok,
          "time_s": rng.normal(200.0 + 10 * i, 30.0) if ok else 600.0,
          "path_efficiency": rng.uniform(0.5, 0.95) if ok else np.nan,
          "angular_error_deg": rng.gamma(3.0, 20.0),
          "net_rotation_deg": rng.normal(0.0, 30.0),
          "n_failed": int(rng.integers(0, 5)),
        }
      )
  trials = pd.DataFrame(rows)
  trials.loc[1, ["status", "success", "time_s", "angular_error_deg"]] = (
    "diverged",
    False,
    1e9,
    1e9,
  )
  return trials


FAULTS = [
  {"fault_kind": k, "fault_time_spread_s": t, "fault_fraction": f}
  for k in ("stop", "sensing")
  for t in (0.0, 300.0)
  for f in (0.0, 0.2, 0.5)
]
NOISE = [{}] + [
  {name: level}
  for name, levels in (
    ("noise_los_false_occluded", (0.05, 0.2)),
    ("noise_camera_range_m", (0.1,)),
  )
  for level in levels
]
SCALE = [
  {"object_size_m": z, "n_robots": r, "arena_width_m": 8.0} for z in (0.4, 0.8) for r in (10, 50)
]
POLYGONS = [
  {
    "object_shape": "random_polygon",
    "object_polygon_n_vertices": v,
    "object_polygon_aspect": a,
    "object_polygon_seed": s,
  }
  for v in (3, 6)
  for a in (1.0, 3.0)
  for s in (0, 1)
]
COURSE = [
  {},
  {"obstacles": WALL, "goal_waypoints": str(((1.25, 0.0),))},
  {"obstacles": WALL, "goal_waypoints": str(((-0.6, 0.85), (0.6, 0.85), (1.25, 0.0)))},
]


def wilson(k: int, n: int) -> tuple[float, float]:
  p = k / n
  centre = (p + Z * Z / (2 * n)) / (1 + Z * Z / n)
  half = Z * np.sqrt(p * (1 - p) / n + Z * Z / (4 * n * n)) / (1 + Z * Z / n)
  return max(0.0, centre - half), min(1.0, centre + half)


def check_rows(table: pd.DataFrame, trials: pd.DataFrame, keys: list[str], metrics=("time_s",)):
  """Every count, rate, Wilson CI, mean, sd, median, n and bootstrap CI of each row equals a
  plain pandas computation over the trials that match the row's keys."""
  assert len(table) == len(trials.groupby(keys).size())
  for row in table.to_dict("records"):
    cell = trials
    for k in keys:
      cell = cell[cell[k] == row[k]]
    status = cell["status"]
    n, k = (status != "diverged").sum(), (status == "success").sum()
    assert (row["n_trials"], row["n_success"]) == (len(cell), k)
    assert (row["n_timeout"], row["n_diverged"]) == ((status == "timeout").sum(), len(cell) - n)
    assert row["success_rate_mean"] == pytest.approx(k / n)
    assert (row["success_rate_ci_low"], row["success_rate_ci_high"]) == pytest.approx(wilson(k, n))
    for metric in metrics:
      x = cell.loc[status == "success", metric].dropna().to_numpy()
      assert row[f"{metric}_n"] == len(x)
      assert row[f"{metric}_mean"] == pytest.approx(x.mean())
      assert row[f"{metric}_median"] == pytest.approx(np.median(x))
      if len(x) > 1:
        assert row[f"{metric}_sd"] == pytest.approx(x.std(ddof=1))
      index = np.random.default_rng(0).integers(0, len(x), size=(N_BOOT, len(x)))
      ci = np.percentile(x[index].mean(axis=1), [2.5, 97.5])
      assert (row[f"{metric}_ci_low"], row[f"{metric}_ci_high"]) == pytest.approx(tuple(ci))
    if "n_failed_mean" in row:
      live = cell[status != "diverged"]
      assert row["n_failed_mean"] == pytest.approx(live["n_failed"].mean())


def test_robustness_table_equals_independent_pandas():
  trials = make_trials(FAULTS)
  table = beyond.robustness_table(trials, N_BOOT)
  keys = ["controller", "fault_kind", "fault_time_spread_s", "fault_fraction"]
  assert list(table.columns[:4]) == keys and len(table) == 2 * 2 * 2 * 3
  check_rows(table, trials, keys)


def test_noise_table_one_source_at_a_time():
  trials = make_trials(NOISE)
  table = beyond.noise_table(trials, N_BOOT)
  assert list(dict.fromkeys(table["noise"])) == [
    "noise_los_false_occluded",
    "noise_camera_range_m",
  ]
  for name, rows in table.groupby("noise"):
    other = [c for c in beyond.NOISE_AXES if c != name]
    panel = trials[(trials[other] == 0).all(axis=1)].assign(level=trials[name])
    check_rows(rows, panel, ["controller", "level"])
  # The noise-free point is in both panels.
  assert (table.groupby("noise")["level"].min() == 0).all()


def test_scalability_table_and_optimum_equal_independent_pandas():
  trials = make_trials(SCALE)
  table = beyond.scalability_table(trials, N_BOOT)
  keys = ["controller", "object_size_m", "n_robots"]
  assert list(table.columns[:3]) == keys  # the arena is constant here: not a key
  check_rows(table, trials, keys, ("time_s", "path_efficiency", "angular_error_deg"))
  optimum = beyond.scalability_optimum(table)
  ok = trials[trials["status"] == "success"]
  means = ok.groupby(keys)["time_s"].mean().reset_index()
  best = means.loc[means.groupby(keys[:2])["time_s"].idxmin()].reset_index(drop=True)
  assert len(optimum) == 4
  np.testing.assert_array_equal(optimum["n_robots"], best["n_robots"])
  np.testing.assert_allclose(optimum["time_s_mean"], best["time_s"], rtol=1e-12)
  assert optimum["at_edge"].all()  # two counts tried: either one is an edge
  # with timeouts counted: every trial that did not diverge, a timeout at its time (600 s)
  ran = trials[trials["status"] != "diverged"]
  assert (ran.loc[ran["status"] == "timeout", "time_s"] == 600.0).all()
  capped = ran.groupby(keys)["time_s"].agg(["mean", "size"]).reset_index()
  np.testing.assert_allclose(table["time_capped_s_mean"], capped["mean"], rtol=1e-12)
  np.testing.assert_array_equal(table["time_capped_s_n"], capped["size"])
  best = capped.loc[capped.groupby(keys[:2])["mean"].idxmin()].reset_index(drop=True)
  np.testing.assert_array_equal(optimum["capped_n_robots"], best["n_robots"])
  np.testing.assert_allclose(optimum["capped_time_s_mean"], best["mean"], rtol=1e-12)


def test_scalability_optimum_with_timeouts_counted_passes_over_a_survivors_count():
  """A count whose one success is fast but whose other trials time out has the lowest mean
  time over successes; with timeouts counted, the count where every trial succeeds wins."""
  trials = make_trials([{"n_robots": r, "arena_width_m": 8.0} for r in (10, 50)])
  few = trials["n_robots"] == 50
  trials.loc[few, ["status", "success", "time_s"]] = ["timeout", False, 600.0]
  first = trials.index[few & (trials["controller"] == "seed")][0]
  trials.loc[first, ["status", "success", "time_s"]] = ["success", True, 50.0]
  trials.loc[~few, ["status", "success", "time_s"]] = ["success", True, 200.0]
  optimum = beyond.scalability_optimum(beyond.scalability_table(trials, N_BOOT))
  seed = optimum.set_index("controller").loc["seed"]
  assert (seed["n_robots"], seed["time_s_mean"], seed["time_s_n"]) == (50, 50.0, 1)
  assert seed["success_rate_mean"] == pytest.approx(1 / few[trials["controller"] == "seed"].sum())
  assert (seed["capped_n_robots"], seed["capped_time_s_mean"]) == (10, 200.0)
  assert seed["capped_success_rate_mean"] == 1.0
  assert seed["capped_time_s_n"] == (~few & (trials["controller"] == "seed")).sum()
  # chen2015 has no success at 50: both optima are at 10
  chen = optimum.set_index("controller").loc["chen2015"]
  assert chen["n_robots"] == chen["capped_n_robots"] == 10


def test_polygon_tables_pool_seeds():
  trials = make_trials(POLYGONS + [{}])  # a circle point beside them, left out
  tables = beyond.polygon_tables(trials, N_BOOT)
  assert set(tables) == {"by_vertices", "by_aspect", "overall"}
  polygons = trials[trials["object_shape"] == "random_polygon"]
  for name, axis in (
    ("by_vertices", "object_polygon_n_vertices"),
    ("by_aspect", "object_polygon_aspect"),
  ):
    check_rows(tables[name], polygons, ["controller", axis])
    assert (tables[name]["n_polygons"] == 4).all()
  check_rows(tables["overall"], polygons, ["controller"])
  assert (tables["overall"]["n_polygons"] == 8).all()
  rate = polygons.groupby("controller")["status"].apply(
    lambda s: (s == "success").sum() / (s != "diverged").sum()
  )
  np.testing.assert_allclose(tables["overall"]["success_rate_mean"], rate.to_numpy())


def test_course_variants_and_table(tmp_path):
  trials = make_trials(COURSE)
  variants = beyond.course_variants(trials)
  assert list(dict.fromkeys(variants[trials["controller"] == "seed"])) == [
    "no obstacle",
    "1 obstacle, fixed goal",
    "1 obstacle, moving goal (3 waypoints)",
  ]
  table = beyond.course_table(trials, N_BOOT)
  assert list(table["variant"][:3]) == ["no obstacle"] * 2 + ["1 obstacle, fixed goal"]
  assert list(table["n_waypoints"].unique()) == [0, 1, 3]
  check_rows(table, trials.assign(variant=variants), ["variant", "controller"])
  # CSV input: missing lists read back as NaN, the same variants; two walls share a name.
  trials.to_csv(tmp_path / "trials.csv", index=False)
  csv = pd.read_csv(tmp_path / "trials.csv")
  assert csv["obstacles"].isna().any()
  pd.testing.assert_series_equal(beyond.course_variants(csv), variants)
  other = trials.assign(obstacles=trials["obstacles"].str.replace("0.45", "0.5"))
  two = pd.concat([trials, other[other["goal_waypoints"].str.len() == 14]], ignore_index=True)
  assert set(beyond.course_variants(two)) == {
    "no obstacle",
    "1 obstacle, fixed goal #1",
    "1 obstacle, fixed goal #2",
    "1 obstacle, moving goal (3 waypoints)",
  }


def test_sections_absent_without_varying_columns(tmp_path):
  constant = make_trials([{}, {"object_size_m": 0.5}])  # their columns, constant
  assert beyond.robustness_table(constant) is None
  assert beyond.noise_table(constant) is None
  assert beyond.scalability_table(constant) is None
  assert beyond.polygon_tables(constant) is None
  assert beyond.course_table(constant) is None
  assert beyond.sections(constant, tmp_path, "pdf") == ([], [])
  bare = constant.drop(columns=BEYOND_COLUMNS)  # a table from before those columns existed
  assert beyond.sections(bare, tmp_path, "pdf") == ([], [])
  assert list(tmp_path.iterdir()) == []
  # Faults of another sweep do not enter the noise analysis, nor noise the faults one; their
  # common fault-free, noise-free scenario is in both.
  mixed = pd.concat(
    [make_trials(NOISE), make_trials(FAULTS[:3], first_point=100)], ignore_index=True
  )
  fault_free = mixed[mixed["fault_fraction"] == 0]
  noise_free = mixed[(mixed[list(beyond.NOISE_AXES)] == 0).all(axis=1)]
  pd.testing.assert_frame_equal(
    beyond.noise_table(mixed, N_BOOT), beyond.noise_table(fault_free, N_BOOT)
  )
  pd.testing.assert_frame_equal(
    beyond.robustness_table(mixed, N_BOOT), beyond.robustness_table(noise_free, N_BOOT)
  )


def test_sections_write_valid_figures_and_tables(tmp_path):
  parts = [FAULTS, NOISE, SCALE, POLYGONS, COURSE[1:]]
  trials = pd.concat(
    [make_trials(p, n=4, first_point=1000 * i) for i, p in enumerate(parts)],
    ignore_index=True,
  )
  md, files = beyond.sections(trials, tmp_path, "pdf", n_boot=N_BOOT)
  text = "\n".join(md)
  for title in (
    "## Robustness to robot faults",
    "## Sensor noise",
    "## Scalability",
    "## Random convex polygons",
    "## Obstacle course",
  ):
    assert title in text
  names = {p.name for p in files}
  for name in ("robustness", "noise", "scalability", "polygons", "obstacle_course"):
    assert {f"{name}.png", f"{name}.pdf"} <= names and f"]({name}.png)" in text
    with Image.open(tmp_path / f"{name}.png") as image:
      image.verify()
      assert image.format == "PNG" and min(image.size) > 0
    assert (tmp_path / f"{name}.pdf").read_bytes().startswith(b"%PDF")
  tables = {"robustness", "noise", "scalability", "scalability_optimum", "obstacle_course"}
  tables |= {"polygons_by_vertices", "polygons_by_aspect", "polygons_overall"}
  assert {f"{t}.csv" for t in tables} <= names
  optimum = pd.read_csv(tmp_path / "scalability_optimum.csv")
  expected = beyond.scalability_optimum(beyond.scalability_table(trials, N_BOOT))
  pd.testing.assert_frame_equal(optimum, expected, check_dtype=False)
  assert set(files) == set(tmp_path.iterdir())


def test_report_gets_the_obstacle_course_section(tmp_path):
  trials = make_trials(COURSE, n=4)
  files = report.write_report(trials, [{"source": "x", "file": None}], tmp_path, n_boot=20)
  text = (tmp_path / "report.md").read_text()
  assert "## Obstacle course" in text and "| 1 obstacle, moving goal (3 waypoints) |" in text
  assert "## Robustness" not in text and "## Scalability" not in text
  assert tmp_path / "obstacle_course.csv" in files


def test_scalability_figure_draws_the_time_with_timeouts_counted(monkeypatch, tmp_path):
  """The time panel's dashed line per curve is the mean time with timeouts counted, and a
  hollow star sits at its lowest count, beside the filled star of the time over successes."""
  import matplotlib.pyplot as plt

  from analysis import figures

  trials = make_trials(SCALE)
  table = beyond.scalability_table(trials, N_BOOT)
  optimum = beyond.scalability_optimum(table)
  captured = {}
  monkeypatch.setattr(figures, "_save", lambda fig, *a: captured.setdefault("fig", fig) and [])
  beyond.scalability_figure(table, optimum, trials, tmp_path, "svg")
  ax = captured["fig"].axes[0]
  dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
  lines = list(table.groupby(["controller", "object_size_m"]))
  assert len(dashed) == len(lines) == 4
  for ln, (_, line) in zip(dashed, lines, strict=True):
    np.testing.assert_allclose(ln.get_ydata(), line.sort_values("n_robots")["time_capped_s_mean"])
  stars = [ln for ln in ax.get_lines() if ln.get_marker() == "*"]
  hollow = {
    (float(ln.get_xdata()[0]), float(ln.get_ydata()[0]))
    for ln in stars
    if ln.get_markerfacecolor() == "none"
  }
  assert hollow == set(zip(optimum["capped_n_robots"], optimum["capped_time_s_mean"], strict=True))
  assert len(stars) == 2 * len(optimum)
  plt.close(captured["fig"])
