"""The ``mjx-swarm`` command line: run, sweep, replay, render, ui, bench and figures.

Each subcommand lives in its own module, which defines ``register(subparsers)``; the parser of
a subcommand sets ``func(args) -> int``. Scenario variables become options generated from
``config.describe()``, so every variable can be set from the command line.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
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
    import tomllib
    try:
      values.update(tomllib.loads(args.scenario.read_text()))
    except tomllib.TOMLDecodeError as e:
      raise config.ScenarioError(f"{args.scenario}: not valid TOML: {e}") from e
  for f in dataclasses.fields(config.Scenario):
    v = getattr(args, f.name, None)
    if v is not None:
      values[f.name] = v
  return config.make(**values)


def tqdm_progress(total: int, desc: str):
  from tqdm import tqdm
  bar = tqdm(total=total, desc=desc, unit="trial", dynamic_ncols=True)

  def update(done: int, _n: int):
    bar.update(done - bar.n)
    if done >= total:
      bar.close()
  return update


def register(sub) -> None:
  p = sub.add_parser("run", help="run trials of one scenario and print a summary",
                     description="Runs --arenas trials of one scenario as one batch, prints "
                     "successes and mean/sd/median of each metric, and writes DIR/trials.parquet "
                     "with DIR/provenance.json.")
  add_scenario_options(p)
  p.add_argument("--arenas", type=int, default=None,
                 help="number of trials, run as one batch (default: sized to the device)")
  p.add_argument("--seed", type=int, default=0, help="seed of the run")
  p.add_argument("--backend", choices=config.BACKENDS, default="auto",
                 help="mjx (GPU path), mujoco (CPU engine, fast on a CPU), auto")
  p.add_argument("--out", type=Path, default=Path("runs/run"), help="output folder")
  p.add_argument("--csv", action="store_true", help="write trials.csv instead of parquet")
  p.set_defaults(func=cmd_run)
  # `figures` is the analysis package's command (pandas + matplotlib, no jax), mounted here.
  try:
    from analysis import cli as analysis_cli
  except ModuleNotFoundError:
    return
  f = sub.add_parser("figures", help="rebuild every figure, table and the report from results")
  analysis_cli.add_arguments(f)
  f.set_defaults(func=lambda a: analysis_cli.run(a))


def cmd_run(args) -> int:
  from mjx_swarm import api
  scenario = scenario_from_args(args)
  n = args.arenas if args.arenas is not None else api.default_arenas(args.backend)
  if n < 1:
    raise config.ScenarioError(f"--arenas: must be at least 1, got {n}")
  t0 = time.perf_counter()
  df, result = api.run_trials([scenario] * n, [0] * n, list(range(n)), args.seed,
                              backend=args.backend, progress=tqdm_progress(n, "trials"))
  paths = api.write_results(df, args.out, csv=args.csv, scenario=dataclasses.asdict(scenario),
                            seed=args.seed, n_trials=n, backend=result.backend,
                            wall_s=time.perf_counter() - t0, compile_s=result.compile_s)
  (args.out / "config.json").write_text(json.dumps(dataclasses.asdict(scenario), indent=2))
  print(api.format_summary(df))
  print(f"backend {result.backend}, {n} arenas, compile {result.compile_s:.1f} s, "
        f"wall {time.perf_counter() - t0:.1f} s")
  print("wrote", *paths, args.out / "config.json")
  return 0


def _missing(package: str) -> int:
  print(f"mjx-swarm: this command needs the package {package!r}; "
        "install the project with `pip install -e .`", file=sys.stderr)
  return 2


def build_parser() -> argparse.ArgumentParser:
  parser = argparse.ArgumentParser(
      prog="mjx-swarm", description="Occlusion-based cooperative transport by robot swarms, "
      "thousands of arenas at once (MJX / JAX).")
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
  return parser


def main(argv: list[str] | None = None) -> int:
  argv = sys.argv[1:] if argv is None else argv
  parser = build_parser()
  if not argv:
    argv = ["run"]  # the embedded default: the real 20-robot scenario
  args = parser.parse_args(argv)
  try:
    return args.func(args)
  except config.ScenarioError as e:
    print(f"error: {e}", file=sys.stderr)
    return 2


if __name__ == "__main__":
  sys.exit(main())
