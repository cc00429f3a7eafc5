"""The ``mjx-swarm`` command line: run, sweep, replay, render, ui, bench and figures.

Each subcommand lives in its own module, which defines ``register(subparsers)``; the parser of
a subcommand sets ``func(args) -> int``. Scenario variables become options generated from
``config.describe()``, so every variable can be set from the command line.
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import importlib
import json
import re
import sys
import time
from pathlib import Path

from mjx_swarm import config

# subcommand module -> what it provides; a module that is absent is skipped.
SUBCOMMAND_MODULES = ("mjx_swarm.cli", "mjx_swarm.sweep", "mjx_swarm.render", "mjx_swarm.ui",
                      "mjx_swarm.bench")


def add_scenario_options(parser: argparse.ArgumentParser) -> None:
  """Adds one ``--name`` option per scenario variable (default: the scenario's default)."""
  g = parser.add_argument_group("scenario variables (SI units unless the name says otherwise)")
  for v in config.describe():
    flag = "--" + v["name"].replace("_", "-")
    unit = f" [{v['unit']}]" if v["unit"] else ""
    rng = f" range {v['lo']}..{v['hi']}." if v["lo"] is not None else ""
    choices = f" one of {', '.join(v['choices'])}." if v["choices"] else ""
    help_ = f"{v['doc']}{unit}. default {v['default']}.{rng}{choices} {v['source']}"
    if v["type"] == "bool":
      g.add_argument(flag, dest=v["name"], action=argparse.BooleanOptionalAction, default=None,
                     help=help_)
    elif v["name"] in config.POINT_LIST_FIELDS:
      g.add_argument(flag, dest=v["name"], type=json.loads, default=None,
                     help=help_ + ' As JSON, e.g. "[[0,0],[1,0],[0,1]]".')
    elif v["name"] in config.POLYGON_LIST_FIELDS:
      g.add_argument(flag, dest=v["name"], type=json.loads, default=None,
                     help=help_ + ' As JSON, e.g. "[[[0,-0.3],[0.2,-0.3],[0.2,0.3],[0,0.3]]]".')
    else:
      kind = {"int": int, "float": float}.get(v["type"], str)
      g.add_argument(flag, dest=v["name"], type=kind, default=None, help=help_)
  parser.add_argument("--scenario", type=Path, default=None,
                      help="TOML file of scenario variables (options given here override it)")


def scenario_from_args(args: argparse.Namespace) -> config.Scenario:
  """The scenario given by --scenario FILE and the per-variable options."""
  values = {}
  if getattr(args, "scenario", None):
    values.update(config.read_toml(args.scenario, "--scenario file"))
  for f in dataclasses.fields(config.Scenario):
    v = getattr(args, f.name, None)
    if v is not None:
      values[f.name] = v
  return config.make(**values)


def tqdm_progress(total: int, desc: str, timeout_s: float | None = None, in_flight: bool = True):
  """A bar of finished trials that also shows those in flight and an ETA (``progress``)."""
  from mjx_swarm import progress
  return progress.TrialProgress(total, desc, timeout_s=timeout_s, in_flight=in_flight)


def register(sub) -> None:
  p = sub.add_parser("run", help="run trials of one scenario and print a summary",
                     description="Runs --arenas trials of one scenario as one batch, prints "
                     "successes and mean/sd/median of each metric, and writes DIR/trials.parquet "
                     "with DIR/provenance.json.")
  add_scenario_options(p)
  p.add_argument("--arenas", type=int, default=None,
                 help="number of trials, run as one batch (default: sized to the device)")
  p.add_argument("--seed", type=int, default=0,
                 help="seed of the run; trial i uses the seed derived from (seed, 0, i) "
                 "(default: %(default)s)")
  p.add_argument("--backend", choices=config.BACKENDS, default="auto",
                 help="mjx-warp (GPU engine: MJX's Warp backend), mjx (MJX's JAX backend), mujoco "
                 "(CPU engine, fast on a CPU), auto: mjx-warp on a CUDA GPU with warp-lang, mjx on "
                 "another accelerator, else mujoco (default: %(default)s)")
  p.add_argument("--out", type=Path, default=Path("runs/run"),
                 help="output folder (default: %(default)s)")
  p.add_argument("--csv", action="store_true", help="write trials.csv instead of parquet")
  p.add_argument("--force", action="store_true",
                 help="write into --out although it holds other results (they are replaced)")
  p.set_defaults(func=cmd_run)
  # `figures` is the analysis package's command (pandas + matplotlib, no jax), mounted here.
  try:
    from analysis import cli as analysis_cli
  except ModuleNotFoundError:
    return
  f = sub.add_parser("figures", help="rebuild every figure, table and the report from results",
                     description="Reads one or more results folders (or trials tables) and "
                     "writes the figures (PNG plus PDF or SVG), the tables and report.md. Needs "
                     "only pandas and matplotlib: a report can be rebuilt without jax.")
  analysis_cli.add_arguments(f)
  f.set_defaults(func=lambda a: analysis_cli.run(a))


def run_ident(scenario: config.Scenario, seed: int, n: int, backend: str) -> str:
  """What identifies a run's results: the same scenario, seed, trials and engine give them."""
  import hashlib
  data = dict(scenario=dataclasses.asdict(scenario), seed=seed, n=n, backend=backend)
  return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:16]


def cmd_run(args) -> int:
  from mjx_swarm import api, store
  scenario = scenario_from_args(args)  # every input is checked before the folder is touched
  seed = config.check_seed("--seed", args.seed)
  n = api.check_batch(scenario, api.default_arenas(args.backend) if args.arenas is None
                      else args.arenas, "--arenas", args.backend)
  store.check_writable(args.out)
  ident = run_ident(scenario, seed, n, args.backend)
  with store.open_folder(args.out, "run", ident, force=args.force):
    return _run(args, scenario, seed, n)


def _run(args, scenario: config.Scenario, seed: int, n: int) -> int:
  from mjx_swarm import api, store
  t0 = time.perf_counter()
  print(api.scenario_line(scenario, backend=args.backend, n_trials=n), file=sys.stderr)
  bar = tqdm_progress(n, "trials", scenario.timeout_s)
  try:
    df, result = api.run_trials([scenario] * n, [0] * n, list(range(n)), seed,
                                backend=args.backend, progress=bar)
  except config.ScenarioError:
    bar.close(clear=True)
    raise
  except Exception as e:
    bar.close(clear=True)
    engine = "the auto-selected engine" if args.backend == "auto" else f"the {args.backend} engine"
    raise EngineError(f"{engine} could not run the trials") from e
  bar.close()
  paths = api.write_results(df, args.out, csv=args.csv, scenario=dataclasses.asdict(scenario),
                            seed=seed, n_trials=n, backend=result.backend,
                            wall_s=time.perf_counter() - t0, compile_s=result.compile_s)
  store.write_text(args.out / "config.json", json.dumps(dataclasses.asdict(scenario), indent=2))
  print(api.format_summary(df, scenario, backend=result.backend))
  print(f"backend {result.backend}, {n} arenas, compile {result.compile_s:.1f} s, "
        f"wall {time.perf_counter() - t0:.1f} s")
  print("wrote", *paths, args.out / "config.json")
  return 0


def _missing(package: str) -> int:
  print(f"mjx-swarm: this command needs the package {package!r}; "
        "install the project with `pip install -e .`", file=sys.stderr)
  return 2


class EngineError(RuntimeError):
  """An engine (mjx or mujoco) could not run a batch; main prints it as one line."""


class Parser(argparse.ArgumentParser):
  """argparse without abbreviations (``--n-robot`` is not taken for ``--n-robots``), whose error
  is one line naming the option, with a close match where there is one, then the short usage of
  the (sub)command instead of its full usage (which lists every scenario variable)."""

  def __init__(self, *args, **kwargs):
    kwargs.setdefault("allow_abbrev", False)
    super().__init__(*args, **kwargs)

  def suggestion(self, message: str) -> str:
    """'; did you mean X?' for an unknown option or a bad choice in ``message``, else ''."""
    m = re.search(r"unrecognized arguments?: (\S+)", message)
    if m and m.group(1).startswith("-"):
      word, options = m.group(1).split("=", 1)[0], list(self._option_string_actions)
    else:
      m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
      if not m:
        return ""
      word = m.group(1)
      options = [c.strip().strip("'") for c in m.group(2).split(",")]
    close = difflib.get_close_matches(word, options, n=1, cutoff=0.6)
    return f"; did you mean {close[0]}?" if close else ""

  def short_usage(self) -> str:
    usage = self.format_usage().strip()
    if usage.count("\n") < 2:
      return usage
    positionals = [a.metavar or a.dest for a in self._actions
                   if not a.option_strings and a.help is not argparse.SUPPRESS]
    return " ".join(["usage:", self.prog, "[options]", *map(str, positionals)])

  def error(self, message: str):
    self.exit(2, f"{self.prog}: error: {message}{self.suggestion(message)}\n"
              f"{self.short_usage()}  (`{self.prog} --help` lists every option)\n")


def _default_text(default) -> str:
  if isinstance(default, (list, tuple)):
    default = ",".join(map(str, default))
  return str(default).replace("%", "%%")


def show_defaults(parser: argparse.ArgumentParser) -> None:
  """Appends '(default: X)' to the help of each option, in ``parser`` and its subcommands, whose
  help does not give its default, and gives a subcommand without a description its help line."""
  for action in parser._actions:
    if isinstance(action, argparse._SubParsersAction):
      helps = {a.dest: a.help for a in action._choices_actions}
      for name, sub in action.choices.items():
        if sub.description is None and helps.get(name):
          sub.description = helps[name][0].upper() + helps[name][1:] + "."
        show_defaults(sub)
      continue
    if (not action.option_strings or action.help is argparse.SUPPRESS
        or action.default in (None, False, argparse.SUPPRESS) or action.default == []
        or "default" in (action.help or "").lower()):
      continue
    note = f"default: {_default_text(action.default)}"
    action.help = f"{action.help} ({note})" if action.help else note


def subcommand_parser(parser: argparse.ArgumentParser, name: str | None):
  """The parser of subcommand ``name`` (None if there is none)."""
  for action in parser._actions:
    if isinstance(action, argparse._SubParsersAction):
      return action.choices.get(name)
  return None


def build_parser() -> argparse.ArgumentParser:
  parser = Parser(
      prog="mjx-swarm", description="Occlusion-based cooperative transport by robot swarms, "
      "thousands of arenas at once (MJX / JAX).")
  parser.add_argument("--traceback", action="store_true",
                      help="on an error, show the Python traceback instead of one line")
  sub = parser.add_subparsers(dest="command", required=False)
  for name in SUBCOMMAND_MODULES:
    try:
      mod = importlib.import_module(name)
    except ModuleNotFoundError as e:
      if e.name == name:
        continue
      # A subcommand whose optional dependency is missing (say, the UI's web server on a GPU
      # node) must not take the other subcommands down with it.
      stub = sub.add_parser(name.rsplit(".", 1)[-1], help=f"unavailable: needs {e.name}")
      stub.set_defaults(func=lambda _args, missing=e.name: _missing(missing))
      continue
    mod.register(sub)
  show_defaults(parser)
  return parser


def _one_line(e: BaseException) -> str:
  text = " ".join(str(e).split()) or "(no message)"
  return f"{type(e).__name__}: {text[:300]}{'...' if len(text) > 300 else ''}"


def main(argv: list[str] | None = None) -> int:
  argv = sys.argv[1:] if argv is None else argv
  parser = build_parser()
  if not argv:
    argv = ["run"]  # the embedded default: the real 20-robot scenario
  args, extra = parser.parse_known_args(argv)
  if extra:  # report on the subcommand's parser: its options, its usage
    target = subcommand_parser(parser, args.command) or parser
    target.error(f"unrecognized argument{'s' if len(extra) > 1 else ''}: {' '.join(extra)}")
  if args.command is None:
    parser.print_help()
    return 2
  from mjx_swarm import store
  try:
    return args.func(args)
  except (config.ScenarioError, store.OutputError) as e:
    print(f"error: {e}", file=sys.stderr)
    return 2
  except KeyboardInterrupt:
    print(f"\nmjx-swarm {args.command}: interrupted", file=sys.stderr)
    return 130
  except Exception as e:
    if args.traceback:
      raise
    cause = e.__cause__ if isinstance(e, EngineError) and e.__cause__ else None
    what = f"{e}: {_one_line(cause)}" if cause else _one_line(e)
    print(f"mjx-swarm {args.command}: error: {what} (mjx-swarm --traceback {args.command} ... "
          "shows where)", file=sys.stderr)
    return 1


def entry() -> None:
  """The ``mjx-swarm`` program: ``main``, then exit. Once the command has returned, its results
  are written: a Ctrl-C (or SIGTERM) landing while the interpreter exits, inside JAX's and
  Python's exit cleanup, would only print a traceback over a correct result, so both are
  ignored from then on and the exit status is the command's."""
  import signal
  try:
    rc = main()
  except KeyboardInterrupt:  # before a command started (parsing, imports)
    print("\nmjx-swarm: interrupted", file=sys.stderr)
    rc = 130
  signal.signal(signal.SIGINT, signal.SIG_IGN)
  signal.signal(signal.SIGTERM, signal.SIG_IGN)
  sys.stdout.flush()
  sys.exit(rc)


if __name__ == "__main__":
  entry()
