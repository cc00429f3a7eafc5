"""The Table I means on one engine against another, trial by trial.

`python -m analysis.engines --ref REF... --other OTHER... --out DIR` reads two results sets of
the same sweep (e.g. the committed C-engine trials of sweeps/table1.toml and a rerun with
`--backend mjx-warp`), each from one or more folders, keeps the trials that match every
`--where NAME=VALUE` (e.g. controller=chen2015, to take one controller's cells from a folder
that holds both), and writes `engine_comparison.csv`: for each controller, shape and Table I
metric, the mean on each engine over the seeds that ran on both (common random numbers: the
same start and random draws), the relative change with its 95% CI (the ratio estimator of
`fidelity._paired_cell`), and whether the CI excludes 0. A mean that moves is then a measured
difference to explain, not one to hide.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from analysis import fidelity, io, stats


def engine_comparison(ref: pd.DataFrame, other: pd.DataFrame) -> pd.DataFrame:
  """One row per (controller, shape, metric): `ref`'s mean, `other`'s, over the paired seeds.

  Args:
      ref, other: trials tables with `backend`, `seed`, `status` and the Table I metrics.

  Returns:
      Columns controller, shape, metric, ref_backend, backend, ref_mean, mean, n, rel_change,
      rel_ci_low, rel_ci_high, moved (the 95% CI excludes 0).
  """
  keys = stats.CONDITION_KEYS
  for name, side in (("ref", ref), ("other", other)):
    twice = side[side.duplicated([*keys, "seed"], keep=False)]
    if not twice.empty:
      cell = twice.iloc[0]
      raise ValueError(
        f"{name}: seed {cell['seed']} appears {int((twice['seed'] == cell['seed']).sum())} "
        f"times in the cell controller={cell[keys[0]]}, {keys[1]}={cell[keys[1]]}: each trial "
        "is paired by its seed, so give each cell's trials once (--where selects a subset)"
      )
  rows = []
  for (controller, shape), cell in ref.groupby(keys, sort=True):
    twin = other[(other[keys[0]] == controller) & (other[keys[1]] == shape)]
    if twin.empty:
      continue
    for metric in stats.TABLE1_METRICS:
      m0, m1, n, rel, se = fidelity._paired_cell(cell, twin, metric)
      low, high = rel - stats.Z95 * se, rel + stats.Z95 * se
      rows.append(
        {
          "controller": controller,
          "shape": shape,
          "metric": metric,
          "ref_backend": ",".join(sorted(set(cell["backend"]))),
          "backend": ",".join(sorted(set(twin["backend"]))),
          "ref_mean": m0,
          "mean": m1,
          "n": n,
          "rel_change": rel,
          "rel_ci_low": low,
          "rel_ci_high": high,
          "moved": bool(low > 0 or high < 0),
        }
      )
  return stats.sort_shapes(pd.DataFrame(rows), ["controller", "shape"])


def main(argv: list[str] | None = None) -> int:
  parser = argparse.ArgumentParser(
    prog="python -m analysis.engines", description=__doc__.split("\n\n")[0], allow_abbrev=False
  )
  parser.add_argument(
    "--ref", type=Path, nargs="+", required=True, help="results of the reference engine"
  )
  parser.add_argument(
    "--other", type=Path, nargs="+", required=True, help="the same sweep on another engine"
  )
  parser.add_argument(
    "--where",
    action="append",
    default=[],
    metavar="NAME=VALUE",
    help="compare only the trials (of both sides) whose parameter NAME equals VALUE; repeat to "
    "AND several",
  )
  parser.add_argument("--out", type=Path, required=True, help="folder for engine_comparison.csv")
  args = parser.parse_args(argv)
  try:
    ref, _ = io.load_results(args.ref)
    other, _ = io.load_results(args.other)
    if args.where:
      ref, other = io.select(ref, args.where), io.select(other, args.where)
    table = engine_comparison(ref, other)
  except ValueError as err:
    parser.error(str(err))
  args.out.mkdir(parents=True, exist_ok=True)
  table.to_csv(args.out / "engine_comparison.csv", index=False)
  with pd.option_context("display.width", 160, "display.max_columns", 20):
    print(table.to_string(index=False))
  return 0


if __name__ == "__main__":
  sys.exit(main())
