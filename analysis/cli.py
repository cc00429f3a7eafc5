"""Command line: `python -m analysis RESULTS... --out DIR` (mounted as `mjx-swarm figures`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from analysis import io, stats
from mjx_swarm import store

PROG = "mjx-swarm figures"


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
  """Add the figures arguments to a parser (or to a subcommand parser of the simulator's CLI).

  Args:
      parser: parser to extend; pass the parsed namespace to `run`.

  Returns:
      The same parser.
  """
  parser.add_argument(
    "results",
    nargs="+",
    metavar="RESULTS",
    help="results folder(s) or trials table file(s) (.parquet or .csv)",
  )
  parser.add_argument(
    "--out",
    "-o",
    type=Path,
    default=None,
    help="output folder (default: figures/ in the first RESULTS folder)",
  )
  parser.add_argument(
    "--n-boot",
    type=int,
    default=stats.N_BOOT,
    help="bootstrap resamples for the 95%% CIs (default: %(default)s)",
  )
  parser.add_argument(
    "--seed",
    type=int,
    default=stats.SEED,
    help="numpy seed of the bootstrap (default: %(default)s)",
  )
  parser.add_argument(
    "--notes",
    type=Path,
    default=None,
    help="markdown file with the written analysis, included in report.md as 'Analysis'",
  )
  parser.add_argument(
    "--force",
    action="store_true",
    help="write into --out although it holds another kind of result",
  )
  parser.add_argument(
    "--where",
    action="append",
    default=[],
    metavar="NAME=VALUE",
    help="report only the trials whose scenario parameter NAME equals VALUE (repeat to AND "
    "several): one condition of a study that runs several per shape, e.g. "
    "--where robot_max_speed_m_s=0.0645",
  )
  parser.add_argument(
    "--vector",
    choices=("pdf", "svg"),
    default="pdf",
    help="vector format written beside each PNG (default: %(default)s)",
  )
  return parser


def run(args: argparse.Namespace) -> int:
  """Build the report from parsed arguments and print the written files.

  Args:
      args: namespace from a parser set up by `add_arguments`.

  Returns:
      Exit status: 0 on success, 2 on bad input (the reason goes to stderr).
  """
  first = Path(args.results[0])
  out = args.out or (first if first.is_dir() else first.parent) / "figures"
  from analysis import report  # here, so that mounting the parser does not load matplotlib

  missing = [str(r) for r in args.results if not Path(r).exists()]
  if missing:  # before the output folder is created
    print(f"{PROG}: error: no such results: {', '.join(missing)}", file=sys.stderr)
    return 2
  where = getattr(args, "where", ())
  force = getattr(args, "force", False)
  try:
    # Refuse a folder that holds other results first; then load and select before the output
    # folder is claimed, so that bad results or a --where that matches nothing leave no folder.
    store.check_owner(store.check_writable(out), "figures", None, force)
    trials, provenance = io.load_results(args.results)
    if where:
      trials = io.select(trials, where)
    with store.open_folder(
      out, "figures", force=force, command=getattr(args, "marker_command", None)
    ):
      written = report.write_report(
        trials,
        provenance,
        out,
        io.load_trajectories(args.results),
        args.n_boot,
        args.seed,
        args.vector,
        getattr(args, "notes", None),
        where,
      )
  except (FileNotFoundError, ValueError) as error:  # store.OutputError is a ValueError
    print(f"{PROG}: error: {error}", file=sys.stderr)
    return 2
  print(f"wrote {len(written)} files:")
  for path in written:
    print(f"  {path}")
  return 0


def main(argv: list[str] | None = None) -> int:
  """Parse `argv` (default: sys.argv[1:]) and build the report.

  Args:
      argv: command line arguments without the program name.

  Returns:
      Exit status.
  """
  parser = argparse.ArgumentParser(
    prog=PROG,
    description="Tables, figures and report.md from mjx_swarm results.",
    allow_abbrev=False,  # --n-boo is an error, not --n-boot
  )
  args = add_arguments(parser).parse_args(argv)
  # the marker of --out names this command (sys.argv lacks the module run by python -m)
  args.marker_command = " ".join(["python -m analysis", *(sys.argv[1:] if argv is None else argv)])
  return run(args)
