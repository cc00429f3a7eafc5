"""The sweep file: its keys, validation, the resolved ``Sweep`` and its ``Point``s, and the hashes
that say what a result depends on (the format is in the ``mjx_swarm.sweep`` docstring)."""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mjx_swarm import config

TOP_KEYS = (
  "name",
  "description",
  "seed",
  "trials",
  "backend",
  "trajectory_trials",
  "trajectory_every_s",
  "base",
  "axes",
  "points",
)
DEFAULT_TRAJECTORY_TRIALS = 3
DEFAULT_TRAJECTORY_EVERY_S = 1.0


class SweepError(config.ScenarioError):
  """A sweep file or sweep command is malformed; the message names the field."""


@dataclasses.dataclass(frozen=True)
class Point:
  """One sweep point: its id, the variables the file sets for it, and its scenario."""

  point_id: int
  values: dict  # variables set by base, the point entry and the grid, as in the file
  scenario: config.Scenario


@dataclasses.dataclass(frozen=True)
class Sweep:
  """A resolved, validated sweep."""

  name: str
  seed: int
  trials: int
  backend: str
  base: dict
  axes: dict
  point_entries: tuple
  trajectory_trials: int
  trajectory_every_s: float
  points: tuple[Point, ...]
  source: str = ""
  description: str = ""

  @property
  def n_slots(self) -> int:
    """Robot slots shared by every arena on the MJX engines: the sweep's largest robot count."""
    return max(1, max(p.scenario.n_robots for p in self.points))

  def slots(self, point_id: int, backend: str) -> int:
    """Robot slots of a point's arenas on ``backend`` (a resolved engine name): ``n_slots`` on
    the MJX engines, the point's own robot count on the C engine (``rollout.arena_slots``)."""
    from mjx_swarm import rollout

    return rollout.arena_slots(backend, self.points[point_id].scenario.n_robots, self.n_slots)

  def slot_counts(self, backend: str) -> int | list[int]:
    """The arenas' robot slots: one count if every point has the same, else one per point."""
    counts = [self.slots(p.point_id, backend) for p in self.points]
    return counts[0] if len(set(counts)) == 1 else counts

  def resolved(self, backend: str | None = None) -> dict:
    """Everything that determines the results, as JSON-able data."""
    return dict(
      name=self.name,
      seed=self.seed,
      trials=self.trials,
      backend=self.backend if backend is None else backend,
      n_slots=self.slot_counts(self.backend if backend is None else backend),
      trajectory_trials=self.trajectory_trials,
      trajectory_every_s=self.trajectory_every_s,
      base=_jsonable(self.base),
      axes=_jsonable(self.axes),
      points_spec=_jsonable(list(self.point_entries)),
      points=[
        dict(
          point_id=p.point_id,
          values=_jsonable(p.values),
          scenario=_jsonable(p.scenario.hashed()),
        )
        for p in self.points
      ],
    )

  def fingerprint(self, backend: str | None = None) -> str:
    return _hash(self.resolved(backend))

  def with_trials(self, trials: int) -> Sweep:
    _checked(config.check_count, "--trials", trials)
    _check_size(len(self.points), trials)
    return dataclasses.replace(self, trials=int(trials))

  def point(self, point_id: int) -> Point:
    if not (isinstance(point_id, int) and 0 <= point_id < len(self.points)):
      raise SweepError(
        f"--point: {point_id!r} is not a point of sweep {self.name!r}; allowed: "
        f"0..{len(self.points) - 1}"
      )
    return self.points[point_id]


def _jsonable(x):
  if isinstance(x, dict):
    return {str(k): _jsonable(v) for k, v in x.items()}
  if isinstance(x, (list, tuple)):
    return [_jsonable(v) for v in x]
  if isinstance(x, (np.integer, np.floating, np.bool_)):
    return x.item()
  return x


def _hash(data) -> str:
  return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


# --- loading and validation ----------------------------------------------------------------


def _check_int(where: str, v, lo: int) -> int:
  if isinstance(v, bool) or not isinstance(v, int):
    raise SweepError(f"{where}: expected an integer >= {lo}, got {v!r}")
  if v < lo:
    raise SweepError(f"{where}: must be at least {lo}, got {v}")
  return v


def _checked(check, where: str, value):
  """``check(where, value)`` (a ``config`` check), its error raised as a ``SweepError``."""
  try:
    return check(where, value)
  except SweepError:
    raise
  except config.ScenarioError as e:
    raise SweepError(str(e)) from None


def _check_size(n_points: int, trials: int) -> None:
  """Points x trials rows must fit host memory (checked before the points are built)."""
  each = config.TRIAL_HOST_BYTES
  limit = config.max_count(each)
  if n_points * trials > limit:
    raise SweepError(
      f"trials: {n_points} point(s) x {trials} trials = {n_points * trials} rows need about "
      f"{config._bytes(n_points * trials * each)} of host memory ({config._bytes(each)} "
      f"each); at most {limit} rows fit in half the available memory"
    )


def _check_variable(where: str, name: str, value):
  """Type checks what config.make does not (strings, vertices); returns the value to use."""
  if name not in config.FIELDS:
    raise SweepError(
      f"{where}: unknown scenario variable {name!r}; allowed: {sorted(config.FIELDS)}"
    )
  if isinstance(value, dict):
    raise SweepError(f"{where}.{name}: expected a value, got a table")
  t = config.type_of(name)
  if t == "str" and not isinstance(value, str):
    choices = config.FIELDS[name].metadata["choices"]
    raise SweepError(f"{where}.{name}: expected a string, one of {list(choices)}, got {value!r}")
  if name == "object_vertices":
    ok = isinstance(value, (list, tuple)) and all(
      isinstance(v, (list, tuple))
      and len(v) == 2
      and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)
      for v in value
    )
    if not ok:
      raise SweepError(f"{where}.{name}: expected a list of [x, y] number pairs, got {value!r}")
    return tuple(tuple(float(c) for c in v) for v in value)
  if name in config.POINT_LIST_FIELDS + config.POLYGON_LIST_FIELDS:
    return _check_geometry(where, name, value)
  if isinstance(value, (list, tuple)):
    raise SweepError(
      f"{where}.{name}: expected a single {t}, got the list {value!r} "
      "(lists of values belong in [axes])"
    )
  return value


def _check_geometry(where: str, name: str, value):
  """goal_waypoints: [[x, y], ...]; obstacles: [[[x, y], ...], ...] (as TOML arrays)."""

  def points(v):
    return isinstance(v, (list, tuple)) and all(
      isinstance(q, (list, tuple))
      and len(q) == 2
      and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in q)
      for q in v
    )

  if name in config.POLYGON_LIST_FIELDS:
    if not (isinstance(value, (list, tuple)) and all(points(v) for v in value)):
      raise SweepError(f"{where}.{name}: expected a list of polygons [[x, y], ...], got {value!r}")
    return tuple(tuple(tuple(float(c) for c in q) for q in v) for v in value)
  if not points(value):
    raise SweepError(f"{where}.{name}: expected a list of [x, y] number pairs, got {value!r}")
  return tuple(tuple(float(c) for c in q) for q in value)


def _variables(where: str, table) -> dict:
  if not isinstance(table, dict):
    raise SweepError(f"{where}: expected a table of scenario variables, got {table!r}")
  return {k: _check_variable(where, k, v) for k, v in table.items()}


def _describe(values: dict) -> str:
  return ", ".join(f"{k}={v!r}" for k, v in values.items()) or "base"


def parse(data: dict, *, name: str = "sweep", source: str = "") -> Sweep:
  """Builds and validates a sweep from parsed TOML (the format: ``mjx_swarm.sweep``)."""
  if not isinstance(data, dict):
    raise SweepError("the sweep file must be a TOML document of keys and tables")
  unknown = sorted(set(data) - set(TOP_KEYS))
  if unknown:
    raise SweepError(
      f"unknown key(s) {unknown} in the sweep file; allowed: {list(TOP_KEYS)} "
      "(scenario variables go in [base], [axes] or [[points]])"
    )
  name = data.get("name", name)
  if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.\-]+", name):
    raise SweepError(
      f"name: expected a non-empty name of letters, digits, '_', '-' or '.', got {name!r}"
    )
  description = data.get("description", "")
  if not isinstance(description, str):
    raise SweepError(f"description: expected a string, got {description!r}")
  for key in ("seed", "trials"):
    if key not in data:
      raise SweepError(
        f"{key}: missing; a sweep file needs an integer {key} "
        f"(e.g. {key} = {0 if key == 'seed' else 100})"
      )
  seed = _checked(config.check_seed, "seed", data["seed"])
  trials = _checked(config.check_count, "trials", data["trials"])
  backend = data.get("backend", "auto")
  if backend not in config.BACKENDS:
    raise SweepError(f"backend: {backend!r} is not one of {list(config.BACKENDS)}")
  traj_trials = _check_int(
    "trajectory_trials", data.get("trajectory_trials", DEFAULT_TRAJECTORY_TRIALS), 0
  )
  every = data.get("trajectory_every_s", DEFAULT_TRAJECTORY_EVERY_S)
  if (
    isinstance(every, bool)
    or not isinstance(every, (int, float))
    or not (math.isfinite(every) and every > 0)
  ):
    raise SweepError(f"trajectory_every_s: expected a number of seconds > 0, got {every!r}")
  base = _variables("base", data.get("base", {}))
  axes_in = data.get("axes", {})
  if not isinstance(axes_in, dict):
    raise SweepError(f"axes: expected a table of variable = [values], got {axes_in!r}")
  axes = {}
  for k, vals in axes_in.items():
    if not isinstance(vals, list):
      raise SweepError(f"axes.{k}: expected a list of values, got {vals!r}")
    if not vals:
      raise SweepError(f"axes.{k}: an axis needs at least one value, got []")
    axes[k] = [_check_variable("axes", k, v) for v in vals]
  entries = data.get("points", [])
  if isinstance(entries, dict):
    entries = [entries]
  if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
    raise SweepError("points: expected an array of tables ([[points]] entries)")
  point_entries = []
  for i, e in enumerate(entries):
    if not e:
      raise SweepError(f"points[{i}]: an empty point; give it at least one variable")
    vals = _variables(f"points[{i}]", e)
    both = sorted(set(vals) & set(axes))
    if both:
      raise SweepError(
        f"points[{i}].{both[0]}: is also an axis; a variable is either an axis "
        "or set per point, not both"
      )
    point_entries.append(vals)
  _check_size(max(1, len(point_entries)) * math.prod(len(v) for v in axes.values()), trials)
  grid = [dict(zip(axes, combo, strict=True)) for combo in itertools.product(*axes.values())]
  points = []
  for entry in point_entries or [{}]:
    for combo in grid:
      values = {**entry, **combo}
      pid = len(points)
      try:
        s = config.make(**{**base, **values})
      except config.ScenarioError as e:
        raise SweepError(f"point {pid} ({_describe(values)}): {e}") from e
      points.append(Point(point_id=pid, values=values, scenario=s))
  _check_size(len(points), trials)
  return Sweep(
    name=name,
    seed=seed,
    trials=trials,
    backend=backend,
    base=base,
    axes=axes,
    point_entries=tuple(point_entries),
    trajectory_trials=traj_trials,
    trajectory_every_s=float(every),
    points=tuple(points),
    source=source,
    description=description,
  )


def load(path: str | Path, *, trials: int | None = None) -> Sweep:
  """Reads, resolves and validates a sweep file; ``trials`` overrides its trials per point."""
  path = Path(path)
  data = _checked(config.read_toml, path, "sweep file")
  sweep = parse(data, name=path.stem, source=str(path))
  return sweep.with_trials(trials) if trials is not None else sweep


def point_hash(sweep: Sweep, point_id: int, backend: str) -> str:
  """What a finished trial of this point depends on (for ``--force`` resumes)."""
  s = sweep.points[point_id].scenario
  return _hash(
    dict(
      scenario=_jsonable(s.hashed()),
      seed=sweep.seed,
      n_slots=sweep.slots(point_id, backend),
      backend=backend,
      point_id=point_id,
    )
  )


def select_points(sweep: Sweep, points: Sequence[int] | None) -> list[int]:
  """The point ids a run covers: all, or ``points`` (checked against the sweep's ids)."""
  if points is None:
    return [p.point_id for p in sweep.points]
  ids = sorted(set(points))
  bad = [
    p
    for p in ids
    if isinstance(p, bool) or not isinstance(p, int) or not 0 <= p < len(sweep.points)
  ]
  if bad or not ids:
    raise SweepError(
      f"--points: {bad or 'none given'} not point ids of sweep {sweep.name!r}; "
      f"allowed: 0..{len(sweep.points) - 1} (comma-separated)"
    )
  return ids
