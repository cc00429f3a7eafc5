"""Rebuild every committed study's tables, figures and reports from its trials, in one command.

`python -m analysis.rebuild [STUDY...] [--check] [--list]` reads each study's
`analysis/results/STUDY/README.md` and runs the commands its ```bash blocks give for its figures
(`mjx-swarm figures ...`) and engine comparisons (`python -m analysis.engines ...`), in the order
they stand, from the repository root. A README is the recipe of its folder, so what it tells a
reader to run is what runs here. A command whose inputs are not committed (a `runs/` folder of a
study that committed only its summary) is listed as skipped, with the reason.

`--check` writes every output into a temporary folder instead, then compares each CSV table the
study has committed with its rebuilt twin (the same columns and rows; numbers to a relative
1e-9): a table that differs fails the check (exit 1). A committed table that no command
rebuilds (the output of a simulation, as a crowd study's `crowd.csv`), a rebuilt one that the
study has not committed (a table added to `figures` since), and a `report.md` whose text
differs are listed but do not fail it: wording and sections grow with the code, the numbers
must not move.
"""

from __future__ import annotations

import argparse
import dataclasses
import glob
import re
import shlex
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path("analysis") / "results"
PROGRAMS = {  # the README's spelling -> the module it runs
  ("mjx-swarm", "figures"): "analysis",
  ("python", "-m", "analysis.engines"): "analysis.engines",
}
VALUE_FLAGS = ("--where", "--n-boot", "--seed", "--vector")  # flags with one literal value
RTOL = 1e-9


@dataclasses.dataclass(frozen=True)
class Command:
  """One command of a study's README: its module, arguments (as written) and --out folder."""

  study: str
  module: str
  args: tuple[str, ...]
  out: str

  def inputs(self) -> list[str]:
    """The paths it reads: positional results and --ref/--other/--notes values (as written)."""
    paths, i = [], 0
    while i < len(self.args):
      a = self.args[i]
      if a in VALUE_FLAGS or a in ("--out", "-o"):
        i += 2  # the flag and its value
        continue
      if not a.startswith("-"):
        paths.append(a)
      i += 1
    return paths

  def text(self) -> str:
    name = "mjx-swarm figures" if self.module == "analysis" else f"python -m {self.module}"
    return " ".join([name, *self.args])


def commands(root: Path = ROOT, studies: Sequence[str] = ()) -> list[Command]:
  """The figures and engines commands of every study README under root/analysis/results (or of
  `studies` only), in folder then README order.

  Raises:
      ValueError: a named study has no README, or a command has no --out.
  """
  base = root / RESULTS
  names = list(studies) or sorted(p.parent.name for p in base.glob("*/README.md"))
  found = []
  for name in names:
    readme = base / name / "README.md"
    if not readme.is_file():
      known = ", ".join(sorted(p.parent.name for p in base.glob("*/README.md")))
      raise ValueError(f"study {name!r}: no {readme}; studies are: {known}")
    text = readme.read_text(encoding="utf-8")
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
      for line in block.replace("\\\n", " ").splitlines():
        words = shlex.split(line, comments=True)
        for spelling, module in PROGRAMS.items():
          if tuple(words[: len(spelling)]) == spelling:
            args = tuple(words[len(spelling) :])
            out = _value(args, ("--out", "-o"))
            if out is None:
              raise ValueError(f"{readme}: {line.strip()!r} has no --out")
            found.append(Command(name, module, args, out))
  return found


def _value(args: Sequence[str], flags: Sequence[str]) -> str | None:
  for i, a in enumerate(args[:-1]):
    if a in flags:
      return args[i + 1]
  return None


def _expand(args: Sequence[str], root: Path) -> list[str]:
  """Arguments with each glob expanded under root (sorted); one that matches nothing stays as
  written, as in a shell (`missing_inputs` reports it)."""
  out = []
  for a in args:
    hits = sorted(glob.glob(a, root_dir=root)) if any(c in a for c in "*?[") else []
    out += hits or [a]
  return out


def missing_inputs(cmd: Command, root: Path = ROOT) -> list[str]:
  """The inputs of cmd that are not under root (uncommitted runs/ folders, say)."""
  return [p for p in cmd.inputs() if not glob.glob(p, root_dir=root)]


def run(cmd: Command, root: Path, out: str | None = None) -> subprocess.CompletedProcess:
  """Runs cmd from root (its --out replaced by `out` if given); output captured."""
  args = _expand(cmd.args, root)
  if out is not None:
    i = next(i for i, a in enumerate(args) if a in ("--out", "-o"))
    args[i + 1] = out
  return subprocess.run(
    [sys.executable, "-m", cmd.module, *args], cwd=root, capture_output=True, text=True
  )


def compare_tables(committed: Path, rebuilt: Path) -> list[str]:
  """How the committed CSV tables of an output folder differ from their rebuilt twins: in
  columns, rows or values (numbers to `RTOL`); empty when every one is rebuilt as it is. The
  tables compared are those the rebuild writes, at the folder's top level and in its
  subfolders (a study folder also holds other commands' outputs and its trials in data/)."""
  folders = [Path(".")] + [d.relative_to(rebuilt) for d in rebuilt.rglob("*") if d.is_dir()]
  problems = []
  for folder in folders:
    for path in sorted((committed / folder).glob("*.csv")):
      rel = path.relative_to(committed)
      twin = rebuilt / rel
      if not twin.is_file():
        continue  # not this command's (another program's output, as a crowd study's): a note
      a, b = pd.read_csv(path), pd.read_csv(twin)
      if list(a.columns) != list(b.columns):
        problems.append(f"{rel}: columns {list(a.columns)} became {list(b.columns)}")
      elif a.shape != b.shape:
        problems.append(f"{rel}: {a.shape[0]} rows became {b.shape[0]}")
      else:
        bad = [c for c in a.columns if not _same(a[c], b[c])]
        if bad:
          problems.append(f"{rel}: values differ in {', '.join(bad)}")
  return problems


def check_notes(committed: Path, rebuilt: Path) -> list[str]:
  """What a check lists without failing: committed top-level tables no command rebuilt, rebuilt
  tables not committed, and a report.md whose text differs."""
  notes = []
  for what, files in (
    ("not rebuilt here", _only_in(committed, rebuilt, "*.csv")),
    ("not committed", _only_in(rebuilt, committed, "**/*.csv")),
  ):
    if files:
      notes.append(f": {what}: {', '.join(files)}")
  reports = [d / "report.md" for d in (committed, rebuilt)]
  if all(r.is_file() for r in reports):
    if len({r.read_text(encoding="utf-8") for r in reports}) > 1:
      notes.append("/report.md: its text differs")
  return notes


def _only_in(a: Path, b: Path, pattern: str) -> list[str]:
  """The files under a matching pattern that b does not have, as paths relative to a."""
  return sorted(
    str(f.relative_to(a)) for f in a.glob(pattern) if not (b / f.relative_to(a)).is_file()
  )


def _same(a: pd.Series, b: pd.Series) -> bool:
  if pd.api.types.is_numeric_dtype(a) and pd.api.types.is_numeric_dtype(b):
    return bool(
      np.allclose(a.to_numpy(float), b.to_numpy(float), rtol=RTOL, atol=0, equal_nan=True)
    )
  return a.astype(str).equals(b.astype(str))


def main(argv: list[str] | None = None) -> int:
  parser = argparse.ArgumentParser(
    prog="python -m analysis.rebuild", description=__doc__.split("\n\n")[0], allow_abbrev=False
  )
  parser.add_argument("studies", nargs="*", metavar="STUDY", help="folders under analysis/results")
  parser.add_argument(
    "--check",
    action="store_true",
    help="rebuild into a temporary folder and compare every committed CSV table with its twin",
  )
  parser.add_argument("--list", action="store_true", help="print the commands, run nothing")
  parser.add_argument("--root", type=Path, default=ROOT, help=argparse.SUPPRESS)  # for tests
  args = parser.parse_args(argv)
  root = args.root.resolve()
  try:
    cmds = commands(root, args.studies)
  except ValueError as e:
    print(f"python -m analysis.rebuild: {e}", file=sys.stderr)
    return 2
  failed, notes, skipped = [], [], 0
  with tempfile.TemporaryDirectory(prefix="mjx-swarm-rebuild-") as tmp:
    for cmd in cmds:
      lost = missing_inputs(cmd, root)
      if lost:
        print(f"skip  {cmd.study}: {cmd.text()}  (not committed: {', '.join(lost)})")
        skipped += 1
        continue
      print(f"{'list' if args.list else 'run '}  {cmd.study}: {cmd.text()}", flush=True)
      if args.list:
        continue
      out = str(Path(tmp) / cmd.out) if args.check else None
      done = run(cmd, root, out)
      if done.returncode != 0:
        failed.append(f"{cmd.study}: {cmd.text()} exited {done.returncode}: {done.stderr[-500:]}")
        continue
      if args.check:
        committed, rebuilt = root / cmd.out, Path(out)
        failed += [f"{cmd.study}: {cmd.out}/{p}" for p in compare_tables(committed, rebuilt)]
        notes += [f"{cmd.study}: {cmd.out}{n}" for n in check_notes(committed, rebuilt)]
  for n in notes:
    print(f"note  {n}")
  for f in failed:
    print(f"FAIL  {f}", file=sys.stderr)
  if not args.list:
    verb = "checked" if args.check else "rebuilt"
    ran = len(cmds) - skipped
    folders = len({c.study for c in cmds})
    print(
      f"{verb} {ran} command(s) of {folders} study folder(s), {skipped} skipped; "
      f"{len(failed)} failed, {len(notes)} note(s)"
    )
  return 1 if failed else 0


if __name__ == "__main__":
  raise SystemExit(main())
