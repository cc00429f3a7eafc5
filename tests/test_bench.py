"""The bench command runs and writes its files (no timing assertion: timings live in notes)."""

import json

from mjx_swarm import cli


def test_bench_smoke(tmp_path, capsys):
  rc = cli.main(["bench", "--robots", "3", "--no-mjx", "--cpu-batch", "2", "--steps", "2",
                 "--warmup-s", "0.5", "--out", str(tmp_path)])
  assert rc == 0
  out = json.loads((tmp_path / "bench.json").read_text())
  backends = [r["backend"] for r in out["rows"]]
  assert backends == ["mujoco-physics", "mujoco"]
  for r in out["rows"]:
    assert r["n_robots"] == 3 and r["batch"] == 2 and r["arena_steps_per_s"] > 0
    assert r["warmup_s"] == 0.5  # timed from 5 control steps into the trials
    assert abs(r["robot_steps_per_s"] - 3 * r["arena_steps_per_s"]) < 1e-6 * r["robot_steps_per_s"]
  printed = capsys.readouterr().out
  assert "mujoco-physics" in printed and "warm states, 3 robots: 0.5 s into 2 trials" in printed
  assert "versions" in out["provenance"]
