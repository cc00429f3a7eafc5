"""Tests of the analysis package on small synthetic results written like the simulator's."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from analysis import cli, figures, io, report, stats

SHAPES = ("circle", "square", "scalene_triangle", "rectangle")
# Mean time per shape (s) against Chen et al.'s real 220.0 ± 26.3 (circle), 255.1 ± 63.0 (scalene)
# and 295.4 ± 183.1 (rectangle): circle close, scalene 0.75 sd away (inside 1 sd, outside 0.5 sd),
# rectangle 1.3 sd away, so within_1sd takes both values and a wrong threshold shows.
TIME_MEAN_S = {"circle": 215.0, "square": 100.0, "scalene_triangle": 302.0, "rectangle": 60.0}
SIZES_M = (0.3, 0.4)
CONTROLLERS = ("chen2015", "seed")
TRIALS_PER_POINT = 6
EXPECTED_FIGURES = (
  "shape_bars",
  "boxplots",
  "table1_comparison",
  "table1_boxplots",
  "factor_effects",
  "sweep_object_size_m",
  "trajectories",
)
PROVENANCE = {
  "sweep": {"name": "fixture"},
  "sweep_name": "fixture",
  "package_version": "0.1.0",
  "git_commit": "abc1234",
  "versions": {"jax": "0.10.2", "jaxlib": "0.10.2", "mujoco": "3.3.0", "mujoco_mjx": "3.3.0"},
  "device": {"platform": "gpu", "kind": "NVIDIA H100", "count": 1},
  "wall_s": 12.5,
  "compile_s": 3.25,
  "n_trials": 96,
  "created": "2026-12-13T12:00:00+00:00",
  "sessions": [
    {
      "started": "2026-12-13T10:00:00+00:00",
      "backend": "mujoco",
      "trials_run": 40,
      "wall_s": 551.6,
      "device": {"platform": "gpu", "kind": "NVIDIA H100"},
      "git_commit": "1922d0dc03964f42",
      "git_dirty": False,
      "note": "resumed later",
    },
    {
      "started": "2026-12-13T11:00:00+00:00",
      "backend": "mujoco",
      "trials_run": 8,
      "wall_s": 20.2,
      "device": {"platform": "cpu", "kind": "cpu", "cpu_threads": 2},
      "git_commit": "abc1234",
      "git_dirty": True,
    },
  ],
}


def make_trials(seed: int = 7) -> pd.DataFrame:
  """Trials table following the simulator's contract, with timeouts and one diverged trial."""
  rng = np.random.default_rng(seed)
  rows = []
  points = [(c, s, z) for c in CONTROLLERS for s in SHAPES for z in SIZES_M]
  for point_id, (controller, shape, size) in enumerate(points):
    for trial in range(TRIALS_PER_POINT):
      status = "success" if rng.random() < 0.75 else "timeout"
      success = status == "success"
      shares = rng.dirichlet(np.ones(5))
      rows.append(
        {
          "point_id": point_id,
          "trial": trial,
          "seed": 1000 * point_id + trial,
          "controller": controller,
          "n_robots": 20,
          "object_shape": shape,
          "object_size_m": size,
          "object_density_kg_m2": 1.5,
          "object_mass_kg": 1.5 * size**2 * (1 + SHAPES.index(shape) / 10),
          "arena_width_m": 4.0,
          "arena_height_m": 3.0,
          "goal_distance_m": 2.0,
          "goal_radius_m": 0.3,
          "timeout_s": 400.0,
          "push_gain": 0.5,
          "status": status,
          "success": success,
          "time_s": rng.normal(TIME_MEAN_S[shape], 15.0) if success else 400.0,
          "path_efficiency": rng.uniform(0.6, 0.95) if success else np.nan,
          "angular_error_deg": rng.gamma(4.0, 20.0),
          "net_rotation_deg": rng.normal(0.0, 30.0),
          "path_length_m": rng.uniform(2.0, 3.0),
          **{
            f"share_{b}": v
            for b, v in zip(
              (
                "push_to_goal",
                "approach_object",
                "circle_object",
                "avoid_obstacle",
                "random_walk",
              ),
              shares,
              strict=True,
            )
          },
        }
      )
  trials = pd.DataFrame(rows)
  diverged = trials.index[(trials["object_shape"] == "circle") & (trials["controller"] == "seed")]
  trials.loc[diverged[0], ["status", "success", "time_s", "angular_error_deg"]] = (
    "diverged",
    False,
    1e9,
    1e9,
  )
  return trials


def make_trajectories(trials: pd.DataFrame, seed: int = 8) -> pd.DataFrame:
  """Wavy object paths from the start towards the goal: trials 0 and 1 of every third point."""
  rng = np.random.default_rng(seed)
  t = np.linspace(0.0, 100.0, 21)
  return pd.concat(
    [
      pd.DataFrame(
        {
          "point_id": r.point_id,
          "trial": r.trial,
          "t_s": t,
          "x_m": -1.0 + rng.uniform(1.5, 2.0) * t / 100,
          "y_m": rng.uniform(-0.5, 0.5) * np.sin(t / 30),
          "theta_rad": t / 50,
        }
      )
      for r in trials[(trials["trial"] < 2) & (trials["point_id"] % 3 == 0)].itertuples()
    ],
    ignore_index=True,
  )


def write_results(
  folder: Path,
  trials: pd.DataFrame,
  fmt: str = "parquet",
  provenance: dict | None = PROVENANCE,
  trajectories: bool = True,
) -> Path:
  folder.mkdir(parents=True, exist_ok=True)
  if fmt == "parquet":
    trials.to_parquet(folder / "trials.parquet", index=False)
  else:
    trials.to_csv(folder / "trials.csv", index=False)
  if provenance is not None:
    (folder / "provenance.json").write_text(json.dumps(provenance))
  if trajectories:
    make_trajectories(trials).to_parquet(folder / "trajectories.parquet", index=False)
  return folder


class Built(NamedTuple):
  sources: list[str]  # the `source` of each results set, in the order given
  trials: pd.DataFrame  # all trials with their `source`
  out: Path
  files: list[Path]


@pytest.fixture(scope="module")
def trials() -> pd.DataFrame:
  return make_trials()


@pytest.fixture(scope="module")
def built(trials, tmp_path_factory) -> Built:
  """Report built through the CLI from two results sets: a parquet folder with provenance and
  trajectories (controller chen2015), and a bare CSV file (controller seed, with the diverged
  trial)."""
  root = tmp_path_factory.mktemp("results")
  first = write_results(root / "a", trials[trials["controller"] == "chen2015"])
  second = (
    write_results(
      root / "b",
      trials[trials["controller"] == "seed"],
      fmt="csv",
      provenance=None,
      trajectories=False,
    )
    / "trials.csv"
  )
  sources = [str(first / "trials.parquet"), str(second)]
  out = tmp_path_factory.mktemp("report")
  assert cli.main([str(first), str(second), "--out", str(out), "--n-boot", "500"]) == 0
  combined = trials.assign(source=np.where(trials["controller"] == "chen2015", *sources))
  return Built(sources, combined, out, sorted(out.iterdir()))


def successes(trials: pd.DataFrame) -> pd.DataFrame:
  return trials[trials["status"] == "success"]


def assert_matches(table: pd.DataFrame, expected: pd.DataFrame, keys: list[str]) -> None:
  """Every expected column equals the table's, row by row on keys."""
  merged = table.merge(expected, on=keys, suffixes=("", "_expected"), validate="1:1")
  assert len(merged) == len(expected) == len(table)
  for column in expected.columns.difference(keys):
    np.testing.assert_allclose(
      merged[column], merged[f"{column}_expected"], rtol=1e-12, err_msg=column
    )


def independent_summary(trials: pd.DataFrame, keys: list[str], metrics) -> pd.DataFrame:
  """Counts, success rate and mean/sd/median of successes with plain pandas groupby."""
  status = trials.groupby(keys)["status"]
  counts = pd.DataFrame(
    {
      "n_trials": status.size(),
      "n_success": status.apply(lambda s: (s == "success").sum()),
      "n_diverged": status.apply(lambda s: (s == "diverged").sum()),
    }
  )
  counts["success_rate_mean"] = counts["n_success"] / (counts["n_trials"] - counts["n_diverged"])
  grouped = successes(trials).groupby(keys)
  for m in metrics:
    counts[f"{m}_mean"] = grouped[m].mean()
    counts[f"{m}_sd"] = grouped[m].std(ddof=1)
    counts[f"{m}_median"] = grouped[m].median()
    counts[f"{m}_n"] = grouped[m].count()
  return counts.reset_index()


def test_shape_table_equals_independent_pandas(built):
  table = pd.read_csv(built.out / "shape_table.csv")
  keys = ["controller", "object_shape"]
  expected = independent_summary(built.trials, keys, stats.SHAPE_METRICS)
  expected["n_points"] = built.trials.groupby(keys)["point_id"].nunique().values
  assert_matches(table, expected, keys)
  # Dissertation shape-sweep values beside ours, path efficiency converted from % to a ratio.
  ref = pd.read_csv(stats.REFERENCE_DIR / "seed_shape_sweep.csv", comment="#").set_index("shape")
  square = table[table["object_shape"] == "square"].iloc[0]
  assert square["diss_path_efficiency_mean"] == pytest.approx(
    ref.loc["square", "path_eff_mean_pct"] / 100
  )
  assert square["diss_time_s_sd"] == pytest.approx(ref.loc["square", "time_sd_s"])
  assert list(table["object_shape"][:4]) == ["circle", "square", "scalene_triangle", "rectangle"]


def test_point_summary_equals_independent_pandas(built):
  table = pd.read_csv(built.out / "summary_by_point.csv")
  assert set(table["source"]) == set(built.sources)
  expected = independent_summary(built.trials, ["source", "point_id"], io.METRICS)
  assert_matches(table, expected, ["source", "point_id"])
  # Constant parameters travel with each point; per-trial ids do not.
  assert {"object_size_m", "n_robots", "push_gain", "goal_radius_m"} <= set(table.columns)
  assert "trial" not in table.columns and "seed" not in table.columns


def test_bootstrap_ci_contains_mean_and_is_deterministic(built):
  table = pd.read_csv(built.out / "summary_by_point.csv")
  for metric in stats.SHAPE_METRICS:
    rows = table[table[f"{metric}_n"] > 1]
    assert (rows[f"{metric}_ci_low"] <= rows[f"{metric}_mean"]).all()
    assert (rows[f"{metric}_mean"] <= rows[f"{metric}_ci_high"]).all()
    assert (rows[f"{metric}_ci_low"] < rows[f"{metric}_ci_high"]).all()
  values = successes(built.trials)["time_s"].to_numpy()
  assert stats.bootstrap_ci(values, 500, 3) == stats.bootstrap_ci(values, 500, 3)
  assert stats.bootstrap_ci(values, 500, 3) != stats.bootstrap_ci(values, 500, 4)
  # The percentile interval of resampled means, by hand with the documented Generator.
  index = np.random.default_rng(3).integers(0, values.size, size=(500, values.size))
  assert stats.bootstrap_ci(values, 500, 3) == pytest.approx(
    tuple(np.percentile(values[index].mean(axis=1), [2.5, 97.5]))
  )
  assert all(np.isnan(stats.bootstrap_ci([], 10, 0)))


def test_comparison_within_1sd_against_reference(built):
  table = pd.read_csv(built.out / "comparison.csv")
  assert list(table.columns) == [
    "controller",
    "shape",
    "metric",
    "sim_mean",
    "sim_sd",
    "sim_median",
    "sim_n",
    "real_mean",
    "real_sd",
    "within_1sd",
    "real_n",
    "test",
    "welch_df",
    "welch_p",
    "diff_ci_low",
    "diff_ci_high",
    "sd_ratio",
    "passes_05",
  ]
  assert len(table) == len(CONTROLLERS) * 3 * 4
  assert set(table["metric"]) == {
    "time_s",
    "path_efficiency",
    "angular_error_deg",
    "success_rate",
  }
  detail = pd.read_csv(built.out / "comparison_detail.csv")
  pd.testing.assert_frame_equal(detail[table.columns], table)
  assert {"sim_ci_low", "sim_ci_high", "seed_sim_mean", "seed_sim_sd"} <= set(detail.columns)
  real = pd.read_csv(stats.REFERENCE_DIR / "chen2015_table1_real.csv", comment="#")
  seed_sim = pd.read_csv(stats.REFERENCE_DIR / "seed_sim_table1.csv", comment="#")
  p = real["successes"] / real["trials"]
  real_long = {
    "time_s": (real["time_mean_s"], real["time_sd_s"]),
    "path_efficiency": (real["path_eff_mean"], real["path_eff_sd"]),
    "angular_error_deg": (real["ae_mean_deg"], real["ae_sd_deg"]),
    "success_rate": (p, np.sqrt(p * (1 - p) / real["trials"])),
  }
  sim = independent_summary(built.trials, ["controller", "object_shape"], stats.SHAPE_METRICS)
  sim = sim.set_index(["controller", "object_shape"])
  for row in table.itertuples():
    i = real.index[real["shape"] == row.shape][0]
    mean, sd = (s[i] for s in real_long[row.metric])
    assert row.real_mean == pytest.approx(mean) and row.real_sd == pytest.approx(sd)
    assert row.within_1sd == (abs(row.sim_mean - mean) <= sd)
    ours = sim.loc[(row.controller, row.shape)]
    assert row.sim_mean == pytest.approx(ours[f"{row.metric}_mean"])
    if row.metric == "success_rate":
      n = ours["n_trials"] - ours["n_diverged"]
      rate = ours["n_success"] / n
      assert row.sim_n == n and np.isnan(row.sim_median)
      assert row.sim_sd == pytest.approx(np.sqrt(rate * (1 - rate) / n))
    else:
      assert row.sim_n == ours[f"{row.metric}_n"]
      assert row.sim_sd == pytest.approx(ours[f"{row.metric}_sd"])
      assert row.sim_median == pytest.approx(ours[f"{row.metric}_median"])
    if row.metric == "path_efficiency":
      j = seed_sim.index[seed_sim["shape"] == row.shape][0]
      detail_row = detail[
        (detail["controller"] == row.controller)
        & (detail["shape"] == row.shape)
        & (detail["metric"] == row.metric)
      ].iloc[0]
      assert detail_row["seed_sim_mean"] == pytest.approx(seed_sim["path_eff_mean_pct"][j] / 100)
  times = table[table["metric"] == "time_s"].set_index(["controller", "shape"])["within_1sd"]
  assert times.xs("circle", level="shape").all()
  assert times.xs("scalene_triangle", level="shape").all()
  assert not times.xs("rectangle", level="shape").any()


def test_diverged_trials_are_excluded_and_counted(built):
  table = pd.read_csv(built.out / "shape_table.csv").set_index(["controller", "object_shape"])
  row = table.loc[("seed", "circle")]
  trials = built.trials
  group = trials[(trials["controller"] == "seed") & (trials["object_shape"] == "circle")]
  assert row["n_diverged"] == 1 and row["n_trials"] == len(group)
  assert row["success_rate_mean"] == pytest.approx(
    (group["status"] == "success").sum() / (len(group) - 1)
  )
  # The diverged trial's huge time and AE would dominate any statistic that included it.
  assert row["time_s_mean"] < 1e3 and row["angular_error_deg_mean"] < 1e3
  assert (table.drop(index=[("seed", "circle")])["n_diverged"] == 0).all()
  assert "**1 diverged**" in (built.out / "report.md").read_text()


def test_every_expected_figure_is_a_valid_image(built):
  for name in EXPECTED_FIGURES:
    with Image.open(built.out / f"{name}.png") as image:
      image.verify()
      assert image.format == "PNG" and min(image.size) > 0
    assert (built.out / f"{name}.pdf").read_bytes().startswith(b"%PDF")
  # object_mass_kg follows object_size_m and n_robots is constant: no figures of their own.
  assert {p.name for p in built.files if p.name.startswith("sweep_")} == {
    "sweep_object_size_m.png",
    "sweep_object_size_m.pdf",
  }
  text = (built.out / "report.md").read_text()
  for name in EXPECTED_FIGURES:
    assert f"]({name}.png)" in text and f"]({name}.pdf)" in text
  # No fault, noise, obstacle or polygon variable varies: none of their sections or figures.
  for title in ("Robustness", "Sensor noise", "Scalability", "Random convex", "Obstacle course"):
    assert f"## {title}" not in text
  names = {p.stem for p in built.files}
  assert not names & {"robustness", "noise", "scalability", "polygons", "obstacle_course"}


def test_report_has_provenance_and_notes_unknown(built):
  text = (built.out / "report.md").read_text()
  first, second = text.split("### Source 1: ")[1].split("### Source 2: ")
  assert first.startswith(f"`{built.sources[0]}`") and second.startswith(f"`{built.sources[1]}`")
  for expected in (
    "abc1234",
    "gpu NVIDIA H100 × 1",
    "jax 0.10.2, jaxlib 0.10.2",
    "wall time: 12.5 s",
    "compile time: 3.2 s",
    "48 in the table",
    # one row per session, with the code and device each ran on: the C engine ran on the
    # host's CPU, whichever device JAX saw
    "| 2026-12-13T10:00:00+00:00 | C engine on the CPU (JAX device: gpu NVIDIA H100) | mujoco "
    "| 40 | 552 | 1922d0dc0396 | False | resumed later |",
    "| 2026-12-13T11:00:00+00:00 | C engine on 2 CPU threads | mujoco | 8 | 20 | abc1234 "
    "| True |  |",
  ):
    assert expected in first
  assert "Sessions" not in second  # no provenance file, no sessions
  for expected in (
    "provenance file: unknown",
    "git commit: unknown",
    "device: unknown",
    "48 in the table (provenance n_trials: unknown)",
  ):
    assert expected in second


def test_trajectories_skip_without_usable_paths(built, tmp_path):
  # A path of the diverged trial only: diverged trials are not drawn, so there is no figure.
  row = built.trials[built.trials["status"] == "diverged"].iloc[0]
  t = np.linspace(0.0, 10.0, 5)
  paths = pd.DataFrame(
    {
      "source": row["source"],
      "point_id": row["point_id"],
      "trial": row["trial"],
      "t_s": t,
      "x_m": t,
      "y_m": t,
      "theta_rad": t,
    }
  )
  assert figures.trajectories_figure(built.trials, paths, tmp_path, "pdf") == []
  assert list(tmp_path.iterdir()) == []
  with pytest.raises(ValueError, match="goal_radius_m"):
    figures.trajectories_figure(built.trials.drop(columns="goal_radius_m"), paths, tmp_path, "pdf")


def test_rerun_gives_byte_identical_files(built, tmp_path):
  # Rerun in SVG (also faster): tables and PNGs must not change, report.md only in its links.
  assert cli.main([*built.sources, "-o", str(tmp_path), "--n-boot", "500", "--vector", "svg"]) == 0
  renamed = sorted(p.name.replace(".pdf", ".svg") for p in built.files)
  assert sorted(p.name for p in tmp_path.iterdir()) == renamed
  for path in built.files:
    if path.suffix in (".csv", ".png"):
      assert (tmp_path / path.name).read_bytes() == path.read_bytes(), path.name
  for name in EXPECTED_FIGURES:
    assert (tmp_path / f"{name}.svg").read_text().startswith("<?xml")
  expected = (built.out / "report.md").read_text().replace(".pdf)", ".svg)")
  assert (tmp_path / "report.md").read_text() == expected.replace("[PDF]", "[SVG]")


def test_csv_input_equals_parquet(trials, tmp_path):
  parquet = write_results(tmp_path / "parquet", trials)
  csv = write_results(tmp_path / "csv", trials, fmt="csv")
  from_parquet, _ = io.load_results([parquet])
  from_csv, provenance = io.load_results([csv / "trials.csv"])
  assert provenance[0]["git_commit"] == "abc1234"
  assert set(from_csv["source"]) == {str(csv / "trials.csv")}
  pd.testing.assert_frame_equal(
    from_csv.drop(columns="source"), from_parquet.drop(columns="source"), check_dtype=False
  )
  pd.testing.assert_frame_equal(
    stats.shape_table(from_parquet, n_boot=100),
    stats.shape_table(from_csv, n_boot=100),
    check_dtype=False,
  )


def test_missing_column_and_missing_files_give_clear_errors(trials, tmp_path, capsys):
  write_results(tmp_path / "bad", trials.drop(columns=["status", "time_s"]), fmt="csv")
  with pytest.raises(
    ValueError, match=r"trials\.csv: missing required column\(s\): status, time_s"
  ):
    io.load_results([tmp_path / "bad"])
  (tmp_path / "empty").mkdir()
  with pytest.raises(FileNotFoundError, match="holds no trials.parquet or trials.csv"):
    io.load_results([tmp_path / "empty"])
  with pytest.raises(FileNotFoundError, match="does not exist"):
    io.load_results([tmp_path / "nowhere.parquet"])
  bad_status = write_results(tmp_path / "status", trials.assign(status="crashed"))
  with pytest.raises(ValueError, match="unknown status value"):
    io.load_results([bad_status])
  assert cli.main([str(tmp_path / "empty")]) == 2
  assert "holds no trials.parquet" in capsys.readouterr().err


def test_where_reports_one_condition_of_several_per_shape(trials, tmp_path, capsys):
  """Two top speeds per (controller, shape): without --where the Table I comparison pools
  them; with it, the comparison is that of the selected speed's trials alone, and a condition
  that is malformed, names no parameter or matches nothing fails by name before any folder is
  made."""
  fast = trials.assign(robot_max_speed_m_s=0.129)
  slow = trials.assign(
    robot_max_speed_m_s=0.0645,
    point_id=trials.point_id + 100,
    time_s=np.where(trials.success, 2 * trials.time_s, trials.time_s),
  )
  folder = write_results(tmp_path / "two", pd.concat([fast, slow], ignore_index=True))
  out = tmp_path / "slow"
  argv = [str(folder), "--out", str(out), "--n-boot", "50", "--where"]
  assert cli.main([*argv, "robot_max_speed_m_s=6.45e-2"]) == 0
  got = pd.read_csv(out / "comparison.csv").set_index(["controller", "shape", "metric"])
  alone = stats.comparison_table(slow.assign(source="x"), 50, stats.SEED)
  alone = alone.set_index(["controller", "shape", "metric"])
  for key in alone.index:
    assert got.loc[key, "sim_n"] == alone.loc[key, "sim_n"]
    assert np.isclose(got.loc[key, "sim_mean"], alone.loc[key, "sim_mean"], equal_nan=True)
  ok = successes(slow)
  circle = ok[(ok.controller == "seed") & (ok.object_shape == "circle")].time_s.mean()
  assert np.isclose(got.loc[("seed", "circle", "time_s"), "sim_mean"], circle)
  assert "`robot_max_speed_m_s=6.45e-2`" in (out / "report.md").read_text()
  pooled = io.select(io.load_results([folder])[0], ["push_gain=0.5"])
  assert len(pooled) == 2 * len(trials)  # a condition every trial meets keeps them all
  bad = {
    "robot_max_speed_m_s": "expected NAME=VALUE",
    "top_speed=1": "'top_speed' is not a scenario parameter",
    "robot_max_speed_m_s=fast": "robot_max_speed_m_s is a number",
    "robot_max_speed_m_s=0.07": "no trial has it; robot_max_speed_m_s takes 0.0645, 0.129",
  }
  for i, (condition, message) in enumerate(bad.items()):
    nowhere = tmp_path / f"none{i}"
    assert cli.main([str(folder), "--out", str(nowhere), "--where", condition]) == 2
    assert message in capsys.readouterr().err
    assert not nowhere.exists()


def test_sweep_axes_follow_independent_parameters(trials):
  grid = pd.concat(
    [
      trials.assign(n_robots=n, point_id=trials["point_id"] + 100 * i)
      for i, n in enumerate((10, 20))
    ],
    ignore_index=True,
  )
  assert stats.sweep_axes(grid.assign(source="x")) == ["n_robots", "object_size_m"]
  single = trials[trials["object_size_m"] == SIZES_M[0]]
  assert stats.sweep_axes(single.assign(source="x")) == []
  # A generator seed that varies between points is an identifier, never an axis.
  seeded = grid.assign(object_polygon_seed=grid["point_id"] % 3)
  assert stats.sweep_axes(seeded.assign(source="x")) == ["n_robots", "object_size_m"]


def test_outcome_columns_are_never_sweep_axes(trials):
  # Outcomes that happen to differ between points (one point with a fault, one with a
  # divergence, one that lost contacts) are results, not the sweep's parameters.
  grid = pd.concat(
    [
      trials.assign(n_robots=n, point_id=trials["point_id"] + 100 * i)
      for i, n in enumerate((10, 20))
    ],
    ignore_index=True,
  )
  per_point = grid["point_id"] % 7
  outcomes = grid.assign(
    n_failed=per_point,
    diverged_at_s=np.where(per_point == 3, 12.5, np.nan),
    contact_overflow_steps=per_point * 2,
    source="x",
  )
  assert stats.sweep_axes(outcomes) == ["n_robots", "object_size_m"]
  params = io.parameter_columns(outcomes)
  assert not {"n_failed", "diverged_at_s", "contact_overflow_steps"} & set(params)
  assert "n_robots" in params


def test_markdown_table_escapes_and_aligns():
  text = report.markdown_table(pd.DataFrame({"a": ["x|y", "z"], "b": [1, 2]}))
  assert text.splitlines() == ["| a | b |", "|---|---|", "| x\\|y | 1 |", "| z | 2 |"]


def test_module_entry_point_help():
  done = subprocess.run(
    [sys.executable, "-m", "analysis", "--help"],
    capture_output=True,
    text=True,
    check=True,
    cwd=Path(__file__).parents[1],
  )
  assert done.stdout.startswith("usage: mjx-swarm figures") and "--out" in done.stdout


def test_axis_labels_carry_units():
  assert figures.axis_label("object_density_kg_m2") == "object density (kg/m²)"
  assert figures.axis_label("robot_max_speed_m_s") == "robot max speed (m/s)"
  assert figures.axis_label("robot_push_force_n") == "robot push force (N)"
  assert figures.axis_label("object_size_m") == "object size (m)"
  assert figures.axis_label("n_robots") == "n robots"
  assert figures.metric_label("path_efficiency") == "path efficiency (%)"


def test_a_table_older_than_a_variable_pools_at_its_default(trials, tmp_path):
  """A trials table written before object_floor_support existed lacks its column; pooled with
  one that has it, its trials read as the default ("corners"), so a comparison of the two
  finds one varying parameter with two values, not a missing third condition."""
  from mjx_swarm import config

  old = write_results(
    tmp_path / "old", trials.drop(columns="object_floor_support", errors="ignore")
  )
  new = write_results(tmp_path / "new", trials.assign(object_floor_support="uniform"))
  pooled, _ = io.load_results([old, new])
  assert pooled["object_floor_support"].notna().all()
  by_source = pooled.groupby("source")["object_floor_support"].unique()
  assert by_source[str(io.find_table(old))].tolist() == [
    config.FIELDS["object_floor_support"].default
  ]
  assert by_source[str(io.find_table(new))].tolist() == ["uniform"]
  assert len(io.select(pooled, ["object_floor_support=corners"])) == len(trials)
  alone, _ = io.load_results([old])
  assert "object_floor_support" not in alone.columns  # a table alone is read as written


def test_a_variable_of_fixed_choices_that_varies_is_a_factor_of_its_own(trials):
  """Two fault kinds at each fault fraction: the kind is a switch (`stats.sweep_flags`), so
  the factor effects keep the kinds apart and add the kind's own effect, and curve labels name
  its value; the shape and the controller stay conditions, not factors."""
  from analysis import fidelity

  stop = trials.assign(fault_kind="stop")
  sensing = trials.assign(
    fault_kind="sensing",
    point_id=trials.point_id + 100,
    time_s=np.where(trials.success, 3 * trials.time_s, trials.time_s),
  )
  both = pd.concat([stop, sensing], ignore_index=True).assign(source="x")
  assert "fault_kind" in stats.sweep_flags(both)
  assert not {"controller", "object_shape"} & set(stats.sweep_flags(both))
  assert "fault_kind" not in stats.sweep_flags(stop.assign(source="x"))
  effects = fidelity.factor_effects(both, fidelity.factors(both))
  kind = effects[(effects.factor == "fault_kind") & (effects.metric == "time_s")]
  assert set(kind.level) == {"sensing"} and set(kind.baseline) == {"stop"}
  ok = successes(both)
  size = effects.baseline[effects.factor == "object_size_m"].iloc[0]  # the other factor's base
  for (controller, shape), row in kind.set_index(["controller", "shape"]).iterrows():
    cell = ok[
      (ok.controller == controller) & (ok.object_shape == shape) & (ok.object_size_m == size)
    ]
    mean = cell.groupby("fault_kind").time_s.mean()
    assert np.isclose(row["diff"], mean["sensing"] - mean["stop"])
  # The size's effects are taken within the baseline kind, not over both kinds pooled.
  sizes = effects[(effects.factor == "object_size_m") & (effects.metric == "time_s")]
  for _, row in sizes.iterrows():
    cell = ok[(ok.controller == row["controller"]) & (ok.object_shape == row["shape"])]
    assert row["base_n"] == ((cell.object_size_m == size) & (cell.fault_kind == "stop")).sum()
  assert figures.switch_label("fault_kind", "sensing") == "fault kind sensing"
  assert figures.switch_label("chen_approach_avoid", np.True_) == "chen approach avoid on"
  assert figures.switch_label("chen_approach_avoid", False) == "chen approach avoid off"


def test_a_long_figure_title_wraps_inside_the_figure(trials):
  """`_finish` wraps a title wider than the figure onto more lines, never past its edges."""
  import matplotlib.pyplot as plt

  fig, ax = plt.subplots(figsize=(7, 5), layout="constrained")
  ax.plot([0, 1], [0, 1], label="a line")
  what = "mean and 95% CI over successful trials (success rate: Wilson); no interval " * 3
  figures._finish(fig, trials, what.strip())
  fig.canvas.draw()
  box = fig._suptitle.get_window_extent()
  assert "\n" in fig._suptitle.get_text()
  assert box.x0 >= 0 and box.x1 <= fig.bbox.width
  plt.close(fig)
