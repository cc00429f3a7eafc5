"""The committed Table I results (analysis/results/table1/) agree with the trials they came from.

`comparison.csv` is recomputed here from `data/trials.parquet` and the real-robot reference with
plain pandas, independently of `analysis.stats`, so a stale or hand-edited table fails.
"""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "analysis" / "results" / "table1"
REAL = ROOT / "analysis" / "reference" / "chen2015_table1_real.csv"
METRICS = {  # comparison metric -> (trials column, real mean column, real sd column)
    "time_s": ("time_s", "time_mean_s", "time_sd_s"),
    "path_efficiency": ("path_efficiency", "path_eff_mean", "path_eff_sd"),
    "angular_error_deg": ("angular_error_deg", "ae_mean_deg", "ae_sd_deg"),
}

pytestmark = pytest.mark.skipif(not (RESULTS / "data" / "trials.parquet").is_file(),
                                reason="no committed Table I results")


@pytest.fixture(scope="module")
def trials():
  return pd.read_parquet(RESULTS / "data" / "trials.parquet")


def test_every_trial_exactly_once(trials):
  assert not trials.duplicated(["point_id", "trial"]).any()
  counts = trials.groupby(["controller", "object_shape"]).size()
  assert len(counts) == 6 and (counts == 1000).all()
  assert set(trials.status) <= {"success", "timeout", "diverged"}
  assert (trials.success == (trials.status == "success")).all()


def test_comparison_csv_recomputes_from_the_trials(trials):
  table = pd.read_csv(RESULTS / "comparison.csv")
  real = pd.read_csv(REAL, comment="#").set_index("shape")
  assert len(table) == 6 * 4
  for (controller, shape), cell in trials.groupby(["controller", "object_shape"]):
    rows = table[(table["controller"] == controller) & (table["shape"] == shape)]
    rows = rows.set_index("metric")
    ok = cell[cell.status == "success"]
    for metric, (column, mean_col, sd_col) in METRICS.items():
      r, x = rows.loc[metric], ok[column].to_numpy(np.float64)
      assert r.sim_n == len(x)
      np.testing.assert_allclose([r.sim_mean, r.sim_sd, r.sim_median],
                                 [x.mean(), x.std(ddof=1), np.median(x)], rtol=1e-6)
      assert (r.real_mean, r.real_sd) == (real.loc[shape, mean_col], real.loc[shape, sd_col])
      assert r.within_1sd == (abs(x.mean() - r.real_mean) <= r.real_sd)
    r = rows.loc["success_rate"]
    n = int((cell.status != "diverged").sum())
    p = (cell.status == "success").sum() / n
    assert r.sim_n == n and r.sim_mean == pytest.approx(p)
    assert r.sim_sd == pytest.approx(np.sqrt(p * (1 - p) / n))
    p_real = real.loc[shape, "successes"] / real.loc[shape, "trials"]
    assert r.real_mean == pytest.approx(p_real)
    assert r.within_1sd == (abs(p - p_real) <= r.real_sd + 1e-12)


DT_DATA = sorted((RESULTS / "dt_data").glob("*/trials.parquet"))


@pytest.mark.skipif(not DT_DATA, reason="no committed timestep rerun")
def test_dt_convergence_csv_recomputes_from_the_paired_trials(trials):
  """Each row of dt_convergence.csv from the trials run at both dt (same point, trial and
  seed): the ratio of means over the pairs and its linearised 95% CI, in plain pandas."""
  table = pd.read_csv(RESULTS / "dt_convergence.csv")
  fine = pd.concat([pd.read_parquet(p) for p in DT_DATA], ignore_index=True)
  assert set(trials.dt_s) == {0.01} and set(fine.dt_s) == {0.005}
  assert not fine.duplicated(["point_id", "trial"]).any()
  pairs = trials.merge(fine, on=["point_id", "trial"], suffixes=("_a", "_b"))
  assert len(pairs) == len(fine) and (pairs.seed_a == pairs.seed_b).all()
  assert table.paired.all() and len(table) == 4 * pairs.groupby(
      ["controller_a", "object_shape_a"]).ngroups
  for r in table.itertuples():
    cell = pairs[(pairs.controller_a == r.controller) & (pairs.object_shape_a == r.shape)]
    if r.metric == "success_rate":
      keep = (cell.status_a != "diverged") & (cell.status_b != "diverged")
      a = (cell.status_a[keep] == "success").to_numpy(float)
      b = (cell.status_b[keep] == "success").to_numpy(float)
    else:
      keep = (cell.status_a == "success") & (cell.status_b == "success")
      a = cell.loc[keep, f"{r.metric}_a"].to_numpy(float)
      b = cell.loc[keep, f"{r.metric}_b"].to_numpy(float)
    ratio = b.mean() / a.mean()
    half = 1.959963984540054 * np.std((b - ratio * a) / a.mean(), ddof=1) / np.sqrt(len(a))
    assert (r.n, r.ref_n) == (len(a), len(a))
    np.testing.assert_allclose([r.ref_mean, r.mean, r.rel_change], [a.mean(), b.mean(),
                                                                    ratio - 1], rtol=1e-9)
    np.testing.assert_allclose([r.rel_ci_low, r.rel_ci_high],
                               [ratio - 1 - half, ratio - 1 + half], rtol=1e-9, atol=1e-12)
    assert r.shown_within_2pct == (-0.02 < ratio - 1 - half and ratio - 1 + half < 0.02)
