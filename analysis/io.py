"""Load simulator results (trials table, provenance, trajectories) from folders or table files."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path

import pandas as pd

from mjx_swarm import columns, results

ID_COLUMNS = ("source", "point_id", "trial", "seed")
# Outcomes of a trial (never scenario parameters): every column of `mjx_swarm.columns` and the
# engine's count of control steps that lost contacts.
OUTCOME_COLUMNS = (*columns.NAMES, "contact_overflow_steps")
# How a trial ran, not what it simulated: its arenas' robot slots (parked ones included).
RUN_COLUMNS = ("n_slots",)
# The measured columns of `mjx_swarm.columns`, in the order the summaries describe them.
METRICS = (
  "time_s",
  "path_efficiency",
  "angular_error_deg",
  "net_rotation_deg",
  "path_length_m",
  *(f"share_{b}" for b in columns.BEHAVIOURS),
)
REQUIRED_COLUMNS = (
  "point_id",
  "trial",
  "seed",
  "controller",
  "object_shape",
  "status",
  "time_s",
  "path_efficiency",
  "angular_error_deg",
)
STATUSES = ("success", "timeout", "diverged")
TRAJECTORY_COLUMNS = ("point_id", "trial", "t_s", "x_m", "y_m", "theta_rad")
TABLE_NAMES = results.TABLE_NAMES
POINT_KEYS = ["source", "point_id"]


def find_table(path: str | Path) -> Path:
  """Resolve a RESULTS argument to its trials table.

  Args:
      path: a results folder (holding trials.parquet or trials.csv) or a table file.

  Returns:
      Path of the trials table, built from `path` as given (not made absolute).
  """
  return results.find_trials(path)


def read_table(path: str | Path, required: Iterable[str] = ()) -> pd.DataFrame:
  """Read a .parquet or .csv table and check that it has the required columns.

  Args:
      path: table file.
      required: column names that must be present.

  Returns:
      The table.
  """
  path = Path(path)
  readers = {".parquet": pd.read_parquet, ".csv": pd.read_csv}
  if path.suffix not in readers:
    raise ValueError(f"{path}: unsupported table format {path.suffix!r} (use .parquet or .csv)")
  table = readers[path.suffix](path)
  missing = [c for c in required if c not in table.columns]
  if missing:
    raise ValueError(f"{path}: missing required column(s): {', '.join(missing)}")
  return table


def read_provenance(table: Path) -> dict:
  """Read provenance.json beside a trials table; an empty record (file None) if it is missing.

  Args:
      table: path of the trials table.

  Returns:
      The provenance dict plus `source` (the table path) and `file` (provenance path or None).
  """
  file = table.parent / "provenance.json"
  data = json.loads(file.read_text()) if file.is_file() else {}
  return {**data, "source": str(table), "file": str(file) if file.is_file() else None}


def load_results(paths: Iterable[str | Path]) -> tuple[pd.DataFrame, list[dict]]:
  """Load and combine trials tables, adding a `source` column (the table path as given).

  Args:
      paths: results folders or trials table files.

  Returns:
      (trials, provenance): all trials in one DataFrame and one provenance dict per source.
  """
  tables = [find_table(p) for p in paths]
  if not tables:
    raise ValueError("no results given")
  if len(set(tables)) < len(tables):
    raise ValueError(f"a results table is given twice: {', '.join(map(str, tables))}")
  frames = []
  for table in tables:
    trials = read_table(table, REQUIRED_COLUMNS)
    if trials.empty:
      raise ValueError(f"{table}: no trials")
    unknown = sorted(set(trials["status"]) - set(STATUSES))
    if unknown:
      raise ValueError(f"{table}: unknown status value(s) {unknown}; expected {STATUSES}")
    frames.append(trials.assign(source=str(table)))
  return pd.concat(_with_defaults(frames), ignore_index=True), [read_provenance(t) for t in tables]


def _with_defaults(frames: list[pd.DataFrame]) -> list[pd.DataFrame]:
  """Tables written before a scenario variable existed lack its column, and their trials ran at
  its default: where another table has the column, theirs gets the default (not a missing value
  that would read as a condition of its own)."""
  try:
    from mjx_swarm import config
  except ImportError:  # the analysis package also runs without the simulator
    return frames
  present = set().union(*(f.columns for f in frames))
  added = [
    n
    for n, f in config.FIELDS.items()
    if n in present and f.default is not dataclasses.MISSING and not isinstance(f.default, tuple)
  ]
  return [
    f.assign(**{n: config.FIELDS[n].default for n in added if n not in f.columns}) for f in frames
  ]


def load_trajectories(paths: Iterable[str | Path]) -> pd.DataFrame | None:
  """Load trajectories.parquet found beside each trials table, with the same `source` column.

  Args:
      paths: results folders or trials table files, as given to `load_results`.

  Returns:
      Object poses of all sources that have trajectories, or None if none has.
  """
  frames = []
  for table in map(find_table, paths):
    file = table.parent / "trajectories.parquet"
    if file.is_file():
      frames.append(read_table(file, TRAJECTORY_COLUMNS).assign(source=str(table)))
  return pd.concat(frames, ignore_index=True) if frames else None


def parameter_columns(trials: pd.DataFrame) -> list[str]:
  """Columns that are scenario parameters: neither an id, an outcome nor a metric.

  Args:
      trials: trials table.

  Returns:
      Parameter column names in table order.
  """
  not_parameters = set(ID_COLUMNS + OUTCOME_COLUMNS + RUN_COLUMNS + METRICS)
  return [c for c in trials.columns if c not in not_parameters]


def point_parameters(trials: pd.DataFrame) -> pd.DataFrame:
  """Parameters of each sweep point: those columns that are constant within every point.

  Args:
      trials: trials table with `source` and `point_id`.

  Returns:
      One row per (source, point_id), sorted, with the constant parameter columns.
  """
  groups = trials.groupby(POINT_KEYS, sort=True, dropna=False)
  constant = [c for c in parameter_columns(trials) if groups[c].nunique(dropna=False).max() <= 1]
  return groups[constant].first().reset_index()


def _condition_value(trials: pd.DataFrame, name: str, text: str):
  """`text` read as a value of the parameter column `name` (bool, number or string)."""
  column = trials[name]
  if pd.api.types.is_bool_dtype(column):
    words = {"true": True, "1": True, "false": False, "0": False}
    if text.lower() not in words:
      raise ValueError(f"--where {name}={text}: {name} is true or false")
    return words[text.lower()]
  if pd.api.types.is_numeric_dtype(column):
    try:
      value = float(text)
    except ValueError:
      raise ValueError(f"--where {name}={text}: {name} is a number") from None
    if not math.isfinite(value):
      raise ValueError(f"--where {name}={text}: {name} is a finite number")
    return value
  return text


def select(trials: pd.DataFrame, where: Sequence[str]) -> pd.DataFrame:
  """The trials whose scenario parameters equal every `NAME=VALUE` of `where`.

  A study that runs several conditions per (controller, shape) cell (a top speed at two
  levels, say) reports one condition at a time this way: the per-shape and Table I tables pool
  every point of a cell. A number matches to a relative 1e-9, so `0.0645` and `6.45e-2` select
  the same trials.

  Args:
      trials: trials table (`load_results`).
      where: conditions "NAME=VALUE"; NAME is a parameter column (`parameter_columns`).

  Returns:
      The matching rows (index kept).

  Raises:
      ValueError: naming the condition, when it is malformed, names no parameter column, or
        matches no trial (with the values the column holds).
  """
  names = parameter_columns(trials)
  keep = pd.Series(True, index=trials.index)
  for condition in where:
    name, sep, text = condition.partition("=")
    name, text = name.strip(), text.strip()
    if not sep or not name or not text:
      raise ValueError(f"--where {condition!r}: expected NAME=VALUE, e.g. n_robots=20")
    if name not in names:
      raise ValueError(
        f"--where {condition}: {name!r} is not a scenario parameter of these trials; "
        f"one of: {', '.join(sorted(names))}"
      )
    value = _condition_value(trials, name, text)
    column = trials[name]
    if isinstance(value, float):
      match = (column - value).abs() <= 1e-9 * max(abs(value), 1e-300)
    else:
      match = column == value
    if not (keep & match).any():
      present = ", ".join(str(v) for v in sorted(column[keep].dropna().unique().tolist()))
      raise ValueError(f"--where {condition}: no trial has it; {name} takes {present}")
    keep &= match
  return trials[keep]
