"""The bench command runs and writes its files (no timing assertion: timings live in notes)."""

import json
import os

import pytest

from mjx_swarm import cli


@pytest.mark.slow
def test_bench_smoke(tmp_path, capsys):
  rc = cli.main(
    [
      "bench",
      "--robots",
      "3",
      "--no-mjx",
      "--cpu-batch",
      "2",
      "--steps",
      "2",
      "--warmup-s",
      "0.5",
      "--solver",
      "newton,cg:30",
      "--out",
      str(tmp_path),
    ]
  )
  assert rc == 0
  out = json.loads((tmp_path / "bench.json").read_text())
  backends = [r["backend"] for r in out["rows"]]
  assert backends == ["mujoco-physics", "mujoco"] * 2  # each solver from the same warm states
  assert [r["solver"] for r in out["rows"]] == ["newton:8"] * 2 + ["cg:30"] * 2
  for r in out["rows"]:
    assert r["n_robots"] == 3 and r["batch"] == 2 and r["arena_steps_per_s"] > 0
    assert r["warmup_s"] == 0.5  # timed from 5 control steps into the trials
    assert abs(r["robot_steps_per_s"] - 3 * r["arena_steps_per_s"]) < 1e-6 * r["robot_steps_per_s"]
  printed = capsys.readouterr().out
  assert "mujoco-physics" in printed and "warm states, 3 robots: 0.5 s into 2 trials" in printed
  assert "versions" in out["provenance"]


@pytest.mark.slow
def test_bench_times_the_warp_engine(tmp_path):
  graphs = os.environ.get("MJX_SWARM_WARP_GRAPH")
  rc = cli.main(
    [
      "bench",
      "--robots",
      "3",
      "--batch",
      "2",
      "--steps",
      "1",
      "--no-baseline",
      "--engines",
      "mjx-warp",
      "--warmup-s",
      "0",
      "--mixed",
      "--kernels",
      "--out",
      str(tmp_path),
    ]
  )
  assert rc == 0
  assert os.environ.get("MJX_SWARM_WARP_GRAPH") == graphs  # the profile's setting is put back
  (case,) = json.loads((tmp_path / "kernels.json").read_text())["cases"]
  kernels = case["kernels"]
  assert case["n_robots"] == 3 and case["batch"] == 2 and case["nv"] == 3 * 3 + 6
  assert case["launches"] == sum(k["launches"] for k in kernels) > 20
  assert sum(k["seconds"] for k in kernels) == pytest.approx(case["kernels_s"])
  assert sum(k["share"] for k in kernels) == pytest.approx(1.0)
  assert case["kernels_s"] <= case["step_s"]
  assert [k["seconds"] for k in kernels] == sorted((k["seconds"] for k in kernels), reverse=True)
  names = " ".join(k["kernel"] for k in kernels)
  assert "narrowphase" in names and "linesearch" in names  # collision and the solver
  assert all(min(k["dim"]) > 0 for k in kernels)  # empty launches are not counted
  rows = json.loads((tmp_path / "bench.json").read_text())["rows"]
  assert [r["backend"] for r in rows] == ["mjx-warp", "mjx-warp"]
  assert [r["program"] for r in rows] == ["seed", "seed+chen2015"]  # --mixed: both policies
  assert rows[1]["arena_steps_per_s"] > 0 and rows[1]["contact_overflow_steps"] == 0
  assert rows[0]["arena_steps_per_s"] > 0 and rows[0]["contact_overflow_steps"] == 0
  held = rows[0]["warp_contacts_per_world"]
  assert 0 < held <= rows[0]["warp_contacts_per_world_budget"]
  summary = json.loads((tmp_path / "summary.json").read_text())
  assert summary["backend"] is None  # no 20-robot row: nothing to rank


def test_an_engine_that_runs_no_case_exits_nonzero(tmp_path, monkeypatch, capsys):
  from mjx_swarm import bench

  def broken(*a, **k):
    raise RuntimeError("no such device")

  monkeypatch.setattr(bench, "bench_mjx", broken)
  rc = cli.main(
    [
      "bench",
      "--robots",
      "3",
      "--batch",
      "2",
      "--steps",
      "1",
      "--no-baseline",
      "--engines",
      "mjx",
      "--warmup-s",
      "0",
      "--out",
      str(tmp_path),
    ]
  )
  assert rc == 1
  err = capsys.readouterr()
  assert "mjx robots=3 batch=2: RuntimeError: no such device" in err.out
  assert "mjx ran none of its 1 case(s)" in err.err


def test_summary_keeps_to_rows_of_one_controller():
  """A faster --mixed row, or a faster row of another --solver, beside them changes no summary
  key."""
  from mjx_swarm import bench

  row = dict(n_robots=20, batch=8, device="cpu", arena_steps_per_s=1.0, robot_steps_per_s=20.0)
  one = dict(row, backend="mjx-warp", program="seed")
  both = dict(row, backend="mjx-warp", program="seed+chen2015", robot_steps_per_s=99.0)
  base = dict(row, backend="mujoco", program="seed", robot_steps_per_s=2.0)
  cg = dict(row, backend="mjx-warp", program="seed", solver="cg:30", robot_steps_per_s=99.0)
  with_mixed = bench.summarize([base, one, both, cg], None)
  assert with_mixed == bench.summarize([base, one], None)
  assert with_mixed["robot_steps_per_s_20"] == 20.0 and with_mixed["ratio_vs_cpu"] == 10.0


@pytest.mark.parametrize("text", ["foo", "cg:0", "cg:x", "newton:-1", "pgs", "cg:201"])
def test_a_bad_solver_is_refused_naming_the_allowed_values(text, capsys):
  with pytest.raises(SystemExit) as e:
    cli.main(["bench", "--solver", f"newton,{text}", "--out", "unused"])
  assert e.value.code == 2
  err = capsys.readouterr().err
  assert f"argument --solver: {text!r} is not a solver; allowed: newton or cg" in err


def test_solver_names_parse_to_the_solver_and_its_iterations():
  from mjx_swarm import bench

  assert bench.parse_solver("cg:30") == ("cg", 30)
  assert bench.parse_solver(" Newton ") == ("newton", None)


def test_a_bench_solver_is_the_scenarios_solver_variables():
  """``--solver`` rows run the scenario's own ``solver`` and ``solver_iterations`` (the model
  every engine builds, and the batch's compile group), and name them in the row."""
  import mujoco

  from mjx_swarm import bench

  for pair, want, steps in [
    (None, mujoco.mjtSolver.mjSOL_NEWTON, 8),
    (("cg", None), mujoco.mjtSolver.mjSOL_CG, 30),
    (("cg", 12), mujoco.mjtSolver.mjSOL_CG, 12),
    (("newton", 5), mujoco.mjtSolver.mjSOL_NEWTON, 5),
  ]:
    kw = {} if pair is None else {"solver": pair}
    s, prep = bench._prepare(3, 2, **kw)
    assert (s.solver_steps, prep.static.solver_steps) == (steps, steps)
    assert all((m.opt.solver, m.opt.iterations) == (want, steps) for m in prep.models)
    assert bench._solver(prep) == f"{s.solver}:{steps}"
