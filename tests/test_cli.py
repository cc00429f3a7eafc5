"""The command line as a newcomer meets it: strict options, short errors, defaults in the help,
one-line engine errors, a summary that names what ran and the real robots beside it, and a
progress bar that shows trials in flight with an ETA."""

import argparse
import io

import numpy as np
import pandas as pd
import pytest

from mjx_swarm import api, cli, config, progress, reference


def _subparsers(parser):
  for action in parser._actions:
    if isinstance(action, argparse._SubParsersAction):
      return action.choices
  return {}


def _fails(capsys, argv):
  with pytest.raises(SystemExit) as e:
    cli.main(argv)
  assert e.value.code == 2
  return capsys.readouterr().err.strip().splitlines()


def test_no_parser_accepts_abbreviations():
  parser = cli.build_parser()
  subs = _subparsers(parser)
  assert {"run", "sweep", "replay", "render", "bench", "figures"} <= set(subs)
  assert not parser.allow_abbrev
  for name, sub in subs.items():
    assert not sub.allow_abbrev, name


def test_misspelled_option_names_it_with_a_close_match_and_the_subcommand_usage(capsys):
  err = _fails(capsys, ["run", "--n-robot", "5"])
  assert len(err) == 2, err  # one line of error, one of usage: not the 60-line usage
  assert "--n-robot" in err[0] and "did you mean --n-robots?" in err[0]
  assert err[1].startswith("usage: mjx-swarm run ")
  err = _fails(capsys, ["sweep", "sweeps/table1.toml", "--trial", "2"])
  assert "did you mean --trials?" in err[0] and err[1].startswith("usage: mjx-swarm sweep")


def test_bad_value_is_one_line_naming_the_option(capsys):
  err = _fails(capsys, ["run", "--n-robots", "abc"])
  assert len(err) == 2, err
  assert "--n-robots" in err[0] and "'abc'" in err[0]
  assert err[1].startswith("usage: mjx-swarm run ")
  err = _fails(capsys, ["run", "--backend", "mjxx"])
  assert "did you mean mjx?" in err[0] and len(err) == 2


def test_run_help_shows_the_defaults(capsys):
  with pytest.raises(SystemExit):
    cli.main(["run", "--help"])
  text = " ".join(capsys.readouterr().out.split())
  for default in ("(default: 0)", "(default: runs/run)", "(default: auto)"):
    assert default in text


def test_every_option_has_help_with_its_default():
  for name, sub in _subparsers(cli.build_parser()).items():
    assert sub.description, name
    for action in sub._actions:
      if not action.option_strings or isinstance(action, argparse._HelpAction):
        continue
      assert action.help, (name, action.option_strings)
      if action.default not in (None, False, []):
        assert "default" in action.help.lower(), (name, action.option_strings)


def test_an_engine_that_cannot_run_is_one_line_and_a_nonzero_exit(monkeypatch, capsys, tmp_path):
  def broken(*_args, **_kw):
    raise RuntimeError("XlaRuntimeError: INTERNAL: no kernel image\n  at some/where.cc:12")

  monkeypatch.setattr(api, "run_trials", broken)
  rc = cli.main(["run", "--backend", "mjx", "--arenas", "1", "--out", str(tmp_path)])
  assert rc == 1
  text = capsys.readouterr().err
  err = [ln for ln in text.splitlines() if "error" in ln]
  assert len(err) == 1, err
  assert err[0].startswith("mjx-swarm run: error: the mjx engine could not run")
  assert "no kernel image" in err[0] and "Traceback" not in text
  with pytest.raises(RuntimeError):  # --traceback shows it
    cli.main(["--traceback", "run", "--backend", "mjx", "--arenas", "1", "--out", str(tmp_path)])


def _frame(n_success=3, n=4):
  status = ["success"] * n_success + ["timeout"] * (n - n_success)
  rng = np.random.default_rng(0)
  return pd.DataFrame(
    dict(
      status=status,
      time_s=rng.uniform(100, 300, n),
      path_efficiency=rng.uniform(0.5, 1, n),
      angular_error_deg=rng.uniform(0, 90, n),
    )
  )


def test_summary_names_the_scenario_and_the_real_robots():
  text = api.format_summary(_frame(), config.Scenario(), backend="mujoco")
  for part in (
    "controller seed",
    "circle 0.4 m",
    "20 robots",
    "timeout 600 s",
    "engine mujoco",
    "4 trials",
  ):
    assert part in text.splitlines()[0], part
  assert "Chen et al. 2015, Table I" in text and "15/15" in text
  assert "220 ± 26.3" in text and "0.914 ± 0.029" in text and "26.7 ± 16.8" in text
  rect = config.make(
    object_shape="rectangle",
    object_size_m=0.600374882885685,
    object_aspect=13.5 / 58.5,
    controller="chen2015",
  )
  text = api.format_summary(_frame(), rect)
  assert "controller chen2015" in text and "295.4 ± 183.1" in text and "14/15" in text


def test_no_reference_where_the_scenario_is_not_table1():
  for s in (
    config.make(n_robots=5),
    config.make(object_size_m=0.3),
    config.make(object_shape="square"),
  ):
    assert reference.table1_reference(s) is None
    assert "real e-pucks" not in api.format_summary(_frame(), s)


def test_table1_sizes_are_read_from_the_shipped_table():
  """The swept diameters that sweeps/table1.toml derives by hand, from the table's cm."""
  assert reference.table1_path().name == "chen2015_table1_real.csv"
  assert reference.swept_size_m("circle", "40 diameter") == (pytest.approx(0.40), None)
  assert reference.swept_size_m("scalene_triangle", "45-60-75 sides")[0] == pytest.approx(
    0.8544003745317531
  )
  d, aspect = reference.swept_size_m("rectangle", "58.5x13.5")
  assert d == pytest.approx(0.600374882885685) and aspect == pytest.approx(13.5 / 58.5)


def test_run_prints_its_scenario_and_reference(capsys, tmp_path):
  rc = cli.main(
    ["run", "--arenas", "1", "--timeout-s", "1", "--backend", "mujoco", "--out", str(tmp_path)]
  )
  assert rc == 0
  out = capsys.readouterr().out
  assert "scenario: controller seed, object circle 0.4 m, 20 robots, timeout 1 s" in out
  assert "engine mujoco" in out
  assert "real e-pucks (Chen et al. 2015, Table I" in out and "220 ± 26.3" in out
  assert "circle 40 cm diameter, 222 g" in out


def test_progress_shows_trials_in_flight_and_an_eta():
  assert progress.status_line(0, 8, 10.0) == "8 in flight, ETA once a trial ends"
  assert progress.status_line(2, 8, 10.0) == "6 in flight, ETA 0:30 from finished trials"
  line = progress.status_line(0, 8, 10.0, sim_s=100.0, timeout_s=600.0)
  assert line == "8 in flight, sim 100 s of 600 s, ETA at most 0:50"
  buf = io.StringIO()
  bar = progress.TrialProgress(4, "trials", timeout_s=600.0, file=buf)
  bar(1, 4)
  bar(4, 4)
  assert "in flight" in buf.getvalue() and "4/4 finished" in buf.getvalue()
  bar(4, 4)  # after the end: nothing more


def test_api_progress_option(monkeypatch):
  monkeypatch.setattr("sys.stderr", io.StringIO())  # not a terminal: off by default
  assert progress.resolve(None, 3) is None
  assert progress.resolve(False, 3) is None
  assert isinstance(progress.resolve(True, 3), progress.TrialProgress)
  f = lambda done, n: None
  assert progress.resolve(f, 3) is f


def test_api_run_draws_a_bar_when_asked(tiny, capsys):
  api.run(tiny, n_arenas=1, backend="mujoco", progress=True)
  err = capsys.readouterr().err
  assert "1/1 finished" in err and "in flight" in err


def test_sweep_summary_is_one_line_per_point_with_short_numbers():
  from mjx_swarm import sweep

  s = sweep.parse(
    {
      "seed": 0,
      "trials": 2,
      "axes": {"controller": ["seed", "chen2015"], "object_size_m": [0.30000000000000004, 0.4]},
    }
  )
  n = len(s.points)
  df = pd.DataFrame(
    dict(
      point_id=np.repeat(np.arange(n), 2),
      status=["success", "timeout"] * n,
      time_s=np.arange(2 * n) * 100.0 + 0.123456789,
      path_efficiency=np.full(2 * n, 0.81234567),
      angular_error_deg=np.full(2 * n, 12.3456789),
    )
  )
  lines = sweep.per_point_summary(s, df).splitlines()
  rows = [ln for ln in lines[1:] if ln.split()[0].isdigit()]
  assert len(rows) == n  # one line per point, none pooled
  head = lines[0].split()
  assert head[1:4] == ["success", "timeout", "diverged"]  # the status values' own words
  assert head[4:7] == ["time_s", "path_efficiency", "angular_error_deg"]  # the trials' columns
  assert set(head[4:7]) <= set(df.columns)
  for pid, row in enumerate(rows):
    assert row.split()[:2] == [str(pid), "1/2"]
    assert f"{200.0 * pid + 0.123456789:.1f}" in row and "0.812" in row and "12.3" in row
  assert rows[0].endswith("controller=seed, object_size_m=0.3")
  assert "0.30000000000000004" not in "\n".join(lines) and "0.8123456" not in "\n".join(lines)
  assert sweep.format_value(0.8544003745317531) == "0.8544"
  assert sweep.format_value([[0.1, 0.30000000000000004]]) == "[[0.1, 0.3]]"
  assert sweep.format_value(True) == "True" and sweep.format_value(3) == "3"


def test_a_sweep_that_ignores_sigint_says_how_to_stop_it(monkeypatch, capsys, tmp_path):
  """A script's job started with & ignores SIGINT (POSIX), and so Python and the sweep do: the
  sweep says so, naming SIGTERM, right after its plan line, before it runs anything; a bad
  input is still one line."""
  import os
  import signal

  from mjx_swarm import sweep as sweep_lib
  from mjx_swarm.cli import sweep as cli_sweep

  class Ran(Exception):
    pass

  real = sweep_lib.run_sweep

  def run_sweep(*args, log, **kw):
    if kw["chunk"] is not None:  # a bad --chunk: the real checks, which fail before the plan
      return real(*args, log=log, **kw)
    log("sweep table1: the plan")
    raise Ran

  monkeypatch.setattr(sweep_lib, "run_sweep", run_sweep)
  old_int, old_term = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
  argv = ["--traceback", "sweep", "sweeps/table1.toml", "--out", str(tmp_path / "o")]
  try:
    for ignored in (False, True):
      signal.signal(signal.SIGINT, signal.SIG_IGN if ignored else signal.default_int_handler)
      assert (cli_sweep.sigint_note() is None) is not ignored
      with pytest.raises(Ran):
        cli.main(argv)
      err = capsys.readouterr().err.splitlines()
      assert err[0] == "sweep table1: the plan"
      assert len(err) == 1 + ignored and ("ignores SIGINT" in err[-1]) is ignored, err
    note = err[-1]
    assert cli.main([*argv[1:], "--chunk", "0"]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--chunk" in err[0], err
  finally:
    signal.signal(signal.SIGINT, old_int)
    signal.signal(signal.SIGTERM, old_term)
  assert f"SIGTERM (kill {os.getpid()}) stops it" in note
