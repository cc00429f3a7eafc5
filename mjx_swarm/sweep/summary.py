"""Terminal summaries of a sweep's results: values to 6 significant digits, one line per point."""

from __future__ import annotations

import numpy as np
import pandas as pd

from mjx_swarm.sweep.spec import Sweep


def format_value(v) -> str:
  """A sweep variable or metric for the terminal: floats to 6 significant digits (0.8544 for
  0.8544003745317531), lists of points likewise; the trials table keeps every digit."""
  if isinstance(v, (bool, np.bool_)):
    return str(bool(v))
  if isinstance(v, (float, np.floating)):
    return f"{float(v):.6g}"
  if isinstance(v, (list, tuple)):
    return "[" + ", ".join(format_value(x) for x in v) + "]"
  return str(v)


def _mean_sd(x: pd.Series, digits: int) -> str:
  if not len(x):
    return "-"
  sd = f" ± {x.std(ddof=1):.{digits}f}" if len(x) > 1 else ""
  return f"{x.mean():.{digits}f}{sd}"


def per_point_summary(sweep: Sweep, df: pd.DataFrame) -> str:
  """One line per point (never pooled over points): successes, timeouts, diverged trials, and
  mean ± sd over its successful trials of time, path efficiency and angular error."""
  lines = [
    f"{'point':>5}  {'success':>9}  {'timeout':>7}  {'diverged':>8}  {'time_s':>13}  "
    f"{'path_efficiency':>15}  {'angular_error_deg':>17}  varied",
  ]
  for pid, g in df.groupby("point_id"):
    ok = g[g["status"] == "success"]
    values = sweep.points[int(pid)].values
    varied = ", ".join(f"{k}={format_value(v)}" for k, v in values.items()) or "base"
    lines.append(
      f"{pid:>5}  {len(ok):>4}/{len(g):<4}  {(g['status'] == 'timeout').sum():>7}  "
      f"{(g['status'] == 'diverged').sum():>8}  {_mean_sd(ok['time_s'], 1):>13}  "
      f"{_mean_sd(ok['path_efficiency'], 3):>15}  "
      f"{_mean_sd(ok['angular_error_deg'], 1):>17}  {varied}"
    )
  lines.append("means ± sd over each point's successful trials; diverged trials are excluded")
  return "\n".join(lines)
