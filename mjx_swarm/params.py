"""Static configuration and traced per-arena parameters, built from a ``Scenario``.

``Static`` holds what changes array shapes or code paths (hashable, one compile per value).
``Params`` holds every number a sweep may vary: a pytree of arrays, vmapped over arenas.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from mjx_swarm import config, shapes

RAY_ANGLES = (-0.4, 0.0, 0.4)  # [rad] front obstacle sensor rays, from the heading
# [rad] proximity sensor layouts (config.proximity_layout), each ray's bearing from the heading.
# epuck8: the e-puck's IR sensors ps0..ps7, at the bearings of their positions on the body in
# Webots' e-puck model (E-puck.proto: ps0 at (0.03, -0.01) m, ps1 (0.022, -0.025), ps2
# (0, -0.031), ps3 (-0.03, -0.015), ps4..ps7 their mirror images).
RAY_LAYOUTS = {
  "front3": RAY_ANGLES,
  "epuck8": tuple(
    round(math.atan2(y, x), 4)
    for x, y in (
      (0.03, -0.01),
      (0.022, -0.025),
      (0.0, -0.031),
      (-0.03, -0.015),
      (-0.03, 0.015),
      (0.0, 0.031),
      (0.022, 0.025),
      (0.03, 0.01),
    )
  ),
}


@dataclasses.dataclass(frozen=True)
class Static:
  """Compile-time configuration shared by every arena of a batch."""

  n_slots: int  # robot slots (the largest robot count of the batch)
  object_shape: str
  n_verts: int  # polygon vertex count; 0 for the circle
  controller: str | tuple[str, ...]  # a name of config.CONTROLLERS; a group of several
  #   controllers has the tuple of their names, in that order (``merged``, controller.mixed)
  substeps: int  # physics steps per control step
  robot_collisions: bool
  contact_budget: int  # MJX contacts per step (config.contact_budget)
  # Obstacles, the moving goal, faults and sensor noise; each off (0 / False) leaves the
  # compiled program as it was.
  n_obstacles: int = 0
  floor_feet: int = 0  # the object's floor contacts of object_floor_support = "uniform"
  n_obstacle_verts: int = 0  # vertices of the largest obstacle (smaller ones are padded)
  n_waypoints: int = 0  # moving goal waypoints; 0: a fixed goal
  faults: bool = False  # fault_fraction > 0
  noise: bool = False  # any sensor noise > 0
  # Mesh geometry (object polygon, obstacles): MJX keeps convex-hull data of each mesh in the
  # model's structure, so models whose meshes differ cannot share one batch (or program).
  meshes: tuple = ()
  ray_angles: tuple = RAY_ANGLES  # proximity rays (config.proximity_layout)
  # The constraint solver and its iterations per step (config's solver, solver_steps): model
  # options every engine compiles in, so arenas of two solvers never share a batch.
  solver: str = "newton"
  solver_steps: int = config.SOLVER_ITERATIONS["newton"]

  @property
  def is_circle(self) -> bool:
    return self.n_verts == 0


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Params:
  """Traced parameters of one arena (SI units). Leading batch axis when batched.

  A field named as a ``Scenario`` field or property holds its value (``params_of`` copies it);
  the others (DERIVED) are computed from the scenario, named with their unit.
  """

  # --- robots -----------------------------------------------------------------------------
  n_robots: jax.Array  # () int32, robots in use; slots >= n_robots are parked
  robot_radius_m: jax.Array  # ()
  robot_max_speed_m_s: jax.Array  # () wheel speed bound
  robot_wheel_base_m: jax.Array  # ()
  # --- sensing ----------------------------------------------------------------------------
  camera_range_m: jax.Array  # ()
  half_fov_rad: jax.Array  # () half of camera_fov_deg
  proximity_range_m: jax.Array  # () beyond the body
  lost_distance_m: jax.Array  # ()
  object_memory: jax.Array  # () bool, seed: keep the object in memory while it is not seen
  # --- behaviour --------------------------------------------------------------------------
  circle_distance_m: jax.Array  # ()
  circle_band_m: jax.Array  # ()
  lookahead_s: jax.Array  # ()
  walk_turn_rate: jax.Array  # () rad/s
  avoid_turn_rate: jax.Array  # () rad/s
  heading_gain: jax.Array  # () 1/s
  controller_id: jax.Array  # () int32, index into config.CONTROLLERS (read by controller.mixed)
  chen_state_timeout_s: jax.Array  # () chen2015 push / move-around budget
  chen_rest_s: jax.Array  # () chen2015 time a timed-out robot ignores the object
  chen_sensed_object: jax.Array  # () bool, chen2015: 'at the object' is what the sensors read
  chen_search_speed: jax.Array  # () chen2015 forward speed while searching / top speed
  chen_approach_speed: jax.Array  # () chen2015 forward speed while moving to the object / top
  chen_approach_avoid: jax.Array  # () bool, chen2015: moving to the object avoids what is ahead
  chen_follow_boundary: jax.Array  # () bool, chen2015: move around the body, not its swept circle
  # --- object, goal and arena -------------------------------------------------------------
  object_polygon_m: jax.Array  # (n_verts, 2) body frame; (1, 2) zeros for the circle
  object_radius_m: jax.Array  # () half the swept diameter (real extent)
  object_height_m: jax.Array  # ()
  goal_xy_m: jax.Array  # (2,) the goal that counts (the last waypoint); the sensors see the
  #   moving goal where it is now (engines.step)
  goal_radius_m: jax.Array  # ()
  half_width_m: jax.Array  # () half of arena_width_m
  half_height_m: jax.Array  # () half of arena_height_m
  min_path_m: jax.Array  # () start distance - goal radius - object radius (min_path_of)
  # --- simulation -------------------------------------------------------------------------
  control_period_s: jax.Array  # () substeps x dt_s: control_dt_s in whole physics steps
  n_control_steps: jax.Array  # () int32, timeout in control steps
  # --- faults, sensor noise, obstacles, moving goal (config.py: beyond the dissertation) -----
  fault_fraction: jax.Array  # ()
  fault_time_s: jax.Array  # ()
  fault_time_spread_s: jax.Array  # ()
  fault_kind: jax.Array  # () int32, index into config.FAULT_KINDS
  noise_los_false_occluded: jax.Array  # () probability per robot per control step
  noise_los_false_visible: jax.Array  # ()
  noise_camera_miss: jax.Array  # ()
  noise_camera_range_m: jax.Array  # () standard deviation
  noise_proximity_m: jax.Array  # () standard deviation
  obstacle_polygons_m: jax.Array  # (n_obstacles, n_obstacle_verts, 2) ccw, padded by repeats
  waypoints_m: jax.Array  # (max(1, n_waypoints), 2) goal_waypoints, else (goal_pos,)
  goal_speed_m_s: jax.Array  # ()
  goal_wait_distance_m: jax.Array  # ()


def static_of(s: config.Scenario, n_slots: int) -> Static:
  n_verts = (
    0
    if s.object_shape == "circle"
    else len(shapes.unit_polygon(s.object_shape, s.object_aspect, s.shape_vertices))
  )
  return Static(
    n_slots=n_slots,
    object_shape=s.object_shape,
    n_verts=n_verts,
    controller=s.controller,
    substeps=s.substeps,
    robot_collisions=s.robot_collisions,
    contact_budget=config.contact_budget(s, n_slots),
    n_obstacles=len(s.obstacles),
    floor_feet=config.floor_feet(s),
    n_obstacle_verts=max((len(o) for o in s.obstacles), default=0),
    n_waypoints=len(s.goal_waypoints or ()),
    faults=s.faults,
    noise=s.noise,
    meshes=_meshes(s),
    ray_angles=RAY_LAYOUTS[s.proximity_layout],
    solver=s.solver,
    solver_steps=s.solver_steps,
  )


def names(controller: str | tuple[str, ...]) -> tuple[str, ...]:
  """The controller names of a ``Static.controller``."""
  return controller if isinstance(controller, tuple) else (controller,)


def merged(statics) -> Static:
  """One ``Static`` for arenas whose statics differ at most in their controller: the tuple of
  every controller they run (in ``config.CONTROLLERS`` order), or the one name.

  Raises:
    ValueError: they differ in something else (a shape, a mesh, a slot count...).
  """
  statics = list(statics)
  bare = {dataclasses.replace(st, controller="") for st in statics}
  if len(bare) != 1:
    raise ValueError(f"one batch needs one static configuration, got {set(statics)}")
  used = {n for st in statics for n in names(st.controller)}
  both = tuple(n for n in config.CONTROLLERS if n in used)
  return dataclasses.replace(statics[0], controller=both[0] if len(both) == 1 else both)


def _meshes(s: config.Scenario) -> tuple:
  """What distinguishes the meshes of ``s``'s model (object polygon and height, obstacles)."""
  if s.object_shape == "circle" and not s.obstacles:
    return ()
  obj = None
  if s.object_shape != "circle":
    poly = shapes.object_polygon(s.object_shape, s.object_size_m, s.object_aspect, s.shape_vertices)
    obj = (tuple(map(tuple, poly.round(12).tolist())), s.object_height_m)
  return (obj, s.object_radius_m if s.obstacles else None, s.object_height_m, s.obstacles)


def obstacle_array(s: config.Scenario) -> np.ndarray:
  """(n_obstacles, max vertices, 2) [m] counter-clockwise obstacle polygons.

  A smaller polygon repeats its last vertex: a zero-length edge, which the clipping tests of
  ``sensing`` ignore.
  """
  k = max((len(o) for o in s.obstacles), default=0)
  out = np.zeros((len(s.obstacles), k, 2))
  for i, o in enumerate(s.obstacles):
    v = np.asarray(o, float)
    if shapes.polygon_area_centroid(v)[0] < 0:
      v = v[::-1]
    out[i] = np.concatenate([v, np.repeat(v[-1:], k - len(v), axis=0)])
  return out


def min_path_of(s: config.Scenario) -> float:
  """Shortest centre path [m] that could count: to the (final) goal, less both radii.

  With a moving goal it runs from the object's start through every waypoint.
  """
  if not s.goal_waypoints:
    return s.goal_distance_m - s.goal_radius_m - s.object_radius_m
  pts = np.asarray((s.object_start, *s.goal_waypoints))
  length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
  return max(length - s.goal_radius_m - s.object_radius_m, 0.0)


def _object_polygon(s: config.Scenario) -> np.ndarray:
  if s.object_shape == "circle":
    return np.zeros((1, 2))
  return shapes.object_polygon(s.object_shape, s.object_size_m, s.object_aspect, s.shape_vertices)


# The Params fields computed from the scenario; every other one is the Scenario field or
# property of its name.
DERIVED = {
  "half_fov_rad": lambda s: 0.5 * math.radians(s.camera_fov_deg),
  "object_polygon_m": _object_polygon,
  "goal_xy_m": lambda s: s.final_goal,
  "half_width_m": lambda s: 0.5 * s.arena_width_m,
  "half_height_m": lambda s: 0.5 * s.arena_height_m,
  "min_path_m": min_path_of,
  "control_period_s": lambda s: s.substeps * s.dt_s,
  "fault_kind": lambda s: config.FAULT_KINDS.index(s.fault_kind),
  "controller_id": lambda s: config.CONTROLLERS.index(s.controller),
  "obstacle_polygons_m": obstacle_array,
  "waypoints_m": lambda s: s.goal_waypoints or (s.goal_pos,),
}


# The Params fields that are not float32 (whatever Python type the scenario holds the value in).
DTYPES = {
  "n_robots": np.int32,
  "n_control_steps": np.int32,
  "fault_kind": np.int32,
  "controller_id": np.int32,
  "object_memory": np.bool_,
  "chen_sensed_object": np.bool_,
  "chen_approach_avoid": np.bool_,
  "chen_follow_boundary": np.bool_,
}


def params_of(s: config.Scenario) -> Params:
  """Numpy-valued ``Params`` of one scenario (stack several with ``stack``)."""
  return Params(
    **{
      f.name: np.asarray(
        DERIVED[f.name](s) if f.name in DERIVED else getattr(s, f.name),
        DTYPES.get(f.name, np.float32),
      )
      for f in dataclasses.fields(Params)
    }
  )


def stack(items):
  """Stacks pytrees with equal structure along a new leading axis (numpy)."""
  return jax.tree_util.tree_map(lambda *xs: np.stack(xs), *items)


def to_device(tree):
  return jax.tree_util.tree_map(jnp.asarray, tree)
