"""Beyond the dissertation: robustness to robot faults, sensor noise, scalability, random
convex polygons and the obstacle course (tables, figures and their report sections).

Each analysis takes one family of these variables at a time, with the other families at the
simulator's defaults (no fault, no noise, no obstacle, fixed goal), so that several sweeps loaded
together are not pooled into one another. Statistics are `stats.summarize`'s: success rate =
successes / (trials - diverged) with a Wilson 95% CI; time and the other metrics over successful
trials with a bootstrap 95% CI; diverged trials are counted, never in a statistic.

Over 400 lines because it holds five studies, each a table, a figure and a report section
that share the one-family-at-a-time selection above; one module per study would repeat it.
"""

from __future__ import annotations

import ast
import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from analysis import figures, markdown, stats
from mjx_swarm import store

FAULT_AXIS = "fault_fraction"
FAULT_KEYS = ("fault_kind", "fault_time_s", "fault_time_spread_s")
NOISE_AXES = (
  "noise_los_false_occluded",
  "noise_los_false_visible",
  "noise_camera_miss",
  "noise_camera_range_m",
  "noise_proximity_m",
)
ROBOTS_AXIS = "n_robots"
# the mean time with every timed-out trial counted at its timeout (`scalability_table`)
CAPPED_TIME = "time_capped_s"
SIZE = "object_size_m"
POLYGON_SHAPE = "random_polygon"
POLYGON_AXES = ("object_polygon_n_vertices", "object_polygon_aspect")
POLYGON_SEED = "object_polygon_seed"
COURSE_COLUMNS = ("obstacles", "goal_waypoints")
VARIANT = "variant"
# Line keys beside the controller, used where they vary, so that different scenarios are not
# pooled (e.g. the scalability sweep's larger arena and the default one).
EXTRA_KEYS = (
  "object_shape",
  "timeout_s",
  "n_robots",
  "object_size_m",
  "arena_width_m",
  "arena_height_m",
  "goal_distance_m",
)
SCALE_METRICS = (*stats.SHAPE_METRICS, "success_rate")
LABELS = {
  FAULT_AXIS: "failed robots (fraction of the swarm)",
  "noise_los_false_occluded": "LOS false 'occluded' (prob./step)",
  "noise_los_false_visible": "LOS false 'visible' (prob./step)",
  "noise_camera_miss": "camera miss (prob./step)",
  "noise_camera_range_m": "camera range noise sd (m)",
  "noise_proximity_m": "proximity noise sd (m)",
  ROBOTS_AXIS: "robots (count)",
  "object_polygon_n_vertices": "polygon vertices (count)",
  "object_polygon_aspect": "polygon aspect (length / width)",
  "fault_kind": "fault",
  "fault_time_s": "fault time (s)",
  "fault_time_spread_s": "fault time spread (s)",
}


def label(column: str) -> str:
  """Axis label of a fault, noise, obstacle or random-polygon variable, with its unit
  (`figures.axis_label` otherwise)."""
  return LABELS.get(column, figures.axis_label(column))


def _varies(trials: pd.DataFrame, column: str) -> bool:
  return column in trials.columns and trials[column].nunique(dropna=False) > 1


def _count(value) -> int:
  """Number of entries of a tuple written as text by `Scenario.as_row` (None/NaN/"": 0)."""
  if not isinstance(value, str) or not value.strip():
    return 0
  return len(ast.literal_eval(value))


def _text(trials: pd.DataFrame, column: str) -> pd.Series:
  """A list column as text, "" where it is missing (None in parquet, NaN in CSV)."""
  if column not in trials.columns:
    return pd.Series("", index=trials.index)
  return trials[column].map(lambda v: v if isinstance(v, str) else "")


def baseline_mask(trials: pd.DataFrame, skip: str) -> pd.Series:
  """Trials with every family (faults, noise, obstacles, random polygons) except `skip` at the
  simulator's default.

  Families: "faults" (fault_fraction 0), "noise" (every noise variable 0), "course" (no
  obstacle, no waypoints). A missing column counts as its default.
  """
  mask = pd.Series(True, index=trials.index)
  if skip != "faults" and FAULT_AXIS in trials.columns:
    mask &= trials[FAULT_AXIS].fillna(0) == 0
  if skip != "noise":
    for column in NOISE_AXES:
      if column in trials.columns:
        mask &= trials[column].fillna(0) == 0
  if skip != "course":
    for column in COURSE_COLUMNS:
      mask &= _text(trials, column).map(_count) == 0
  return mask


def _keys(trials: pd.DataFrame, candidates: Sequence[str] = (), axis: str = "") -> list[str]:
  """controller, then those of `EXTRA_KEYS`, the candidates and the switches the trials turn on
  and off (`stats.sweep_flags`), each where it varies and is not `axis`."""
  flags = stats.sweep_flags(trials)
  extra = [c for c in (*EXTRA_KEYS, *candidates, *flags) if c != axis and _varies(trials, c)]
  return ["controller", *dict.fromkeys(extra)]


def _curves_only(
  table: pd.DataFrame, keys: Sequence[str], axis: str, trim: bool = True
) -> pd.DataFrame:
  """Rows of the lines that have more than one value of `axis` (a curve, not a lone point of
  another sweep), without the `EXTRA_KEYS` columns that are then constant (with `trim`)."""
  count = table.groupby(list(keys), dropna=False)[axis].transform("nunique")
  table = table[count > 1].reset_index(drop=True)
  return _trim(table, keys) if trim else table


def _trim(table: pd.DataFrame, keys: Sequence[str]) -> pd.DataFrame:
  constant = [k for k in keys if k in EXTRA_KEYS and table[k].nunique(dropna=False) <= 1]
  return table.drop(columns=constant)


# --- tables ----------------------------------------------------------------------------------


def robustness_table(
  trials: pd.DataFrame, n_boot: int = stats.N_BOOT, seed: int = stats.SEED
) -> pd.DataFrame | None:
  """Success rate and time against fault_fraction, per controller and fault kind / time.

  Keys are controller, then those of object_shape, fault_kind, fault_time_s and
  fault_time_spread_s that vary; n_failed_mean is the mean of n_failed (robots failed by the
  end of the trial) over the non-diverged trials.

  Returns:
      One row per (keys, fault_fraction) with the `stats.summarize` columns for time_s, or None
      unless fault_fraction varies (other families at their defaults).
  """
  subset = trials[baseline_mask(trials, "faults")]
  if not _varies(subset, FAULT_AXIS):
    return None
  keys = [*_keys(subset, [k for k in FAULT_KEYS if k in subset.columns], FAULT_AXIS), FAULT_AXIS]
  table = stats.summarize(subset, keys, ["time_s"], n_boot, seed)
  if "n_failed" in subset.columns:
    live = subset[subset["status"] != "diverged"]
    failed = live.groupby(keys, dropna=False)["n_failed"].mean().rename("n_failed_mean")
    table = table.join(failed, on=keys)
  table = _curves_only(table, keys[:-1], FAULT_AXIS)
  return None if table.empty else table


def noise_table(
  trials: pd.DataFrame, n_boot: int = stats.N_BOOT, seed: int = stats.SEED
) -> pd.DataFrame | None:
  """Success rate and time against each noise variable that varies, one at a time.

  For variable v: the trials with every other noise variable at its smallest value in the
  table (0, noise-free, in sweeps/noise.toml), so the noise-free point is in every panel.

  Returns:
      Rows (noise, level, controller, ...) with the `stats.summarize` columns for time_s, or
      None unless a noise variable varies (other families at their defaults).
  """
  subset = trials[baseline_mask(trials, "noise")]
  present = [c for c in NOISE_AXES if c in subset.columns]
  varying = [c for c in present if _varies(subset, c)]
  if not varying:
    return None
  keys = _keys(subset)
  parts = []
  for name in varying:
    others = pd.Series(True, index=subset.index)
    for other in present:
      if other != name:
        others &= subset[other] == subset[other].min()
    part = stats.summarize(subset[others], [*keys, name], ["time_s"], n_boot, seed)
    part = _curves_only(part, keys, name, trim=False)
    if part.empty:
      continue
    part = part.rename(columns={name: "level"})
    part.insert(0, "noise", name)
    parts.append(part)
  if not parts:
    return None
  table = _trim(pd.concat(parts, ignore_index=True), keys)
  columns = ["noise", "level", *[k for k in keys if k in table.columns]]
  return table[columns + [c for c in table.columns if c not in columns]]


def scalability_table(
  trials: pd.DataFrame, n_boot: int = stats.N_BOOT, seed: int = stats.SEED
) -> pd.DataFrame | None:
  """Time, path efficiency, AE and success rate against n_robots, per controller and size, and
  `CAPPED_TIME`: the mean time with every timed-out trial counted at its timeout (its stored
  time_s), over the trials that did not diverge. That is the restricted mean completion time, a
  lower bound of the mean time to success, and it cannot be lowered by failing: a count whose
  few successes are fast but whose other trials time out scores near the timeout there.

  Returns:
      One row per (controller, [shape], object_size_m, n_robots), or None unless n_robots
      varies (other families at their defaults).
  """
  subset = trials[baseline_mask(trials, "")]
  if not _varies(subset, ROBOTS_AXIS):
    return None
  keys = _keys(subset, axis=ROBOTS_AXIS)
  by = [*keys, ROBOTS_AXIS]
  table = stats.summarize(subset, by, stats.SHAPE_METRICS, n_boot, seed)
  ran = subset[subset["status"] != "diverged"]
  capped = pd.DataFrame(
    [
      dict(
        zip(by, key, strict=True),
        **{f"{CAPPED_TIME}_{k}": v for k, v in stats.describe(g["time_s"], n_boot, seed).items()},
      )
      for key, g in ran.groupby(by, sort=True, dropna=False)
    ],
    columns=[*by, *(f"{CAPPED_TIME}_{k}" for k in stats.STATS)],
  )
  table = table.merge(capped, on=by, how="left")
  table = _curves_only(table, keys, ROBOTS_AXIS)
  return None if table.empty else table


def scalability_optimum(table: pd.DataFrame) -> pd.DataFrame:
  """The robot count of the lowest mean time per (controller, [shape], size), over the
  successful trials and with timeouts counted (`CAPPED_TIME`).

  Over successes, among the counts with a successful trial; a tie goes to the fewer robots.
  That mean is a survivor's where most trials fail (the few that succeed are the fast ones), so
  the optimum with timeouts counted is given beside it (columns prefixed ``capped_``; the
  same tie rule). at_edge: the optimum is the smallest or largest count tried, so the true
  optimum may lie outside.

  Args:
      table: `scalability_table` output.

  Returns:
      One row per line: keys, n_robots, time_s_{mean, ci_low, ci_high, n}, success_rate_mean,
      n_counts (counts tried), at_edge, then capped_n_robots, capped_time_s_{mean, ci_low,
      ci_high, n}, capped_success_rate_mean and capped_at_edge.
  """
  keys = [c for c in table.columns[: list(table.columns).index(ROBOTS_AXIS)]]
  rows = []
  for _, line in table.groupby(keys, sort=True, dropna=False):
    line = line.sort_values(ROBOTS_AXIS)
    counts = line[ROBOTS_AXIS]
    row = {}
    for prefix, metric in (("", "time_s"), ("capped_", CAPPED_TIME)):
      timed = line[line[f"{metric}_mean"].notna()]
      if timed.empty:
        break
      best = timed.loc[timed[f"{metric}_mean"].idxmin()]
      row.update({k: best[k] for k in keys})
      row.update(
        {
          f"{prefix}{ROBOTS_AXIS}": best[ROBOTS_AXIS],
          **{
            f"{prefix}time_s_{s}": best[f"{metric}_{s}"] for s in ("mean", "ci_low", "ci_high", "n")
          },
          f"{prefix}success_rate_mean": best["success_rate_mean"],
          **({"n_counts": len(counts)} if not prefix else {}),
          f"{prefix}at_edge": bool(best[ROBOTS_AXIS] in (counts.min(), counts.max())),
        }
      )
    else:
      rows.append(row)
  return pd.DataFrame(rows)


def polygon_tables(
  trials: pd.DataFrame, n_boot: int = stats.N_BOOT, seed: int = stats.SEED
) -> dict[str, pd.DataFrame] | None:
  """Success rate and time of random convex polygons per controller: against the vertex count,
  against the aspect ratio (each pooling the polygon seeds and the other axis), and overall.

  n_polygons counts the distinct (vertices, aspect, seed) polygons of a row.

  Returns:
      {"by_vertices", "by_aspect", "overall"} (the first two for the axes that vary), or None
      unless random_polygon trials vary in vertex count or aspect.
  """
  subset = trials[baseline_mask(trials, "") & (trials["object_shape"] == POLYGON_SHAPE)]
  axes = [a for a in POLYGON_AXES if _varies(subset, a)]
  if not axes:
    return None
  polygon = [c for c in (*POLYGON_AXES, POLYGON_SEED) if c in subset.columns]
  keys = _keys(subset)

  def summary(by: list[str]) -> pd.DataFrame:
    table = stats.summarize(subset, by, ["time_s"], n_boot, seed)
    n = subset.groupby(by)[polygon].apply(lambda g: len(g.drop_duplicates()))
    table.insert(len(by), "n_polygons", table.join(n.rename("n"), on=by)["n"])
    return table

  names = {"object_polygon_n_vertices": "by_vertices", "object_polygon_aspect": "by_aspect"}
  tables = {names[a]: summary([*keys, a]) for a in axes}
  tables["overall"] = summary(keys)
  return tables


def course_variants(trials: pd.DataFrame) -> pd.Series:
  """Obstacle-course variant of each trial, from its obstacles and goal_waypoints.

  "no obstacle", "N obstacle(s), fixed goal" (no waypoint or one: a fixed goal) or "N
  obstacle(s), moving goal (K waypoints)"; distinct layouts that share a name get " #i".
  """
  obstacles, waypoints = _text(trials, "obstacles"), _text(trials, "goal_waypoints")
  layouts = pd.DataFrame({"o": obstacles, "w": waypoints}).drop_duplicates()
  layouts["n_o"], layouts["n_w"] = layouts["o"].map(_count), layouts["w"].map(_count)
  layouts = layouts.sort_values(["n_o", "n_w", "o", "w"])

  def name(n_o: int, n_w: int) -> str:
    where = "no obstacle" if n_o == 0 else f"{n_o} obstacle{'s' if n_o > 1 else ''}"
    if n_w <= 1:
      return where if n_o == 0 else f"{where}, fixed goal"
    return f"{where}, moving goal ({n_w} waypoints)"

  named = [name(a, b) for a, b in zip(layouts["n_o"], layouts["n_w"], strict=True)]
  seen: dict[str, int] = {}
  repeated = {n for n in named if named.count(n) > 1}
  for i, n in enumerate(named):
    if n in repeated:
      seen[n] = seen.get(n, 0) + 1
      named[i] = f"{n} #{seen[n]}"
  names = dict(zip(zip(layouts["o"], layouts["w"], strict=True), named, strict=True))
  return pd.Series(
    [names[k] for k in zip(obstacles, waypoints, strict=True)], index=trials.index, name=VARIANT
  )


def course_table(
  trials: pd.DataFrame, n_boot: int = stats.N_BOOT, seed: int = stats.SEED
) -> pd.DataFrame | None:
  """Success rate, time and path efficiency per obstacle-course variant and controller.

  Returns:
      Rows (variant, n_obstacles, n_waypoints, controller, ...), variants in the order of
      `course_variants` (the obstacle-free baseline first), or None unless the (obstacles,
      goal_waypoints) layout varies (other families at their defaults).
  """
  subset = trials[baseline_mask(trials, "course")]
  if subset.empty:
    return None
  variants = course_variants(subset)
  if variants.nunique() < 2:
    return None
  subset = subset.assign(
    **{
      VARIANT: variants,
      "n_obstacles": _text(subset, "obstacles").map(_count),
      "n_waypoints": _text(subset, "goal_waypoints").map(_count),
    }
  )
  keys = [VARIANT, "n_obstacles", "n_waypoints", *_keys(subset)]
  table = stats.summarize(subset, keys, ["time_s", "path_efficiency"], n_boot, seed)
  rank = subset.drop_duplicates(VARIANT).set_index(VARIANT)[["n_obstacles", "n_waypoints"]]
  order = rank.assign(name=rank.index).sort_values(["n_obstacles", "n_waypoints", "name"])
  position = {v: i for i, v in enumerate(order.index)}
  table = _curves_only(table, keys[3:], VARIANT)
  if table.empty:
    return None
  by = [VARIANT, *[k for k in keys[3:] if k in table.columns]]
  return table.sort_values(
    by, key=lambda c: c.map(position) if c.name == VARIANT else c
  ).reset_index(drop=True)


# --- figures ---------------------------------------------------------------------------------


# Short line labels of key values: {column: format}.
SHORT = {
  "fault_time_s": "at {:g} s",
  "fault_time_spread_s": "spread {:g} s",
  "object_size_m": "{:g} m",
  "n_robots": "{:g} robots",
  "timeout_s": "timeout {:g} s",
  "arena_width_m": "arena {:g} m wide",
  "arena_height_m": "arena {:g} m high",
  "goal_distance_m": "goal {:g} m away",
}


def _line_label(named: dict, varying: Sequence[str]) -> str:
  parts = []
  for k in varying:
    v = named[k]
    if isinstance(v, str) or k == "controller":
      parts.append(str(v).replace("_", " "))
    elif isinstance(v, (bool, np.bool_)):
      parts.append(figures.switch_label(k, v))
    else:
      parts.append(SHORT.get(k, f"{label(k)} = {{:g}}").format(v))
  return ", ".join(parts) or "all trials"


def _finish(fig, trials: pd.DataFrame, what: str) -> None:
  """`figures._finish` with as many legend columns as the longest label leaves room for."""
  handles, labels = fig.axes[0].get_legend_handles_labels()
  longest = max((len(t) for t in labels), default=1)
  diverged = int((trials["status"] == "diverged").sum())
  fig.suptitle(f"{what}; {len(trials)} trials, {diverged} diverged (excluded)")
  ncols = max(1, min(4, len(handles), 100 // (longest + 6)))
  fig.legend(handles, labels, loc="outside lower center", ncols=ncols, frameon=False)


def _curves(
  panels: Sequence,
  table: pd.DataFrame,
  x: str,
  keys: Sequence[str],
  metrics: Sequence[str],
  log: bool = False,
) -> dict[tuple, str]:
  """Lines (mean, 95% CI) of `metrics` against `x`, one per value of `keys`, dodged sideways
  by 1% of the x range each (of the log range with `log`); returns the colour of each line."""
  keys = list(keys)
  varying = [k for k in keys if table[k].nunique(dropna=False) > 1]
  lines = list(table.groupby(keys, sort=True, dropna=False)) if keys else [((), table)]
  values = table[x].to_numpy(dtype=float)
  span = np.ptp(np.log10(values) if log else values) or 1.0
  colours = {}
  for i, (key, line) in enumerate(lines):
    key = key if isinstance(key, tuple) else (key,)
    named = dict(zip(keys, key, strict=True))
    line = line.sort_values(x)
    shift = (i - (len(lines) - 1) / 2) * 0.01 * span
    xs = line[x] * 10**shift if log else line[x] + shift
    colours[key] = f"C{i % 10}"
    for ax, metric in zip(panels, metrics, strict=True):
      figures.ci_errorbar(
        ax, xs, figures._ci_series(line, metric, _line_label(named, varying), colours[key])
      )
      if log:
        ax.set_xscale("log")
  return colours


def _subset_trials(trials: pd.DataFrame, family: str) -> pd.DataFrame:
  return trials[baseline_mask(trials, family)]


@figures._styled
def robustness_figure(
  table: pd.DataFrame, trials: pd.DataFrame, out: Path, vector: str
) -> list[Path]:
  """Success rate (Wilson 95% CI) and time (mean, 95% CI over successes) against the fraction
  of failed robots, one line per controller and fault kind / time."""
  keys = list(table.columns[: list(table.columns).index(FAULT_AXIS)])
  fig, panels = figures._figure(1, 2, 3.0)
  _curves(panels, table, FAULT_AXIS, keys, ("success_rate", "time_s"))
  for ax, metric in zip(panels, ("success_rate", "time_s"), strict=True):
    ax.set_ylabel(figures.metric_label(metric))
    ax.set_xlabel(label(FAULT_AXIS))
  _finish(fig, _subset_trials(trials, "faults"), "robot faults; time over successful trials")
  return figures._save(fig, out, "robustness", vector)


@figures._styled
def noise_figure(table: pd.DataFrame, trials: pd.DataFrame, out: Path, vector: str) -> list[Path]:
  """Success rate and time against each noise variable (one column of panels each, the other
  noise variables at their smallest value), one line per controller."""
  names = list(dict.fromkeys(table["noise"]))
  keys = list(table.columns[2 : list(table.columns).index("n_trials")])
  fig, panels = figures._figure(2, len(names), 3.6, sharey="row")
  for j, name in enumerate(names):
    rows = table[table["noise"] == name]
    column = [panels[j], panels[len(names) + j]]
    _curves(column, rows, "level", keys, ("success_rate", "time_s"))
    column[1].set_xlabel(textwrap.fill(label(name), 22))  # five labels side by side
  panels[0].set_ylabel(figures.metric_label("success_rate"))
  panels[len(names)].set_ylabel(figures.metric_label("time_s"))
  _finish(
    fig, _subset_trials(trials, "noise"), "sensor noise, one source at a time; time: successes"
  )
  return figures._save(fig, out, "noise", vector)


@figures._styled
def scalability_figure(
  table: pd.DataFrame, optimum: pd.DataFrame, trials: pd.DataFrame, out: Path, vector: str
) -> list[Path]:
  """Time, path efficiency, AE (mean, 95% CI over successes) and success rate against the
  robot count (log axis), one line per controller and size; a star marks each line's optimum
  (lowest mean time). The time panel also draws, dashed, each line's mean time with timeouts
  counted (`CAPPED_TIME`), a hollow star at its lowest."""
  keys = list(table.columns[: list(table.columns).index(ROBOTS_AXIS)])
  counts = table[ROBOTS_AXIS].to_numpy(dtype=float)
  log = counts.min() > 0 and counts.max() / counts.min() >= 10
  fig, panels = figures._figure(2, 2, 5.0, sharex=True)
  colours = _curves(panels, table, ROBOTS_AXIS, keys, SCALE_METRICS, log=log)
  for key, line in table.groupby(keys, sort=True, dropna=False) if keys else [((), table)]:
    key = key if isinstance(key, tuple) else (key,)
    line = line.sort_values(ROBOTS_AXIS)
    panels[0].plot(
      line[ROBOTS_AXIS],
      line[f"{CAPPED_TIME}_mean"],
      linestyle="--",
      linewidth=1.0,
      color=colours[key],
      alpha=0.8,
    )
  for r in optimum.itertuples(index=False):
    row = r._asdict()
    colour = colours[tuple(row[k] for k in keys)]
    for x, y, face in (
      (row[ROBOTS_AXIS], row["time_s_mean"], colour),
      (row[f"capped_{ROBOTS_AXIS}"], row["capped_time_s_mean"], "none"),
    ):
      panels[0].plot(
        x,
        y,
        marker="*",
        markersize=9,
        color=colour,
        markerfacecolor=face,
        markeredgecolor="black" if face != "none" else colour,
        markeredgewidth=0.5 if face != "none" else 1.0,
        linestyle="",
        zorder=5,
      )
  for ax, metric in zip(panels, SCALE_METRICS, strict=True):
    ax.set_ylabel(figures.metric_label(metric))
  for ax in panels[2:]:
    ax.set_xlabel(label(ROBOTS_AXIS))
  _finish(
    fig,
    _subset_trials(trials, ""),
    "scalability; metrics over successes, ★ lowest mean time\n"
    "dashed: time with timeouts counted, ☆ its lowest",
  )
  return figures._save(fig, out, "scalability", vector)


@figures._styled
def polygon_figure(
  tables: dict[str, pd.DataFrame], trials: pd.DataFrame, out: Path, vector: str
) -> list[Path]:
  """Success rate (Wilson 95% CI) and time against the vertex count and the aspect ratio of
  random convex polygons (each pooling the polygon seeds and the other axis), per controller."""
  axes = [
    (name, axis)
    for name, axis in (
      ("by_vertices", "object_polygon_n_vertices"),
      ("by_aspect", "object_polygon_aspect"),
    )
    if name in tables
  ]
  fig, panels = figures._figure(2, len(axes), 4.5, sharey="row")
  for j, (name, axis) in enumerate(axes):
    table = tables[name]
    keys = list(table.columns[: list(table.columns).index(axis)])
    column = [panels[j], panels[len(axes) + j]]
    _curves(column, table, axis, keys, ("success_rate", "time_s"))
    for ax in column:
      ax.set_xticks(sorted(table[axis].unique()))
    column[1].set_xlabel(label(axis))
  panels[0].set_ylabel(figures.metric_label("success_rate"))
  panels[len(axes)].set_ylabel(figures.metric_label("time_s"))
  polygons = trials[baseline_mask(trials, "") & (trials["object_shape"] == POLYGON_SHAPE)]
  _finish(fig, polygons, "random convex polygons; time over successful trials")
  return figures._save(fig, out, "polygons", vector)


@figures._styled
def course_figure(table: pd.DataFrame, trials: pd.DataFrame, out: Path, vector: str) -> list[Path]:
  """Bars of success rate (Wilson 95% CI) and time (mean, 95% CI over successes) per
  obstacle-course variant and controller."""
  variants = list(dict.fromkeys(table[VARIANT]))
  keys = list(table.columns[3 : list(table.columns).index("n_trials")])
  lines = list(table.groupby(keys, sort=True, dropna=False))
  fig, panels = figures._figure(1, 2, 3.0)
  for ax, metric in zip(panels, ("success_rate", "time_s"), strict=True):
    series = []
    for i, (key, rows) in enumerate(lines):
      key = key if isinstance(key, tuple) else (key,)
      named = dict(zip(keys, key, strict=True))
      rows = rows.set_index(VARIANT).reindex(variants)
      series.append(figures._ci_series(rows, metric, _line_label(named, keys), f"C{i % 10}"))
    figures._grouped_bars(
      ax, [v.replace(", ", "\n").replace(" (", "\n(") for v in variants], series
    )
    ax.set_ylabel(figures.metric_label(metric))
  _finish(fig, _subset_trials(trials, "course"), "obstacle course; time over successful trials")
  return figures._save(fig, out, "obstacle_course", vector)


# --- report ----------------------------------------------------------------------------------


def _rate_cell(frame: pd.DataFrame) -> list[str]:
  return [
    "–" if pd.isna(p) else f"{100 * p:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]"
    for p, lo, hi in zip(
      frame["success_rate_mean"],
      frame["success_rate_ci_low"],
      frame["success_rate_ci_high"],
      strict=True,
    )
  ]


def _time_cell(frame: pd.DataFrame, prefix: str = "") -> list[str]:
  return [
    "–" if pd.isna(m) else f"{m:.1f} [{lo:.1f}, {hi:.1f}]"
    for m, lo, hi in zip(
      *(frame[f"{prefix}time_s_{s}"] for s in ("mean", "ci_low", "ci_high")), strict=True
    )
  ]


def _key_cells(frame: pd.DataFrame, keys: Sequence[str]) -> dict:
  return {label(k) if k != "controller" else k: frame[k] for k in keys}


def _counts_markdown(frame: pd.DataFrame, keys: Sequence[str], extra: dict | None = None) -> str:
  cells = {
    **_key_cells(frame, keys),
    **(extra or {}),
    "trials": frame["n_trials"],
    "success": frame["n_success"],
    "timeout": frame["n_timeout"],
    "diverged": frame["n_diverged"],
    "success rate (%) [95% CI]": _rate_cell(frame),
    "time (s) [95% CI]": _time_cell(frame),
  }
  return report_table(cells)


def sections(
  trials: pd.DataFrame,
  out: Path,
  vector: str,
  n_boot: int = stats.N_BOOT,
  seed: int = stats.SEED,
) -> tuple[list[str], list[Path]]:
  """The report's beyond-the-dissertation sections, tables and figures, for the families that
  vary.

  Args:
      trials: trials table.
      out: output folder (exists).
      vector: "pdf" or "svg".
      n_boot: bootstrap resamples.
      seed: bootstrap seed.

  Returns:
      (markdown lines, written paths); both empty when no such variable varies.
  """
  md: list[str] = []
  written: list[Path] = []

  def table(name: str, frame: pd.DataFrame) -> str:
    written.append(out / f"{name}.csv")
    with store.atomic(written[-1]) as tmp:
      frame.to_csv(tmp, index=False)
    return f"[{name}.csv]({name}.csv)"

  def figure(paths: list[Path], title: str) -> None:
    written.extend(paths)
    png, vec = paths
    md.append(f"![{title}]({png.name})\n\n[{vec.suffix[1:].upper()}]({vec.name})\n")

  common = (
    "Success rate: Wilson 95% CI; time: mean and 95% bootstrap CI over successful trials; "
    "diverged trials counted, not in any statistic."
  )
  robust = robustness_table(trials, n_boot, seed)
  if robust is not None:
    keys = list(robust.columns[: list(robust.columns).index("n_trials")])
    md += [
      "## Robustness to robot faults",
      "",
      f"Against the fraction of robots that fail. {common} Table: "
      f"{table('robustness', robust)} (n_failed_mean: robots failed by the end of the "
      "trial, non-diverged trials).",
      "",
      _counts_markdown(robust, keys),
    ]
    figure(robustness_figure(robust, trials, out, vector), "robustness to faults")
  noise = noise_table(trials, n_boot, seed)
  if noise is not None:
    md += [
      "## Sensor noise",
      "",
      "One noise source at a time, the others at their smallest value (noise-free), so the "
      f"noise-free point is in every panel. {common} Table: {table('noise', noise)}.",
      "",
    ]
    figure(noise_figure(noise, trials, out, vector), "sensor noise")
  scale = scalability_table(trials, n_boot, seed)
  if scale is not None:
    optimum = scalability_optimum(scale)
    keys = list(optimum.columns[: list(optimum.columns).index(ROBOTS_AXIS)])
    md += [
      "## Scalability",
      "",
      "Time, path efficiency and AE (mean, 95% bootstrap CI over successful trials) and "
      "success rate against the robot count. The optimum is the count of lowest mean time "
      "per line, over the successful trials and, beside it, with timeouts counted (every "
      "timed-out trial at its timeout, over the trials that did not diverge: a count whose few "
      "successes are fast but whose other trials time out is no optimum there); *at edge*: it "
      "is the smallest or largest count tried, so the true optimum may lie outside. Tables: "
      f"{table('scalability', scale)}, {table('scalability_optimum', optimum)}.",
      "",
      report_table(
        {
          **_key_cells(optimum, keys),
          "optimal robots": optimum[ROBOTS_AXIS],
          "time (s) [95% CI]": _time_cell(optimum),
          "successes": optimum["time_s_n"],
          "success rate (%)": [f"{100 * p:.1f}" for p in optimum["success_rate_mean"]],
          "at edge": optimum["at_edge"].map({True: "yes", False: "no"}),
          "optimal robots, timeouts counted": optimum[f"capped_{ROBOTS_AXIS}"],
          "time (s) [95% CI], timeouts counted": _time_cell(optimum, "capped_"),
          "success rate (%), timeouts counted": [
            f"{100 * p:.1f}" for p in optimum["capped_success_rate_mean"]
          ],
          "at edge, timeouts counted": optimum["capped_at_edge"].map({True: "yes", False: "no"}),
        }
      ),
    ]
    figure(scalability_figure(scale, optimum, trials, out, vector), "scalability")
  polygons = polygon_tables(trials, n_boot, seed)
  if polygons is not None:
    links = ", ".join(table(f"polygons_{k}", v) for k, v in polygons.items())
    overall = polygons["overall"]
    keys = list(overall.columns[: list(overall.columns).index("n_polygons")])
    md += [
      "## Random convex polygons",
      "",
      "The proof's claim (any convex object reaches the goal) as a test: success per "
      "controller over random convex polygons, against vertex count and aspect ratio "
      f"(pooling the polygon seeds). {common} Tables: {links}.",
      "",
      _counts_markdown(overall, keys, {"polygons": overall["n_polygons"]}),
    ]
    figure(polygon_figure(polygons, trials, out, vector), "random convex polygons")
  course = course_table(trials, n_boot, seed)
  if course is not None:
    keys = [VARIANT, *course.columns[3 : list(course.columns).index("n_trials")]]
    md += [
      "## Obstacle course",
      "",
      "Per layout, named from the obstacles and goal_waypoints columns (one waypoint or "
      "none: a fixed goal). Success is the object touching the final goal disc. "
      f"{common} Table: {table('obstacle_course', course)}.",
      "",
      _counts_markdown(course, keys),
    ]
    figure(course_figure(course, trials, out, vector), "obstacle course")
  return md, written


def report_table(cells: dict) -> str:
  """`markdown.markdown_table` of a dict of columns."""
  return markdown.markdown_table(pd.DataFrame(cells))
