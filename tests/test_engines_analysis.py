"""The engine comparison of the Table I means (analysis/engines.py) against NumPy references."""

import numpy as np
import pandas as pd
import pytest

from analysis import engines


def _trials(backend, rng, n=60, scale=1.0, fail=()):
  seeds = np.arange(n)
  status = np.where(np.isin(seeds, fail), "timeout", "success")
  t = rng.uniform(100, 300, n)
  return pd.DataFrame(
    {
      "backend": backend,
      "controller": "chen2015",
      "object_shape": "circle",
      "seed": seeds,
      "status": status,
      "success": status == "success",
      "time_s": t * scale,
      "path_efficiency": rng.uniform(0.5, 0.9, n),
      "angular_error_deg": rng.uniform(10, 200, n),
    }
  )


def test_a_scaled_engine_moves_its_mean_and_a_copy_does_not():
  rng = np.random.default_rng(0)
  ref = _trials("mujoco", rng, fail=(3, 7))
  other = ref.assign(backend="mjx-warp", time_s=ref.time_s * 1.1)
  other.loc[other.seed == 5, "status"] = "timeout"  # one more failure on the other engine
  table = engines.engine_comparison(ref, other).set_index("metric")
  both = (ref.status == "success") & (other.status == "success")
  assert table.loc["time_s", "n"] == both.sum()
  np.testing.assert_allclose(table.loc["time_s", "ref_mean"], ref.time_s[both].mean())
  np.testing.assert_allclose(table.loc["time_s", "mean"], other.time_s[both].mean())
  np.testing.assert_allclose(table.loc["time_s", "rel_change"], 0.1, rtol=1e-9)
  assert table.loc["time_s", "moved"]
  assert not table.loc["path_efficiency", "moved"]  # unchanged: CI of width 0 around 0
  assert table.loc["path_efficiency", "rel_change"] == 0
  np.testing.assert_allclose(table.loc["success_rate", "ref_mean"], 58 / 60)
  np.testing.assert_allclose(table.loc["success_rate", "mean"], 57 / 60)
  assert set(table["ref_backend"]) == {"mujoco"} and set(table["backend"]) == {"mjx-warp"}


def test_independent_noise_is_not_called_a_move():
  rng = np.random.default_rng(1)
  ref = _trials("mujoco", rng, n=400)
  other = _trials("mjx-warp", np.random.default_rng(2), n=400)  # same seeds, unrelated draws
  table = engines.engine_comparison(ref, other).set_index("metric")
  assert not table.loc["time_s", "moved"]
  low, high = table.loc["time_s", ["rel_ci_low", "rel_ci_high"]]
  assert low < 0 < high and high - low < 0.2


def test_a_seed_given_twice_in_a_cell_is_refused_naming_the_cell():
  rng = np.random.default_rng(3)
  ref = _trials("mujoco", rng, n=20)
  doubled = pd.concat([ref, ref.iloc[[4]]], ignore_index=True)
  with pytest.raises(
    ValueError, match=r"ref: seed 4 appears 2 times in the cell controller=chen2015"
  ):
    engines.engine_comparison(doubled, ref)
  with pytest.raises(ValueError, match=r"other: seed 4 appears 2 times"):
    engines.engine_comparison(ref, doubled)


def _write(trials, folder):
  folder.mkdir()
  ids = {"point_id": trials.controller.map({"chen2015": 0, "seed": 1}), "trial": trials.seed}
  trials.assign(**ids).to_parquet(folder / "trials.parquet")
  return folder


def test_the_command_pairs_one_controller_of_two_folders_by_where(tmp_path, capsys):
  rng = np.random.default_rng(4)
  chen = _trials("mujoco", rng, n=30)
  seed = _trials("mujoco", rng, n=30).assign(controller="seed", time_s=lambda t: t.time_s * 2)
  other = pd.concat([chen, seed]).assign(backend="mjx-warp")
  other.loc[other.controller == "seed", "time_s"] *= 1.5  # only seed's cell moves
  out = tmp_path / "out"
  argv = ["--ref", str(_write(chen, tmp_path / "a")), str(_write(seed, tmp_path / "b"))]
  argv += ["--other", str(_write(other, tmp_path / "c")), "--out", str(out)]
  assert engines.main([*argv, "--where", "controller=chen2015"]) == 0
  table = pd.read_csv(out / "engine_comparison.csv").set_index("metric")
  assert set(table.controller) == {"chen2015"}
  assert table.loc["time_s", "rel_change"] == 0 and table.loc["time_s", "n"] == 30
  assert engines.main(argv) == 0
  table = pd.read_csv(out / "engine_comparison.csv").set_index(["controller", "metric"])
  np.testing.assert_allclose(table.loc[("seed", "time_s"), "rel_change"], 0.5, rtol=1e-9)
  assert table.loc[("seed", "time_s"), "moved"]
  with pytest.raises(SystemExit):
    engines.main([*argv, "--where", "controller=nobody"])
  assert "controller=nobody" in capsys.readouterr().err
