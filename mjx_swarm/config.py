"""Scenario variables: one frozen dataclass, with a default, unit, range and source for each.

Everything inside the package is SI (m, s, kg, N, rad). A name carries its unit as a suffix
(``_m``, ``_s``, ``_n``, ``_kg``...). The only non-SI inputs are ``camera_fov_deg``, converted once.

Sources are abbreviated:
- [chen15]: Chen, Gauci, Li, Kolling, Gross, "Occlusion-based cooperative transport with a swarm
  of miniature mobile robots", IEEE T-RO 31(2), 2015, Table I.
- [epuck]: Mondada et al., "The e-puck, a robot designed for education in engineering", 2009,
  and the GCtronic e-puck specification.
- [chen15 supp]: that paper's supplementary page, Natural Robotics Lab, University of Sheffield,
  https://sheffield.ac.uk/naturalrobotics/supp/2014-002.
- [seed]: the dissertation this project re-implements (Processing + JBox2D).
- [assumed]: no source gives a figure; chosen here and listed in the README.

One module of about 600 lines on purpose: every variable's declaration (default, unit, range,
source) and its validation sit together, and analysis (no jax) reads them from here.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import json
import math
import os
from typing import Any

import numpy as np

from mjx_swarm import shapes

# The controllers: each name is a module mjx_swarm/controller/<name>.py, and this list is the one
# registry (``controller.POLICIES`` loads those modules from it; config itself loads no jax).
# tests/test_controller.py checks that the modules on disk are this list.
CONTROLLERS = ("seed", "chen2015")
# MuJoCo's constraint solvers a scenario may choose, and the iterations each runs when
# solver_iterations is 0: the counts the physics checks pass with (BENCHMARKS.md, the
# twenty-first session: Newton 8 and CG 30 pass them all, CG 20 fails three).
SOLVER_ITERATIONS = {"newton": 8, "cg": 30}
SOLVERS = tuple(SOLVER_ITERATIONS)
# Fields added after sweep results were committed. A scenario holding such a field's default
# hashes (``Scenario.hashed``, the sweep's point and fingerprint hashes) as it did before the
# field existed, so committed folders and in-flight checkpoints still resume; add each new
# field whose default keeps the old physics here.
HASHED_OFF_DEFAULT = ("solver", "solver_iterations")
# The real arena layout is not in the sources: the default is chosen, and sweeps/arena.toml
# measures its effect.
ARENA_SOURCE = "[assumed] layout: not in [chen15]; README Arena, sweeps/arena.toml"
BACKENDS = ("auto", "mjx-warp", "mjx", "mujoco")
FAULT_KINDS = ("stop", "sensing")
# Proximity sensor layouts (their ray bearings: params.RAY_LAYOUTS).
PROXIMITY_LAYOUTS = ("front3", "epuck8")
# How the object rests on the floor (scene.floor_support_points): where its floor friction acts.
FLOOR_SUPPORTS = ("corners", "uniform")
FLOOR_FEET = 24  # [assumed] support points of object_floor_support = "uniform"
MAX_OBSTACLES = 8
MAX_WAYPOINTS = 16
# Variables whose value is geometry (lists of [x, y] points), given as JSON / TOML arrays.
POINT_LIST_FIELDS = ("object_vertices", "goal_waypoints")  # ((x, y), ...)
POLYGON_LIST_FIELDS = ("obstacles",)  # (((x, y), ...), ...)
# Boolean values written as text (a form's check box, a table cell), lower case.
BOOL_WORDS = {
  "true": True,
  "1": True,
  "on": True,
  "yes": True,
  "false": False,
  "0": False,
  "off": False,
  "no": False,
}
NOISE_FIELDS = (
  "noise_los_false_occluded",
  "noise_los_false_visible",
  "noise_camera_miss",
  "noise_camera_range_m",
  "noise_proximity_m",
)


def _var(
  default,
  unit: str,
  lo=None,
  hi=None,
  doc: str = "",
  source: str = "[assumed]",
  choices=None,
  kind: str = "traced",
):
  """A scenario field with its metadata.

  kind is "traced" (a number a sweep varies by vmap, no recompile), "static" (changes array
  shapes or code paths: one compile per value) or "meta" (bookkeeping, not simulated).
  """
  return dataclasses.field(
    default=default,
    metadata=dict(unit=unit, lo=lo, hi=hi, doc=doc, source=source, choices=choices, kind=kind),
  )


def _points(value, name: str = "goal_waypoints") -> tuple:
  """Canonical hashable form of a list of (x, y) points; ScenarioError naming ``name``."""
  try:
    if isinstance(value, (str, bytes)) or any(
      isinstance(c, (bool, str, bytes)) or not math.isfinite(float(c)) for v in value for c in v
    ):
      raise TypeError(name)
    pts = tuple(tuple(float(c) for c in v) for v in value)
  except (TypeError, ValueError, OverflowError) as e:
    raise ScenarioError(f"{name}: expected a list of [x, y] number pairs, got {value!r}") from e
  if any(len(v) != 2 for v in pts):
    raise ScenarioError(f"{name}: expected a list of [x, y] number pairs, got {value!r}")
  return pts


@dataclasses.dataclass(frozen=True)
class Scenario:
  """All variables of one arena. Frozen and hashable; see ``describe()`` for units."""

  # --- robots -----------------------------------------------------------------------------
  n_robots: int = _var(
    20, "robots", 0, 500, "number of robots placed in the start region", "[chen15] 20 e-pucks"
  )
  robot_radius_m: float = _var(0.037, "m", 0.005, 0.5, "robot body radius", "[epuck] 74 mm dia")
  robot_mass_kg: float = _var(0.15, "kg", 0.01, 10.0, "robot mass", "[epuck] about 150 g")
  robot_max_speed_m_s: float = _var(
    0.129, "m/s", 0.001, 2.0, "top wheel speed", "[epuck] 1000 steps/s, 41 mm wheel"
  )
  robot_wheel_base_m: float = _var(
    0.053, "m", 0.005, 1.0, "distance between the wheels", "[epuck] 53 mm"
  )
  robot_push_force_n: float = _var(0.25, "N", 0.0, 100.0, "largest forward force the drive applies")
  robot_drive_time_constant_s: float = _var(
    0.05,
    "s",
    0.001,
    10.0,
    "response time of the wheel-speed servo: its gain is robot_mass_kg "
    "/ this, so a stalled robot pushes with that gain x its commanded speed, up to "
    "robot_push_force_n",
  )
  robot_torque_nm: float = _var(
    0.01, "N m", 0.0, 10.0, "largest yaw torque the drive applies (the seed's robot torque)"
  )
  robot_lateral_grip_n: float = _var(
    0.75, "N", 0.0, 100.0, "largest sideways force before the wheels slip"
  )
  robot_friction: float = _var(0.3, "", 0.0, 2.0, "friction of robot shell on object and walls")
  # --- sensing ----------------------------------------------------------------------------
  camera_range_m: float = _var(1.2, "m", 0.01, 100.0, "range at which the camera sees the object")
  camera_fov_deg: float = _var(
    56.0,
    "deg",
    1.0,
    360.0,
    "horizontal field of view",
    "[assumed] 56 deg, unsourced; Webots' e-puck model (E-puck.proto, camera_fieldOfView "
    "0.84 rad) gives 48 deg",
  )
  proximity_range_m: float = _var(
    0.04,
    "m",
    0.0,
    1.0,
    "range of the proximity sensor's rays beyond the body",
    "[epuck] IR proximity, a few cm",
  )
  proximity_layout: str = _var(
    "front3",
    "",
    doc="proximity sensor rays: front3, three rays at -0.4, 0 and +0.4 rad from the heading; "
    "epuck8, the e-puck's eight IR sensors round the body (at +-18, +-49, +-90 and +-153 deg). "
    "Obstacle avoidance reads the rays within 60 deg of the heading; chen2015's "
    "chen_sensed_object reads the object on every ray",
    source="[assumed] front3, as before; epuck8: the bearings of ps0-ps7 on the body in "
    "Webots' e-puck model (E-puck.proto), opt-in",
    choices=PROXIMITY_LAYOUTS,
    kind="static",
  )
  lost_distance_m: float = _var(
    0.6,
    "m",
    0.0,
    100.0,
    "distance from the remembered object beyond which it is lost",
    "[seed] memory with a lost distance",
  )
  object_memory: bool = _var(
    True,
    "",
    doc="seed: a robot remembers the last seen object "
    "position until it is lost_distance_m away (off: it knows the "
    "object only while its camera sees it, as chen2015 does)",
    source="[seed] memory with a lost distance",
  )
  # --- behaviour parameters (seed controller) ---------------------------------------------
  circle_distance_m: float = _var(
    0.08,
    "m",
    0.0,
    10.0,
    "gap to the object's extent at which approach turns to circling "
    "(seed: from the robot's body, as its proximity sensor "
    "reads; chen2015: from its centre)",
  )
  circle_band_m: float = _var(
    0.08, "m", 0.0, 10.0, "circling keeps the predicted gap below circle_distance + band"
  )
  lookahead_s: float = _var(
    1.0, "s", 0.0, 10.0, "horizon of the circling trajectory check", "[seed] section 4.4.2"
  )
  walk_turn_rate: float = _var(
    1.0, "rad/s", 0.0, 100.0, "spread of the random walk's small random turn", "[seed] v3"
  )
  avoid_turn_rate: float = _var(
    3.0, "rad/s", 0.0, 100.0, "turn rate of obstacle avoidance (the large torque)", "[seed] v3"
  )
  heading_gain: float = _var(3.0, "1/s", 0.0, 100.0, "turn rate per rad of heading error")
  chen_state_timeout_s: float = _var(
    60.0,
    "s",
    0.1,
    1e5,
    "chen2015: time at the object (push and move-around share it) before giving up",
    "[assumed] shared; the 60 s is brenocq/object-transportation's "
    "pushObjectTimeout (pusherComponent.h): a per-visit limit in its early atta/src/"
    "pusherCommon.cpp (changeState resets the timer at every change), shared in its latest "
    "simulation/src/pusherCommon.cpp (reset only on entering or leaving the random walk, so "
    "approach, push and move-around share it; here approach does not count), with no rest "
    "after it in either; the paper's rule was not retrieved",
  )
  chen_rest_s: float = _var(
    10.0, "s", 0.0, 1e5, "chen2015: time a timed-out robot ignores the object"
  )
  chen_sensed_object: bool = _var(
    False,
    "",
    doc="chen2015: 'at the object' is what the sensors read (the camera within "
    "circle_distance_m + circle_band_m, or the proximity sensor within proximity_range_m) and "
    "a robot steers by the camera's last reading; off: the true centre distance decides and "
    "the robot steers by the object's centre",
    source="[assumed] off, as before; on: a robot acts only on its sensors, opt-in. With the "
    "3 front rays of proximity_layout = front3 and the forward camera a circling robot loses "
    "the object (C engine, 16 trials, 20 robots, 600 s, median time: circle 14/16, 154 s -> "
    "16/16, 176 s); proximity_layout = epuck8 gives it the e-puck's side sensors",
  )
  chen_search_speed: float = _var(
    1.0,
    "",
    0.0,
    1.0,
    "chen2015: forward speed while searching, a fraction of the top speed",
    "[assumed] full speed; [chen15 supp] S1 'search object' has nS = 0.85 (or -0.5) "
    "beside proximity-sensor weights (analysis/reference/chen2015_supp_weights.csv), opt-in",
  )
  chen_approach_speed: float = _var(
    1.0,
    "",
    0.0,
    1.0,
    "chen2015: forward speed while moving to the object, a fraction of the top speed",
    "[assumed] full speed; [chen15 supp] S2 'move to object' has nS = 0.8 beside "
    "proximity-sensor weights (analysis/reference/chen2015_supp_weights.csv), opt-in",
  )
  chen_approach_avoid: bool = _var(
    False,
    "",
    doc="chen2015: a robot moving to the object turns away from a robot, wall or "
    "obstacle its proximity sensor reads ahead (off: it drives straight at the object)",
    source="[assumed] off; on: a stand-in for [chen15 supp] 'S2. Move to object (avoiding robots "
    "and obstacles)', whose weights on the 8 proximity sensors "
    "(analysis/reference/chen2015_supp_weights.csv) this switch does not use, opt-in. "
    "With all four "
    "chen opt-ins on (C engine, 16 trials, 20 robots, 600 s, median time): circle 14/16, "
    "154 s -> 15/16, 321 s (real e-pucks: 220 s); rectangle 16/16, 53 s -> 3/16, 480 s",
  )
  chen_follow_boundary: bool = _var(
    False,
    "",
    doc="chen2015: a robot moving around the object follows its body's boundary, holding its "
    "own body half proximity_range_m from it and turning back before its heading leaves the "
    "proximity sensor's range, as an e-puck does on its IR readings (off: it goes round the "
    "object's swept circle, holding its centre half circle_distance_m outside it)",
    source="[assumed] off, as before; on: opt-in, for thin objects whose swept circle lies "
    "beyond the proximity sensor's reach of their body. With every other chen opt-in on and "
    "proximity_layout = epuck8 (C engine, 16 trials, 20 robots, 600 s): rectangle 4/16 -> "
    "16/16 successes, circle 16/16 -> 16/16, scalene triangle 15/16 -> 13/16",
  )
  # --- object -----------------------------------------------------------------------------
  object_shape: str = _var(
    "circle",
    "",
    doc="shape of the object",
    source="[seed] six shapes",
    choices=shapes.SHAPES,
    kind="static",
  )
  object_size_m: float = _var(
    0.40,
    "m",
    0.02,
    10.0,
    "swept diameter: twice the largest centre-to-boundary distance",
    "[chen15] circle 40 cm",
  )
  object_aspect: float = _var(
    shapes.DEFAULT_RECTANGLE_ASPECT,
    "",
    0.01,
    1.0,
    "rectangle width / length",
    "[chen15] 58.5 x 13.5 cm",
  )
  object_vertices: tuple | None = _var(
    None,
    "m",
    doc="convex polygon vertices ((x, y), ...), "
    "for object_shape 'polygon'; scaled to object_size_m",
    kind="static",
  )
  object_height_m: float = _var(0.10, "m", 0.005, 5.0, "object height", "[chen15] circle 10 cm")
  object_density_kg_m2: float = _var(
    0.222 / (math.pi * 0.2**2),
    "kg/m^2",
    1e-4,
    1e4,
    "mass per footprint area, as in Box2D",
    "[chen15] circle 222 g",
  )
  object_friction: float = _var(
    0.34, "", 0.0, 2.0, "Coulomb friction of object on floor", "[chen15] F/(m g) of Table I"
  )
  object_floor_support: str = _var(
    "corners",
    "",
    doc="where the object's floor friction acts: 'corners', MuJoCo's convex-plane contact "
    "(up to 4 points of its hull's base: a polygon's corners, 3 points of a cylinder's rim); "
    "'uniform', 24 feet spread over its footprint (scene.floor_support_points), each "
    "bearing an equal share of its weight, so the torque that starts a turn is a uniform "
    "pressure's (mu m g times the footprint's mean distance from the centroid; the turn's rate "
    "is not: README, The model)",
    source="[assumed] corners: the torque that turns the object is 1.3x (circle), 2.1x (Table I "
    "triangle) and 1.9x (Table I rectangle) that under a uniform pressure "
    "(tests/test_floor_support.py); how the real objects press on the floor is not measured",
    choices=FLOOR_SUPPORTS,
    kind="static",
  )
  object_restitution: float = _var(0.0, "", 0.0, 0.95, "coefficient of restitution of impacts")
  object_linear_damping: float = _var(
    0.0, "1/s", 0.0, 100.0, "linear velocity decay rate", "[seed] Box2D linear damping"
  )
  object_angular_damping: float = _var(
    0.0, "1/s", 0.0, 100.0, "angular velocity decay rate", "[seed] Box2D angular damping"
  )
  # --- arena ------------------------------------------------------------------------------
  arena_width_m: float = _var(
    4.0, "m", 0.2, 100.0, "arena extent along x (walls at +-W/2)", ARENA_SOURCE
  )
  arena_height_m: float = _var(
    2.5, "m", 0.2, 100.0, "arena extent along y (walls at +-H/2)", ARENA_SOURCE
  )
  goal_distance_m: float = _var(
    2.5, "m", 0.0, 100.0, "object start to goal centre; both on y = 0, centred in x", ARENA_SOURCE
  )
  goal_radius_m: float = _var(0.1, "m", 0.005, 10.0, "radius of the goal disc")
  init_x_min_m: float = _var(-0.5, "m", -50.0, 50.0, "robot start region, lower x")
  init_x_max_m: float = _var(0.5, "m", -50.0, 50.0, "robot start region, upper x")
  init_y_min_m: float = _var(-1.15, "m", -50.0, 50.0, "robot start region, lower y")
  init_y_max_m: float = _var(1.15, "m", -50.0, 50.0, "robot start region, upper y")
  # --- simulation -------------------------------------------------------------------------
  controller: str = _var(
    "seed",
    "",
    doc="controller: the dissertation's stack or Chen 2015's",
    choices=CONTROLLERS,
    kind="static",
  )
  timeout_s: float = _var(600.0, "s", 1.0, 1e5, "trial ends unsuccessfully after this time")
  dt_s: float = _var(0.01, "s", 1e-4, 0.05, "physics timestep")
  control_dt_s: float = _var(
    0.1, "s", 1e-3, 1.0, "controller period; physics substeps = control_dt / dt"
  )
  robot_collisions: bool = _var(
    True, "", doc="robots collide with each other in the solver", kind="static"
  )
  mjx_contacts: int = _var(
    0,
    "contacts",
    0,
    5000,
    "MJX only: the closest this many contact candidates enter the solver "
    "each physics step (0: 2 x robot slots + 8). The C engine always uses "
    "every touching contact; a step that fills the budget is counted in "
    "the contact_overflow_steps column",
    kind="static",
  )
  solver: str = _var(
    "newton",
    "",
    doc="MuJoCo's constraint solver: newton (the default, every study's) or cg (no "
    "Hessian: on an H100 5.3x newton's rate at 100 robots, slower at 5 and 20; it moved 3 of "
    "18 Table I means on the C engine, so a study that uses it needs its own comparison)",
    choices=SOLVERS,
    kind="static",
  )
  solver_iterations: int = _var(
    0,
    "iterations",
    0,
    200,
    "solver iterations per physics step, all run (tolerance 0); 0: the count the physics "
    "checks pass with, newton 8 or cg 30",
    kind="static",
  )
  # --- beyond the dissertation: obstacles, moving goal, faults, sensor noise,
  # random convex objects. Every mechanism is off by default, and off it leaves the simulation
  # bit-identical to before (tests/test_beyond.py). Probabilities are per robot per control step.
  obstacles: tuple = _var(
    (),
    "m",
    doc="static convex obstacles, each a polygon ((x, y), ...) "
    "in arena coordinates (3 to 16 vertices); they collide with robots "
    "and the object, block the line of sight to the goal and are seen by "
    "the proximity sensor",
    kind="static",
  )
  goal_waypoints: tuple | None = _var(
    None,
    "m",
    doc="moving goal: waypoints ((x, y), ...) the "
    "goal follows from the first to the last; success is "
    "the object touching the goal disc at the last one",
    kind="static",
  )
  goal_speed_m_s: float = _var(0.05, "m/s", 0.0, 10.0, "moving goal: speed along its waypoints")
  goal_wait_distance_m: float = _var(
    0.6,
    "m",
    0.0,
    100.0,
    "moving goal: it waits while the object's centre is "
    "farther than this from the goal's centre (a teleoperator)",
  )
  fault_fraction: float = _var(
    0.0, "", 0.0, 1.0, "fraction of the robots that fail (rounded to a robot count)"
  )
  fault_time_s: float = _var(0.0, "s", 0.0, 1e5, "time at which the failing robots fail")
  fault_time_spread_s: float = _var(
    0.0,
    "s",
    0.0,
    1e5,
    "each failing robot fails at a uniform random time in [fault_time_s, fault_time_s + spread]",
  )
  fault_kind: str = _var(
    "stop",
    "",
    doc="stop: the robot halts and becomes a static "
    "obstacle; sensing: its sensors read nothing (it walks blind)",
    choices=FAULT_KINDS,
  )
  noise_los_false_occluded: float = _var(
    0.0, "", 0.0, 1.0, "line of sight: probability a visible goal reads occluded"
  )
  noise_los_false_visible: float = _var(
    0.0, "", 0.0, 1.0, "line of sight: probability an occluded goal reads visible"
  )
  noise_camera_miss: float = _var(
    0.0, "", 0.0, 1.0, "camera: probability an object in view is not detected"
  )
  noise_camera_range_m: float = _var(
    0.0,
    "m",
    0.0,
    10.0,
    "camera: standard deviation of the object's range (the seen position moves along the bearing)",
  )
  noise_proximity_m: float = _var(
    0.0, "m", 0.0, 10.0, "proximity sensor: standard deviation added to each ray's reading"
  )
  object_polygon_seed: int = _var(
    0, "", 0, 2**31 - 1, "random_polygon: seed of the convex polygon generator", kind="static"
  )
  object_polygon_n_vertices: int = _var(
    6, "vertices", 3, 12, "random_polygon: vertex count", kind="static"
  )
  object_polygon_aspect: float = _var(
    1.0,
    "",
    1.0,
    5.0,
    "random_polygon: length / width (ratio of the principal standard deviations)",
    kind="static",
  )

  def __post_init__(self):
    if self.object_vertices is not None:  # canonical hashable form
      object.__setattr__(self, "object_vertices", _points(self.object_vertices, "object_vertices"))
    if self.goal_waypoints is not None:
      object.__setattr__(self, "goal_waypoints", _points(self.goal_waypoints))
    try:
      obstacles = tuple(_points(o, "obstacles") for o in self.obstacles)
    except TypeError as e:
      raise ScenarioError(
        f"obstacles: expected a list of polygons [[x, y], ...], got {self.obstacles!r}"
      ) from e
    object.__setattr__(self, "obstacles", obstacles)

  def replace(self, **changes) -> Scenario:
    return dataclasses.replace(self, **changes)

  @property
  def substeps(self) -> int:
    return max(1, round(self.control_dt_s / self.dt_s))

  @property
  def n_control_steps(self) -> int:
    return math.ceil(self.timeout_s / (self.substeps * self.dt_s))

  @property
  def object_radius_m(self) -> float:
    """Half the swept diameter: the real extent of the object from its centre of mass."""
    return 0.5 * self.object_size_m

  @property
  def shape_vertices(self) -> tuple | None:
    """The polygon vertices a shape needs: object_vertices, or the generated random polygon."""
    if self.object_shape == "random_polygon":
      return shapes.random_convex_polygon(
        self.object_polygon_seed, self.object_polygon_n_vertices, self.object_polygon_aspect
      )
    return self.object_vertices

  @property
  def object_area_m2(self) -> float:
    return shapes.object_area(
      self.object_shape, self.object_size_m, self.object_aspect, self.shape_vertices
    )

  @property
  def object_mass_kg(self) -> float:
    return self.object_density_kg_m2 * self.object_area_m2

  @property
  def object_start(self) -> tuple[float, float]:
    return (-0.5 * self.goal_distance_m, 0.0)

  @property
  def goal_pos(self) -> tuple[float, float]:
    return (0.5 * self.goal_distance_m, 0.0)

  @property
  def goal_start(self) -> tuple[float, float]:
    """Where the goal is at the start: the first waypoint of a moving goal, else goal_pos."""
    return self.goal_waypoints[0] if self.goal_waypoints else self.goal_pos

  @property
  def final_goal(self) -> tuple[float, float]:
    """The goal that counts for success: the last waypoint of a moving goal, else goal_pos."""
    return self.goal_waypoints[-1] if self.goal_waypoints else self.goal_pos

  @property
  def faults(self) -> bool:
    return self.fault_fraction > 0

  @property
  def noise(self) -> bool:
    return any(getattr(self, n) > 0 for n in NOISE_FIELDS)

  @property
  def solver_steps(self) -> int:
    """The solver's iterations per physics step: ``solver_iterations``, or its checked count."""
    return self.solver_iterations or SOLVER_ITERATIONS[self.solver]

  def hashed(self) -> dict[str, Any]:
    """The fields a sweep's hashes cover: every field, less those of ``HASHED_OFF_DEFAULT``
    while at their default (so a scenario hashes as it did before they existed)."""
    row = dataclasses.asdict(self)
    for name in HASHED_OFF_DEFAULT:
      if row[name] == FIELDS[name].default:
        del row[name]
    return row

  def static_key(self) -> tuple:
    """The fields that change compiled code: points sharing it share one compile."""
    return tuple(
      (f.name, getattr(self, f.name))
      for f in dataclasses.fields(self)
      if f.metadata["kind"] == "static"
    )

  def as_row(self) -> dict[str, Any]:
    """Flat dict of every variable plus derived quantities, for a results table."""
    row = dataclasses.asdict(self)
    row["object_vertices"] = None if self.object_vertices is None else str(self.object_vertices)
    row["obstacles"] = str(self.obstacles) if self.obstacles else None
    row["goal_waypoints"] = None if self.goal_waypoints is None else str(self.goal_waypoints)
    row["object_mass_kg"] = self.object_mass_kg
    row["object_area_m2"] = self.object_area_m2
    return row


FIELDS = {f.name: f for f in dataclasses.fields(Scenario)}


def describe() -> list[dict[str, Any]]:
  """Every variable with its default, unit, range, doc and source (for docs, CLI and UI)."""
  out = []
  for f in dataclasses.fields(Scenario):
    m = f.metadata
    out.append(
      dict(
        name=f.name,
        default=f.default,
        unit=m["unit"],
        lo=m["lo"],
        hi=m["hi"],
        choices=m["choices"],
        doc=m["doc"],
        source=m["source"],
        kind=m["kind"],
        type=_type_name(f),
      )
    )
  return out


def _type_name(f) -> str:
  t = f.type if isinstance(f.type, str) else f.type.__name__
  return t.split(" ")[0]


def type_of(name: str) -> str:
  """The declared type of field ``name``: "int", "float", "bool", "str" or "tuple" (geometry,
  and a list of points may also be None)."""
  return _type_name(FIELDS[name])


class ScenarioError(ValueError):
  """A scenario variable is out of range, of the wrong type, or the geometry cannot fit."""


def _coerce(name: str, value):
  """The value as the field's declared type (an integral float becomes an int); a value of
  another type is left for ``validate`` to name."""
  t = _type_name(FIELDS[name])
  if t == "int" and isinstance(value, float) and math.isfinite(value) and value.is_integer():
    return int(value)
  if t == "float" and isinstance(value, int) and not isinstance(value, bool):
    return float(value)
  return value


def coerce(name: str, value):
  """``value`` as field ``name``'s value, checked against its declared type (``make`` checks
  ranges and the geometry): the one place text becomes a field value.

  ``value`` is text (a form, a command line, a results table's cell) or a value already
  (a numpy scalar becomes a Python one). Numbers parse as floats, an integral one becoming an
  int for an int field; booleans are one of BOOL_WORDS; geometry is JSON (or the Python tuple
  ``Scenario.as_row`` writes), empty text, None or NaN meaning none.

  Raises:
    ScenarioError naming the field (or the unknown name).
  """
  if name not in FIELDS:
    raise ScenarioError(f"unknown scenario variable {name!r}; allowed: {sorted(FIELDS)}")
  t = type_of(name)
  if name in POINT_LIST_FIELDS + POLYGON_LIST_FIELDS:
    if (
      value is None
      or (isinstance(value, float) and math.isnan(value))
      or (isinstance(value, str) and value.strip() in ("", "None"))
    ):
      return () if name in POLYGON_LIST_FIELDS else None
    if isinstance(value, str):
      try:
        value = json.loads(value)
      except json.JSONDecodeError as e:
        try:
          value = ast.literal_eval(value.strip())
        except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
          raise ScenarioError(
            f"{name}: not valid JSON ({e.msg}); write e.g. [[0, 0], [1, 0], [0, 1]]"
          ) from None
    return value
  if isinstance(value, np.generic):
    value = value.item()
  if t in ("int", "float") and isinstance(value, str):
    if not value.strip():
      raise ScenarioError(f"{name}: a value is needed")
    try:
      value = float(value)
    except ValueError:
      raise ScenarioError(f"{name}: expected a number, got {value!r}") from None
  elif t == "bool" and isinstance(value, str):
    word = value.strip().lower()
    if word not in BOOL_WORDS:
      raise ScenarioError(f"{name}: expected true or false, got {value!r}")
    value = BOOL_WORDS[word]
  value = _coerce(name, value)
  check_type(name, value)
  return value


def check_type(name: str, value) -> None:
  """Raises ``ScenarioError`` naming the field unless ``value`` has its declared type."""
  f = FIELDS[name]
  t, m = _type_name(f), f.metadata
  rng = f" in [{m['lo']}, {m['hi']}]" if m["lo"] is not None else ""
  if t == "int" and (isinstance(value, bool) or not isinstance(value, (int, np.integer))):
    raise ScenarioError(f"{name}: expected an integer{rng}, got {_shown(value)}")
  if t == "float" and (
    isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating))
  ):
    raise ScenarioError(f"{name}: expected a number{rng}, got {_shown(value)}")
  if t == "bool" and not isinstance(value, (bool, np.bool_)):
    raise ScenarioError(f"{name}: expected true or false, got {_shown(value)}")
  if t == "str" and not isinstance(value, str):
    raise ScenarioError(
      f"{name}: expected a string, one of {list(m['choices'])}, got {_shown(value)}"
    )


def _shown(value) -> str:
  text = repr(value)
  return text if len(text) <= 60 else text[:57] + "..."


# --- inputs other than scenario fields: seeds, counts, files ---------------------------------

SEED_MAX = 2**63 - 1  # trial seeds are derived from (seed, point, trial) as int64
MEMORY_FRACTION = 0.5  # share of available host memory that counts may plan to use
# Host memory one trial takes through a run or sweep: its row of the trials table (about 0.8 KiB
# of 93 columns, measured with pandas' deep memory_usage for the default scenario), its Scenario,
# seed and metric row, and the copies made on the way (concat, parquet). [assumed] 20x margin.
TRIAL_HOST_BYTES = 16 << 10


def check_int(where: str, value, lo: int, hi: int | None = None) -> int:
  """``value`` as an int in [lo, hi]; else ``ScenarioError`` naming ``where``."""
  if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
    raise ScenarioError(f"{where}: expected an integer >= {lo}, got {_shown(value)}")
  if value < lo or (hi is not None and value > hi):
    top = f" and at most {hi}" if hi is not None else ""
    raise ScenarioError(f"{where}: must be at least {lo}{top}, got {value}")
  return int(value)


def check_seed(where: str, value) -> int:
  return check_int(where, value, 0, SEED_MAX)


def available_bytes() -> int:
  """Host memory [bytes] available now (MemAvailable), else the physical memory."""
  try:
    for line in open("/proc/meminfo").read().splitlines():
      if line.startswith("MemAvailable:"):
        return int(line.split()[1]) * 1024
  except OSError:
    pass
  try:
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
  except (ValueError, OSError, AttributeError):
    return 8 << 30


def _bytes(n: float) -> str:
  for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
    if n < 1024 or unit == "PiB":
      return f"{n:.3g} {unit}"
    n /= 1024
  return f"{n:.3g} PiB"


def max_count(bytes_each: int) -> int:
  """How many items of ``bytes_each`` fit in MEMORY_FRACTION of the available host memory."""
  return max(1, int(MEMORY_FRACTION * available_bytes()) // max(1, int(bytes_each)))


def check_count(
  where: str, value, *, bytes_each: int = TRIAL_HOST_BYTES, lo: int = 1, what: str = "trials"
) -> int:
  """``value`` as an int from ``lo`` up to what memory allows, checked before anything is built:
  ``bytes_each`` per item, against half the available host memory (said in the error)."""
  value = check_int(where, value, lo)
  limit = max_count(bytes_each)
  if value > limit:
    room = _bytes(MEMORY_FRACTION * available_bytes())
    raise ScenarioError(
      f"{where}: {value} {what} need about {_bytes(value * bytes_each)} of host memory "
      f"({_bytes(bytes_each)} each); at most {limit} fit in {room} (half the available "
      "memory)"
    )
  return value


def read_toml(path, what: str = "file") -> dict:
  """A TOML file as a dict; ``ScenarioError`` (one line naming the file and, for a duplicated or
  malformed key, the key) if it cannot be read or parsed."""
  import re
  import tomllib
  from pathlib import Path

  path = Path(path)
  try:
    text = path.read_bytes().decode("utf-8")
  except IsADirectoryError:
    raise ScenarioError(f"{path}: cannot read the {what}: it is a folder") from None
  except FileNotFoundError:
    raise ScenarioError(f"{path}: cannot read the {what}: no such file") from None
  except OSError as e:
    raise ScenarioError(f"{path}: cannot read the {what} ({e.strerror})") from None
  except UnicodeDecodeError as e:
    raise ScenarioError(
      f"{path}: the {what} is not UTF-8 text (byte {e.start}); a TOML file is expected"
    ) from None
  if "\x00" in text:
    raise ScenarioError(
      f"{path}: the {what} is binary (it holds NUL bytes); a TOML file is expected"
    )
  try:
    return tomllib.loads(text)
  except tomllib.TOMLDecodeError as e:
    msg = str(e)
    m = re.search(r"at line (\d+)", msg)
    key = ""
    if m:
      line = (
        text.splitlines()[int(m.group(1)) - 1] if int(m.group(1)) <= len(text.splitlines()) else ""
      )
      k = re.match(r"\s*\[*\s*([A-Za-z0-9_.\-\"']+)", line)
      if k:
        key = k.group(1).strip("\"'") + ": "
    if "overwrite" in msg or "twice" in msg:
      msg = f"given twice ({msg})"
    raise ScenarioError(f"{path}: {key}not valid TOML: {msg}") from None


def make(**values) -> Scenario:
  """Builds and validates a scenario; unknown names and bad values raise ``ScenarioError``."""
  unknown = sorted(set(values) - set(FIELDS))
  if unknown:
    raise ScenarioError(f"unknown scenario variable(s) {unknown}; allowed: {sorted(FIELDS)}")
  values = {k: _coerce(k, v) for k, v in values.items()}
  for k, v in values.items():  # before Scenario(), whose __post_init__ reads geometry
    check_type(k, v)
  scenario = Scenario(**values)
  validate(scenario)
  return scenario


def validate(s: Scenario) -> None:
  """Raises ``ScenarioError`` naming the field and what is allowed, before any compile."""
  for f in dataclasses.fields(s):
    m, v = f.metadata, getattr(s, f.name)
    check_type(f.name, v)
    if m["choices"] is not None and v not in m["choices"]:
      raise ScenarioError(f"{f.name}: {v!r} is not one of {list(m['choices'])}")
    if isinstance(v, (int, float)) and not isinstance(v, bool):
      if not math.isfinite(v):
        raise ScenarioError(f"{f.name}: must be finite, got {v!r}")
      if m["lo"] is not None and not (m["lo"] <= v <= m["hi"]):
        raise ScenarioError(
          f"{f.name}: {v!r} {m['unit']} is outside the allowed range [{m['lo']}, {m['hi']}]"
        )
  if s.object_shape == "polygon":
    v = s.object_vertices
    if v is None or len(v) < 3 or len(v) > shapes.MAX_POLYGON_VERTICES:
      raise ScenarioError(
        f"object_vertices: a polygon needs 3 to {shapes.MAX_POLYGON_VERTICES} (x, y) vertices"
      )
    verts = shapes.unit_polygon("polygon", vertices=v)
    if not shapes.is_convex_ccw(verts):
      raise ScenarioError(
        "object_vertices: the polygon must be strictly convex, vertices in boundary order"
      )
  elif s.object_vertices is not None:
    raise ScenarioError("object_vertices: only allowed with object_shape 'polygon'")
  _validate_beyond(s)
  if s.control_dt_s < s.dt_s:
    raise ScenarioError("control_dt_s: must be at least dt_s")
  hw, hh = s.arena_width_m / 2, s.arena_height_m / 2
  r = s.object_radius_m
  ox, oy = s.object_start
  gx, gy = s.goal_pos
  if ox - r < -hw or ox + r > hw or abs(oy) + r > hh:
    raise ScenarioError(
      f"object_size_m: an object of swept diameter {s.object_size_m} m at x = {ox} m does not "
      f"fit the {s.arena_width_m} x {s.arena_height_m} m arena; shrink it, enlarge the arena "
      "or shorten goal_distance_m"
    )
  if gx + s.goal_radius_m > hw or s.goal_radius_m > hh:
    raise ScenarioError(
      f"goal_distance_m: the goal disc at x = {gx} m leaves the arena (walls at x = +-{hw} m)"
    )
  if s.goal_distance_m <= r + s.goal_radius_m:
    raise ScenarioError(
      "goal_distance_m: the object already touches the goal at the start; "
      f"it must exceed object radius + goal radius = {r + s.goal_radius_m} m"
    )
  if not (s.init_x_min_m < s.init_x_max_m and s.init_y_min_m < s.init_y_max_m):
    raise ScenarioError(
      "init_x_min_m/init_x_max_m/init_y_min_m/init_y_max_m: the robot start "
      "region needs min < max on both axes"
    )
  if s.init_x_min_m < -hw or s.init_x_max_m > hw or s.init_y_min_m < -hh or s.init_y_max_m > hh:
    raise ScenarioError(
      "init_x_min_m..init_y_max_m: the robot start region must lie inside "
      f"the arena (x in [-{hw}, {hw}], y in [-{hh}, {hh}] m)"
    )
  free = start_cell_count(s)
  if s.n_robots > free:
    raise ScenarioError(
      f"n_robots: {s.n_robots} robots do not fit the start region without "
      f"overlap (room for {free}); enlarge init_x/y_min/max_m"
    )


def _validate_beyond(s: Scenario) -> None:
  """Obstacles and the moving goal: geometry that must fit the arena."""
  hw, hh = s.arena_width_m / 2, s.arena_height_m / 2
  if len(s.obstacles) > MAX_OBSTACLES:
    raise ScenarioError(f"obstacles: at most {MAX_OBSTACLES} obstacles, got {len(s.obstacles)}")
  ox, oy = s.object_start
  for k, poly in enumerate(s.obstacles):
    v = np.asarray(poly, float)
    if not 3 <= len(v) <= shapes.MAX_POLYGON_VERTICES:
      raise ScenarioError(
        f"obstacles[{k}]: a polygon needs 3 to "
        f"{shapes.MAX_POLYGON_VERTICES} (x, y) vertices, got {len(v)}"
      )
    if shapes.polygon_area_centroid(v)[0] < 0:
      v = v[::-1]
    if not shapes.is_convex_ccw(v):
      raise ScenarioError(
        f"obstacles[{k}]: the polygon must be strictly convex, vertices in boundary order"
      )
    if np.any(np.abs(v[:, 0]) > hw) or np.any(np.abs(v[:, 1]) > hh):
      raise ScenarioError(
        f"obstacles[{k}]: every vertex must lie inside the arena "
        f"(x in [-{hw}, {hw}], y in [-{hh}, {hh}] m)"
      )
    if shapes.point_polygon_distance((ox, oy), v) <= s.object_radius_m:
      raise ScenarioError(
        f"obstacles[{k}]: overlaps the object's start (its swept circle of "
        f"radius {s.object_radius_m} m at ({ox}, {oy}))"
      )
    if shapes.point_polygon_distance(s.final_goal, v) <= s.goal_radius_m:
      raise ScenarioError(f"obstacles[{k}]: covers the goal disc at {s.final_goal}")
  if s.goal_waypoints is not None:
    w = s.goal_waypoints
    if not 1 <= len(w) <= MAX_WAYPOINTS:
      raise ScenarioError(f"goal_waypoints: 1 to {MAX_WAYPOINTS} (x, y) waypoints, got {len(w)}")
    for i, (x, y) in enumerate(w):
      if abs(x) + s.goal_radius_m > hw or abs(y) + s.goal_radius_m > hh:
        raise ScenarioError(
          f"goal_waypoints: waypoint {i} ({x}, {y}) puts the goal disc "
          f"outside the arena (x in [-{hw}, {hw}], y in [-{hh}, {hh}] m)"
        )
    gx, gy = s.final_goal
    if math.hypot(gx - ox, gy - oy) <= s.object_radius_m + s.goal_radius_m:
      raise ScenarioError(
        "goal_waypoints: the object already touches the last waypoint's goal at the start"
      )


# --- geometry the scenario fixes: the robots' start cells and MJX's contact budget -------------
# Here rather than in ``scene`` (the MJCF, which needs mujoco) because ``validate`` checks that
# the robots fit their start cells, and ``params`` sizes its static key by the budget.

START_GAP_M = 0.03  # [m] spacing between start cells beyond two robot radii


@functools.lru_cache(maxsize=1024)
def start_cells(s: Scenario) -> np.ndarray:
  """Centres (m, 2) [m] of the start-region cells in which a robot can start.

  Cached per scenario, since every trial of a point uses the same cells. The region is cut into
  square cells of side 2 r + gap; a robot starts in a cell with a small
  jitter, so robots never overlap. Cells whose robot could touch the object's swept circle or the
  goal disc are removed.
  """
  c = 2 * s.robot_radius_m + START_GAP_M
  nx = int((s.init_x_max_m - s.init_x_min_m) // c)
  ny = int((s.init_y_max_m - s.init_y_min_m) // c)
  if nx <= 0 or ny <= 0:
    return np.zeros((0, 2))
  xs = s.init_x_min_m + c * (np.arange(nx) + 0.5)
  ys = s.init_y_min_m + c * (np.arange(ny) + 0.5)
  cells = np.stack(np.meshgrid(xs, ys, indexing="xy"), -1).reshape(-1, 2)
  clear = c / math.sqrt(2) + 0.01
  d_obj = np.linalg.norm(cells - np.array(s.object_start), axis=1)
  d_goal = np.linalg.norm(cells - np.array(s.goal_pos), axis=1)
  ok = (d_obj > s.object_radius_m + clear) & (d_goal > s.goal_radius_m + clear)
  if s.goal_waypoints:
    ok &= np.linalg.norm(cells - np.array(s.goal_start), axis=1) > s.goal_radius_m + clear
  for poly in s.obstacles:
    ok &= np.array([shapes.point_polygon_distance(c_, poly) > clear for c_ in cells], bool)
  cells = cells[ok]
  cells.flags.writeable = False  # cached: shared by every trial of the scenario
  return cells


def start_cell_count(s: Scenario) -> int:
  return len(start_cells(s))


CONTACT_BUDGET_MARGIN = 8  # contacts beyond two per robot slot (floor, walls), and 4 an obstacle


def contact_budget(s: Scenario, n_slots: int) -> int:
  """How many contacts MJX passes to its solver per step (the closest ones): the model's
  ``max_contact_points`` (``scene.build_xml``) and ``params.Static.contact_budget``."""
  return s.mjx_contacts or 2 * n_slots + CONTACT_BUDGET_MARGIN + 4 * len(s.obstacles) + floor_feet(
    s
  )


def floor_feet(s: Scenario) -> int:
  """The object's floor contacts beyond MuJoCo's convex-plane ones: its feet, if it has any."""
  return FLOOR_FEET if s.object_floor_support == "uniform" else 0
