"""Figures that do not mislead: no zero-width CI where a mean rests on one trial, a 0% success
cell labelled instead of an empty slot, one kind of interval per chart, and the dissertation's
two experiments told apart."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from matplotlib.container import BarContainer, ErrorbarContainer
from test_analysis import make_trials

from analysis import figures, report, stats


@pytest.fixture
def shape_figure(monkeypatch, tmp_path):
  """shape_bars of trials where chen2015/circle has one success and seed/square none."""
  trials = make_trials().assign(source="fixture")
  one = (trials["controller"] == "chen2015") & (trials["object_shape"] == "circle")
  trials.loc[one, "status"] = "timeout"
  trials.loc[one, "success"] = False
  trials.loc[one[one].index[0], ["status", "success"]] = ["success", True]
  none = (trials["controller"] == "seed") & (trials["object_shape"] == "square")
  trials.loc[none, ["status", "success"]] = ["timeout", False]
  trials.loc[~trials["success"], "path_efficiency"] = np.nan
  captured = {}
  monkeypatch.setattr(figures, "_save", lambda fig, *a: captured.setdefault("fig", fig) and [])
  figures.shape_bars(stats.shape_table(trials, n_boot=200), trials, tmp_path, "svg")
  yield captured["fig"]
  plt.close(captured["fig"])


def _errorbars(ax, label) -> ErrorbarContainer:
  return next(
    c.errorbar for c in ax.containers if isinstance(c, BarContainer) and c.get_label() == label
  )


def test_no_interval_where_a_mean_rests_on_one_trial(shape_figure):
  top = shape_figure.axes[0]
  shapes = [t.get_text() for t in shape_figure.axes[-1].get_xticklabels()]
  segments = _errorbars(top, "chen2015 (mean, 95% CI)").lines[2][0].get_segments()
  drawn = {
    shape: len(seg) == 2 and np.isfinite(seg).all()
    for shape, seg in zip(shapes, segments, strict=True)
  }
  assert not drawn["circle"]  # one success: no interval at all, not a zero-width one
  assert all(drawn[s] for s in shapes if s != "circle")
  assert all(abs(seg[1][1] - seg[0][1]) > 0 for seg in segments if len(seg) == 2)
  assert "no interval where n = 1" in shape_figure._suptitle.get_text()


def test_zero_success_cell_is_labelled(shape_figure):
  zero = [t for t in shape_figure.axes[0].texts if t.get_text() == "0%"]
  assert len(zero) == 1 and np.isfinite(zero[0].xy).all()  # drawn, at the foot of no bar


def test_one_kind_of_interval_per_chart_named_in_the_legend(shape_figure):
  legend = [t.get_text() for t in shape_figure.legends[0].get_texts()]
  assert all("95% CI" in t or "no interval" in t for t in legend), legend
  assert not any("sd" in t for t in legend)
  assert any(figures.DISS_SHAPES_LABEL in t for t in legend)


def test_report_names_each_dissertation_experiment(tmp_path):
  trials = make_trials().assign(source="fixture")
  shape_md = report._shape_markdown(stats.shape_table(trials, n_boot=200))
  comparison_md = report._comparison_markdown(stats.comparison_table(trials, n_boot=200))
  assert "dissertation shape experiment (§6.2.1)" in shape_md.splitlines()[0]
  assert "dissertation Table I sim (§6.1)" in comparison_md.splitlines()[0]
  assert "| dissertation sim" not in comparison_md and "| dissertation time" not in shape_md


def test_figures_command_takes_no_abbreviation(capsys):
  from analysis import cli

  with pytest.raises(SystemExit) as e:
    cli.main(["results", "--n-boo", "5"])
  assert e.value.code == 2 and "--n-boo" in capsys.readouterr().err


def test_a_switch_the_sweep_turns_on_and_off_gets_a_line_per_setting(monkeypatch, tmp_path):
  """A boolean variable that varies within a condition is no x axis (`stats.sweep_axes`), but
  its two settings must not be pooled into one line: sweep_curves draws each apart and names
  it, and the flag counts as a factor."""
  from analysis import fidelity

  trials = make_trials().assign(source="fixture")
  # every other point of each condition runs with the switch on: the same size axis twice
  trials = pd.concat(
    [trials.assign(chen_approach_avoid=False), trials.assign(chen_approach_avoid=True)],
    ignore_index=True,
  )
  trials["point_id"] = trials.groupby(["point_id", "chen_approach_avoid"]).ngroup()
  on = trials.chen_approach_avoid
  trials.loc[on, "time_s"] += 100.0  # the switch matters
  assert stats.sweep_axes(trials) == ["object_size_m"]
  assert stats.sweep_flags(trials) == ["chen_approach_avoid"]
  assert "chen_approach_avoid" in fidelity.factors(trials)
  captured = {}
  monkeypatch.setattr(figures, "_save", lambda fig, *a: captured.setdefault("fig", fig) and [])
  figures.sweep_curves(trials, "object_size_m", ["object_size_m"], tmp_path, "svg", n_boot=50)
  fig = captured["fig"]
  labels = {c.get_label() for c in fig.axes[0].containers}
  plt.close(fig)
  n_conditions = trials.groupby(stats.CONDITION_KEYS).ngroups
  assert len(labels) == 2 * n_conditions
  assert {lab.rsplit(", ", 1)[-1] for lab in labels} == {
    "chen approach avoid on",
    "chen approach avoid off",
  }


TABLE1_OBJECTS = {  # sweeps/table1.toml: swept size (m), aspect, mass (kg)
  "circle": (0.40, 1.0, 0.222),
  "scalene_triangle": (0.8544003745317531, 1.0, 0.432),
  "rectangle": (0.600374882885685, 0.23076923076923078, 0.160),
}


def _sweep_figure(monkeypatch, tmp_path, trials, axis):
  captured = {}
  monkeypatch.setattr(figures, "_save", lambda fig, *a: captured.setdefault("fig", fig) and [])
  figures.sweep_curves(trials, axis, stats.sweep_axes(trials), tmp_path, "svg", n_boot=50)
  fig = captured["fig"]
  time_panel = fig.axes[0]
  means = sorted(
    round(float(line.get_ydata()[0]), 6)
    for line in time_panel.get_lines()
    if line.get_linestyle() == "--"
  )
  spans = len(time_panel.patches)
  plt.close(fig)
  return means, spans


def test_sweep_of_a_robot_parameter_on_table1_objects_draws_the_real_results(monkeypatch, tmp_path):
  """A speed sweep of the three Table I objects (20 robots, their sizes and masses) gets the real
  e-pucks' mean (dashed) and ± 1 sd band per object on the time panel; the square, no Table I
  object, gets none; a circle 5 % too heavy is another experiment and gets none; and a sweep of
  the arena (the task itself, not the robots) gets none."""
  base = make_trials().assign(source="fixture")
  base = base[base.controller == "chen2015"]
  speed = base.assign(
    robot_max_speed_m_s=np.where(base.object_size_m < 0.35, 0.0645, 0.129), object_size_m=0.4
  )
  for shape, (size, aspect, mass) in TABLE1_OBJECTS.items():
    rows = speed.object_shape == shape
    speed.loc[rows, ["object_size_m", "object_aspect", "object_mass_kg"]] = size, aspect, mass
  assert stats.sweep_axes(speed) == ["robot_max_speed_m_s"]
  means, spans = _sweep_figure(monkeypatch, tmp_path, speed, "robot_max_speed_m_s")
  assert means == [220.0, 255.1, 295.4] and spans == 3
  heavy = speed.copy()
  heavy.loc[heavy.object_shape == "circle", "object_mass_kg"] *= 1.05
  means, spans = _sweep_figure(monkeypatch, tmp_path, heavy, "robot_max_speed_m_s")
  assert means == [255.1, 295.4] and spans == 2
  assert figures.table1_shape_of(speed[speed.object_shape == "square"]) is None
  arena = speed.assign(
    robot_max_speed_m_s=0.129, arena_width_m=np.where(base.object_size_m < 0.35, 4.0, 5.0)
  )
  assert stats.sweep_axes(arena) == ["arena_width_m"]
  assert _sweep_figure(monkeypatch, tmp_path, arena, "arena_width_m") == ([], 0)
