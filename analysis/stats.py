"""Group summaries with bootstrap CIs, sweep-axis detection and the Table I comparison.

Over 400 lines because the Table I comparison's tests (Welch, Fisher, Newcombe's interval,
both trial conventions) sit beside the summaries they read.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats as scipy_stats

from analysis import io

N_BOOT = 2000
SEED = 0
STATS = ("mean", "sd", "median", "ci_low", "ci_high", "n")
# Canonical shape order: the dissertation's shape sweep, which keeps Table I's order.
SHAPES = ("circle", "square", "triangle", "scalene_triangle", "rectangle", "pentagon", "polygon")
SHAPE_METRICS = ("time_s", "path_efficiency", "angular_error_deg")
TABLE1_SHAPES = ("circle", "scalene_triangle", "rectangle")
TABLE1_METRICS = (*SHAPE_METRICS, "success_rate")
CONDITION_KEYS = ["controller", "object_shape"]
# Preferred order of sweep axes; derived columns (mass, area) go last so that they are seen as
# determined by size/density instead of being taken as an axis of its own.
AXIS_FIRST = ("n_robots", "object_size_m", "object_density_kg_m2")
AXIS_LAST = ("object_mass_kg", "object_area_m2")
# Identifiers, not quantities: a curve against a generator seed means nothing (the polygons
# study aggregates over it instead).
NOT_AXES = ("object_polygon_seed",)
REFERENCE_DIR = Path(__file__).with_name("reference")
REAL_TABLE1 = "chen2015_table1_real.csv"
SEED_TABLE1 = "seed_sim_table1.csv"
SEED_SHAPES = "seed_shape_sweep.csv"
# Reference CSV column patterns per metric; a `_pct` suffix marks percent (converted to a ratio).
REFERENCE_COLUMNS = {
  "time_s": "time_{}_s",
  "path_efficiency": "path_eff_{}",
  "angular_error_deg": "ae_{}_deg",
}
Z95 = 1.959963984540054
ALPHA = 0.05  # significance level of the Table I tests: a cell passes when p >= ALPHA
# Columns that the Table I tests add to the comparison (after within_1sd).
TEST_COLUMNS = (
  "real_n",
  "test",
  "welch_df",
  "welch_p",
  "diff_ci_low",
  "diff_ci_high",
  "sd_ratio",
  "passes_05",
)


def bootstrap_ci(
  values: Sequence[float], n_boot: int = N_BOOT, seed: int = SEED, level: float = 0.95
) -> tuple[float, float]:
  """Percentile bootstrap confidence interval of the mean.

  Each call draws n_boot resamples with replacement (in blocks of at most 2**22 values) from a
  fresh `np.random.default_rng(seed)`, so the interval depends only on (values, n_boot, seed,
  level), not on which other groups were summarised before.

  Args:
      values: sample (NaN-free).
      n_boot: number of resamples with replacement.
      seed: seed of the numpy Generator.
      level: coverage of the interval.

  Returns:
      (low, high); (NaN, NaN) for an empty sample.
  """
  x = np.asarray(values, dtype=float)
  if x.size == 0:
    return math.nan, math.nan
  rng = np.random.default_rng(seed)
  block = max(1, 2**22 // x.size)  # resamples per draw, bounding memory at about 32 MB
  means = np.concatenate(
    [
      x[rng.integers(0, x.size, size=(min(block, n_boot - i), x.size))].mean(axis=1)
      for i in range(0, n_boot, block)
    ]
  )
  low, high = np.percentile(means, [50 * (1 - level), 50 * (1 + level)])
  return float(low), float(high)


def wilson_ci(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
  """Wilson score interval of a binomial proportion (95% by default).

  Args:
      successes: number of successes.
      n: number of trials.
      z: normal quantile of the interval.

  Returns:
      (low, high); (NaN, NaN) when n is 0.
  """
  if n == 0:
    return math.nan, math.nan
  p = successes / n
  denominator = 1 + z * z / n
  centre = (p + z * z / (2 * n)) / denominator
  half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
  return max(0.0, centre - half), min(1.0, centre + half)


def describe(values: pd.Series, n_boot: int = N_BOOT, seed: int = SEED) -> dict[str, float]:
  """Mean, sd (ddof=1), median, bootstrap 95% CI of the mean and n of the non-NaN values.

  Args:
      values: sample; NaN entries are dropped.
      n_boot: bootstrap resamples.
      seed: bootstrap seed.

  Returns:
      Dict keyed by `STATS`.
  """
  x = pd.to_numeric(values).dropna().to_numpy(dtype=float)
  low, high = bootstrap_ci(x, n_boot, seed)
  return {
    "mean": x.mean() if x.size else math.nan,
    "sd": x.std(ddof=1) if x.size > 1 else math.nan,
    "median": float(np.median(x)) if x.size else math.nan,
    "ci_low": low,
    "ci_high": high,
    "n": x.size,
  }


def proportion(successes: int, n: int) -> dict[str, float]:
  """Success rate with its binomial sd sqrt(p(1-p)/n) and Wilson 95% CI, keyed by `STATS`.

  Args:
      successes: number of successes.
      n: number of trials.

  Returns:
      Dict keyed by `STATS` (median is NaN).
  """
  p = successes / n if n else math.nan
  low, high = wilson_ci(successes, n)
  sd = math.sqrt(p * (1 - p) / n) if n else math.nan
  return {"mean": p, "sd": sd, "median": math.nan, "ci_low": low, "ci_high": high, "n": n}


def summarize(
  trials: pd.DataFrame,
  by: Sequence[str],
  metrics: Sequence[str] | None = None,
  n_boot: int = N_BOOT,
  seed: int = SEED,
) -> pd.DataFrame:
  """Summarise trials per group.

  Counts are over all trials. The success rate is successes / (trials - diverged), with its
  binomial sd and Wilson CI. Metric statistics (`STATS`) are over successful trials only, so
  diverged (and timed-out) trials never enter them.

  Args:
      trials: trials table.
      by: grouping columns.
      metrics: metric columns to describe (default: all of `io.METRICS` present).
      n_boot: bootstrap resamples.
      seed: bootstrap seed.

  Returns:
      One row per group, sorted by `by`: the keys, n_trials, n_success, n_timeout, n_diverged,
      then `{name}_{stat}` for name in success_rate and the metrics.
  """
  by = list(by)
  missing = [c for c in by if c not in trials.columns]
  if missing:
    raise ValueError(f"cannot group by missing column(s): {', '.join(missing)}")
  metrics = [m for m in (metrics or io.METRICS) if m in trials.columns]
  rows = []
  for key, group in trials.groupby(by, sort=True, dropna=False):
    counts = group["status"].value_counts()
    n_success, n_timeout, n_diverged = (int(counts.get(s, 0)) for s in io.STATUSES)
    row = dict(zip(by, key, strict=True))
    row.update(n_trials=len(group), n_success=n_success, n_timeout=n_timeout, n_diverged=n_diverged)
    row.update(_prefixed("success_rate", proportion(n_success, len(group) - n_diverged)))
    successes = group[group["status"] == "success"]
    for metric in metrics:
      row.update(_prefixed(metric, describe(successes[metric], n_boot, seed)))
    rows.append(row)
  return pd.DataFrame(rows)


def _prefixed(name: str, stats: dict) -> dict:
  return {f"{name}_{stat}": value for stat, value in stats.items()}


def long_form(summary: pd.DataFrame, keys: Sequence[str], names: Sequence[str]) -> pd.DataFrame:
  """Reshape a `summarize` table to one row per (keys, metric) with the `STATS` columns.

  Args:
      summary: output of `summarize`.
      keys: key columns to keep.
      names: metric names (including success_rate) to stack, in this order.

  Returns:
      Long table with columns keys, metric, *STATS.
  """
  parts = [
    summary[list(keys)].assign(metric=name, **{s: summary[f"{name}_{s}"] for s in STATS})
    for name in names
  ]
  return pd.concat(parts, ignore_index=True)


def sort_shapes(table: pd.DataFrame, by: Sequence[str]) -> pd.DataFrame:
  """Sort rows by `by`, shape columns in the canonical `SHAPES` order (unknown shapes last).

  Args:
      table: table to sort.
      by: sort columns; `object_shape` and `shape` use the canonical order.

  Returns:
      Sorted table with a fresh index.
  """
  rank = {shape: i for i, shape in enumerate(SHAPES)}

  def key(column: pd.Series) -> pd.Series:
    return column.map(rank) if column.name in ("object_shape", "shape") else column

  return table.sort_values(list(by), key=key, kind="stable").reset_index(drop=True)


def reference_stats(name: str) -> pd.DataFrame:
  """Read a reference table as long (shape, metric, mean, sd) in SI units, ratio efficiency.

  success_rate (where the table has successes and trials) is successes / trials, with the
  binomial sd sqrt(p(1-p)/n).

  Args:
      name: file name in `analysis/reference/`.

  Returns:
      Long reference table.
  """
  ref = pd.read_csv(REFERENCE_DIR / name, comment="#")

  def part(metric: str, mean: pd.Series, sd: pd.Series) -> pd.DataFrame:
    return pd.DataFrame({"shape": ref["shape"], "metric": metric, "mean": mean, "sd": sd})

  parts = []
  for metric, pattern in REFERENCE_COLUMNS.items():
    for suffix, scale in (("", 1.0), ("_pct", 0.01)):
      mean, sd = pattern.format("mean") + suffix, pattern.format("sd") + suffix
      if mean in ref.columns:
        parts.append(part(metric, ref[mean] * scale, ref[sd] * scale))
  if {"successes", "trials"} <= set(ref.columns):
    p = ref["successes"] / ref["trials"]
    parts.append(part("success_rate", p, np.sqrt(p * (1 - p) / ref["trials"])))
  return pd.concat(parts, ignore_index=True)


def shape_table(trials: pd.DataFrame, n_boot: int = N_BOOT, seed: int = SEED) -> pd.DataFrame:
  """Per (controller, shape) summary of time, path efficiency and AE, with the dissertation's
  shape-sweep mean/sd beside it as `diss_{metric}_{mean,sd}` (NaN where the shape is not there).

  Args:
      trials: trials table.
      n_boot: bootstrap resamples.
      seed: bootstrap seed.

  Returns:
      Summary with n_points (how many sweep points each row pools) after the keys.
  """
  summary = summarize(trials, CONDITION_KEYS, SHAPE_METRICS, n_boot, seed)
  points = io.point_parameters(trials).groupby(CONDITION_KEYS).size().rename("n_points")
  summary.insert(2, "n_points", summary.join(points, on=CONDITION_KEYS)["n_points"])
  ref = reference_stats(SEED_SHAPES).pivot(index="shape", columns="metric", values=["mean", "sd"])
  ref.columns = [f"diss_{metric}_{stat}" for stat, metric in ref.columns]
  ref = ref[[f"diss_{m}_{s}" for m in SHAPE_METRICS for s in ("mean", "sd")]]
  return sort_shapes(summary.join(ref, on="object_shape"), CONDITION_KEYS)


def point_summary(trials: pd.DataFrame, n_boot: int = N_BOOT, seed: int = SEED) -> pd.DataFrame:
  """Per sweep point summary of all metrics, with the point's constant parameters.

  Args:
      trials: trials table.
      n_boot: bootstrap resamples.
      seed: bootstrap seed.

  Returns:
      One row per (source, point_id): keys, parameters, then the `summarize` columns.
  """
  summary = summarize(trials, io.POINT_KEYS, None, n_boot, seed)
  return io.point_parameters(trials).merge(summary, on=io.POINT_KEYS, validate="1:1")


def welch(
  mean1: float, sd1: float, n1: float, mean2: float, sd2: float, n2: float, level: float = 0.95
) -> dict[str, float]:
  """Welch's unequal-variance t-test of two samples given by their summaries.

  t = (mean1 - mean2) / se, se = sqrt(sd1^2 / n1 + sd2^2 / n2), with the Welch-Satterthwaite
  df = se^4 / ((sd1^2 / n1)^2 / (n1 - 1) + (sd2^2 / n2)^2 / (n2 - 1)); two-sided p from the t
  distribution (`scipy.stats.ttest_ind_from_stats`, equal_var=False), and the `level` CI of
  mean1 - mean2, diff +- t_{(1 + level) / 2, df} se.

  Returns:
      Dict with welch_df, welch_p, diff_ci_low, diff_ci_high; NaN where a sample has n < 2 or
      an sd is missing.
  """
  nan = {
    "welch_df": math.nan,
    "welch_p": math.nan,
    "diff_ci_low": math.nan,
    "diff_ci_high": math.nan,
  }
  values = (mean1, sd1, n1, mean2, sd2, n2)
  if any(pd.isna(v) for v in values) or n1 < 2 or n2 < 2:
    return nan
  v1, v2 = sd1**2 / n1, sd2**2 / n2
  se = math.sqrt(v1 + v2)
  if se == 0:
    return nan
  df = (v1 + v2) ** 2 / (v1**2 / (n1 - 1) + v2**2 / (n2 - 1))
  p = scipy_stats.ttest_ind_from_stats(mean1, sd1, n1, mean2, sd2, n2, equal_var=False).pvalue
  half = float(scipy_stats.t.ppf(0.5 + level / 2, df)) * se
  diff = mean1 - mean2
  return {
    "welch_df": df,
    "welch_p": float(p),
    "diff_ci_low": diff - half,
    "diff_ci_high": diff + half,
  }


def two_proportions(k1: int, n1: int, k2: int, n2: int, z: float = Z95) -> dict[str, float]:
  """Compare two success rates k1 / n1 and k2 / n2.

  p: Fisher's exact test, two-sided (`scipy.stats.fisher_exact` on the 2 x 2 table), which
  holds at the real robots' 15 trials and at a rate of 0 or 1, where a normal approximation
  does not. CI of p1 - p2: Newcombe's hybrid score interval (Newcombe 1998, method 10), from
  the two Wilson intervals (l_i, u_i): d - sqrt((p1 - l1)^2 + (u2 - p2)^2) to
  d + sqrt((u1 - p1)^2 + (p2 - l2)^2).

  Returns:
      Dict with welch_df (NaN: no df), welch_p (Fisher's p), diff_ci_low, diff_ci_high.
  """
  if not (n1 and n2):
    return {
      "welch_df": math.nan,
      "welch_p": math.nan,
      "diff_ci_low": math.nan,
      "diff_ci_high": math.nan,
    }
  table = [[k1, n1 - k1], [k2, n2 - k2]]
  p = float(scipy_stats.fisher_exact(table, alternative="two-sided").pvalue)
  p1, p2 = k1 / n1, k2 / n2
  (l1, u1), (l2, u2) = wilson_ci(k1, n1, z), wilson_ci(k2, n2, z)
  d = p1 - p2
  return {
    "welch_df": math.nan,
    "welch_p": p,
    "diff_ci_low": d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2),
    "diff_ci_high": d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2),
  }


def real_sample_sizes(name: str = REAL_TABLE1, timeouts_counted: bool = False) -> pd.Series:
  """n of a reference table's metric means, per shape: its successes (means over successful
  trials) or, with `timeouts_counted`, its trials (means over every trial)."""
  ref = pd.read_csv(REFERENCE_DIR / name, comment="#").set_index("shape")
  return ref["trials" if timeouts_counted else "successes"].astype(int)


def add_tests(table: pd.DataFrame, real_n: pd.Series, real_trials: pd.Series) -> pd.DataFrame:
  """Add `TEST_COLUMNS` to comparison rows (sim_*, real_mean, real_sd per shape and metric).

  A metric row: Welch's t-test (`welch`) of our sample (sim_mean, sim_sd, sim_n) against the
  real mean, sd and n = real_n[shape]; sd_ratio = sim_sd / real_sd. A success_rate row: the
  two-proportion comparison (`two_proportions`) of our successes / sim_n against the real
  successes / real_trials[shape], with test "fisher_exact" and sd_ratio NaN (sim_sd there is
  a standard error, and the real one is 0 at 15 / 15). passes_05: p >= ALPHA.

  Args:
      table: comparison rows.
      real_n: real n of the metric means per shape.
      real_trials: real trials per shape (the success-rate denominator).

  Returns:
      The rows with the `TEST_COLUMNS` appended.
  """
  rows = []
  for r in table.itertuples():
    if r.metric == "success_rate":
      n_real = int(real_trials.get(r.shape, 0))
      k_real = round(r.real_mean * n_real) if n_real else 0
      k_sim = round(r.sim_mean * r.sim_n) if r.sim_n else 0
      result = two_proportions(k_sim, int(r.sim_n), k_real, n_real)
      row = {"real_n": n_real, "test": "fisher_exact", **result, "sd_ratio": math.nan}
    else:
      n_real = int(real_n.get(r.shape, 0))
      result = welch(r.sim_mean, r.sim_sd, r.sim_n, r.real_mean, r.real_sd, n_real)
      ratio = r.sim_sd / r.real_sd if r.real_sd else math.nan
      row = {"real_n": n_real, "test": "welch", **result, "sd_ratio": ratio}
    row["passes_05"] = bool(row["welch_p"] >= ALPHA)
    rows.append(row)
  tests = pd.DataFrame(rows, index=table.index, columns=list(TEST_COLUMNS))
  return pd.concat([table, tests], axis=1)


def comparison_table(
  trials: pd.DataFrame, n_boot: int = N_BOOT, seed: int = SEED
) -> pd.DataFrame | None:
  """Compare our Table I shapes with Chen et al.'s real robots and the dissertation's simulation.

  within_1sd is |sim_mean - real_mean| <= real_sd. For success_rate the real mean is
  successes / trials of the real table and real_sd is the binomial sd sqrt(p(1-p)/n_real) (0 for
  15/15, so only an exact match is "within"); sim_sd is the same binomial sd of our rate.
  Metrics are over successful trials, so the real n of a metric is the real successes (15, 14
  and 14); the tests beside within_1sd are `add_tests`'s (Welch's t-test for a metric, Fisher's
  exact test for the success rate).

  Args:
      trials: trials table.
      n_boot: bootstrap resamples.
      seed: bootstrap seed.

  Returns:
      Rows (controller, shape, metric) with sim_*, real_*, within_1sd, `TEST_COLUMNS` and
      seed_sim_* columns, or None if no trial uses a Table I shape.
  """
  subset = trials[trials["object_shape"].isin(TABLE1_SHAPES)]
  if subset.empty:
    return None
  summary = summarize(subset, CONDITION_KEYS, SHAPE_METRICS, n_boot, seed)
  sim = long_form(summary, CONDITION_KEYS, TABLE1_METRICS).rename(
    columns={"object_shape": "shape", **{s: f"sim_{s}" for s in STATS}}
  )
  real = reference_stats(REAL_TABLE1).rename(columns={"mean": "real_mean", "sd": "real_sd"})
  seed_sim = reference_stats(SEED_TABLE1).rename(
    columns={"mean": "seed_sim_mean", "sd": "seed_sim_sd"}
  )
  table = sim.merge(real, on=["shape", "metric"], how="left")
  table["within_1sd"] = (table["sim_mean"] - table["real_mean"]).abs() <= table["real_sd"]
  table = add_tests(table, real_sample_sizes(), real_sample_sizes(timeouts_counted=True))
  table = table.merge(seed_sim, on=["shape", "metric"], how="left")
  return sort_shapes(table, ["controller", "shape"])


def sweep_flags(trials: pd.DataFrame) -> list[str]:
  """Boolean parameters, and scenario variables of a fixed set of choices (e.g.
  ``object_floor_support``), that vary within a (controller, shape) condition: switches a sweep
  turns on and off or between. `sweep_axes` leaves them out (a switch is no x axis), so every
  table and figure that pools the points of a condition along an axis keeps them apart by
  these."""
  points = io.point_parameters(trials)
  choices = _choice_variables()
  return [
    c
    for c in points.columns
    if (pd.api.types.is_bool_dtype(points[c]) or c in choices)
    and c not in io.POINT_KEYS
    and c not in CONDITION_KEYS
    and points.groupby(CONDITION_KEYS)[c].nunique().max() > 1
  ]


def _choice_variables() -> set[str]:
  """Scenario variables that take one of a fixed set of values (mjx_swarm.config)."""
  try:
    from mjx_swarm import config
  except ImportError:  # the analysis package also runs without the simulator
    return set()
  return {n for n, f in config.FIELDS.items() if f.metadata["choices"] is not None}


def sweep_axes(trials: pd.DataFrame) -> list[str]:
  """Numeric parameters that vary across sweep points within a (controller, shape) condition.

  Candidates are taken in `AXIS_FIRST` order, then table order, then `AXIS_LAST`; a candidate is
  an axis only if it is not already determined by the axes found before it (so a mass derived
  from size and density is not an axis of its own).

  Args:
      trials: trials table.

  Returns:
      Axis column names.
  """
  points = io.point_parameters(trials)
  numeric = [
    c
    for c in points.columns
    if c not in [*io.POINT_KEYS, *CONDITION_KEYS, *NOT_AXES]
    and pd.api.types.is_numeric_dtype(points[c])
    and not pd.api.types.is_bool_dtype(points[c])
  ]
  middle = [c for c in numeric if c not in AXIS_FIRST + AXIS_LAST]
  ordered = (
    [c for c in AXIS_FIRST if c in numeric] + middle + [c for c in AXIS_LAST if c in numeric]
  )
  axes: list[str] = []
  for column in ordered:
    if points.groupby(CONDITION_KEYS + axes, dropna=False)[column].nunique().max() > 1:
      axes.append(column)
  return axes


def pooled_parameters(trials: pd.DataFrame) -> dict[tuple, list[str]]:
  """Parameters that differ between the sweep points pooled in one (controller, shape) row.

  Args:
      trials: trials table.

  Returns:
      {(controller, shape): [parameter, ...]} for conditions that pool differing points.
  """
  points = io.point_parameters(trials).drop(columns=io.POINT_KEYS)
  varying = points.groupby(CONDITION_KEYS, dropna=False).nunique(dropna=False) > 1
  return {key: list(row.index[row]) for key, row in varying.iterrows() if row.any()}
