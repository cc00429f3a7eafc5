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
