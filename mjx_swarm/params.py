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


@dataclasses.dataclass(frozen=True)
class Static:
  """Compile-time configuration shared by every arena of a batch."""

  n_slots: int  # robot slots (the largest robot count of the batch)
  object_shape: str
  n_verts: int  # polygon vertex count; 0 for the circle
  controller: str
  substeps: int  # physics steps per control step
  robot_collisions: bool
  contact_budget: int  # MJX contacts per step (config.contact_budget)
  # Obstacles, the moving goal, faults and sensor noise; each off (0 / False) leaves the
  # compiled program as it was.
  n_obstacles: int = 0
  n_obstacle_verts: int = 0  # vertices of the largest obstacle (smaller ones are padded)
  n_waypoints: int = 0  # moving goal waypoints; 0: a fixed goal
  faults: bool = False  # fault_fraction > 0
  noise: bool = False  # any sensor noise > 0
  # Mesh geometry (object polygon, obstacles): MJX keeps convex-hull data of each mesh in the
  # model's structure, so models whose meshes differ cannot share one batch (or program).
  meshes: tuple = ()

  @property
  def is_circle(self) -> bool:
    return self.n_verts == 0


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Params:
  """Traced parameters of one arena (SI units). Leading batch axis when batched."""

  n_active: jax.Array  # () int32, robots in use; slots >= n_active are parked
  robot_radius: jax.Array  # () m
  max_speed: jax.Array  # () m/s, wheel speed bound
  wheel_base: jax.Array  # () m
  camera_range: jax.Array  # () m
  half_fov: jax.Array  # () rad
  proximity_range: jax.Array  # () m, beyond the body
  lost_distance: jax.Array  # () m
  object_memory: jax.Array  # () bool, seed: keep the object in memory while it is not seen
  circle_distance: jax.Array  # () m
  circle_band: jax.Array  # () m
  lookahead: jax.Array  # () s
  walk_turn_rate: jax.Array  # () rad/s
  avoid_turn_rate: jax.Array  # () rad/s
  heading_gain: jax.Array  # () 1/s
  state_timeout: jax.Array  # () s, chen2015 push / move-around budget
  rest_s: jax.Array  # () s, chen2015 time a timed-out robot ignores the object
  obj_verts: jax.Array  # (n_verts, 2) m, body frame; (1, 2) zeros for the circle
  obj_radius: jax.Array  # () m, half the swept diameter (real extent)
  goal_xy: jax.Array  # (2,) m
  goal_radius: jax.Array  # () m
  half_w: jax.Array  # () m
  half_h: jax.Array  # () m
  object_height: jax.Array  # () m
  min_path: jax.Array  # () m, start distance - goal radius - object radius
  control_dt: jax.Array  # () s
  n_control_steps: jax.Array  # () int32, timeout in control steps
  # Faults, sensor noise, obstacles, moving goal (config.py: beyond the dissertation).
  fault_fraction: jax.Array  # ()
  fault_time: jax.Array  # () s
  fault_spread: jax.Array  # () s
  fault_kind: jax.Array  # () int32, index into config.FAULT_KINDS
  noise_false_occluded: jax.Array  # () probability per robot per control step
  noise_false_visible: jax.Array  # ()
  noise_camera_miss: jax.Array  # ()
  noise_camera_range: jax.Array  # () m, standard deviation
  noise_proximity: jax.Array  # () m, standard deviation
  obstacle_verts: jax.Array  # (n_obstacles, n_obstacle_verts, 2) m, ccw, padded by repeats
  waypoints: jax.Array  # (max(1, n_waypoints), 2) m
  goal_speed: jax.Array  # () m/s
  goal_wait: jax.Array  # () m


def static_of(s: config.Scenario, n_slots: int) -> Static:
  n_verts = 0 if s.object_shape == "circle" else len(
      shapes.unit_polygon(s.object_shape, s.object_aspect, s.shape_vertices))
  return Static(n_slots=n_slots, object_shape=s.object_shape, n_verts=n_verts,
                controller=s.controller, substeps=s.substeps,
                robot_collisions=s.robot_collisions,
                contact_budget=config.contact_budget(s, n_slots), n_obstacles=len(s.obstacles),
                n_obstacle_verts=max((len(o) for o in s.obstacles), default=0),
                n_waypoints=len(s.goal_waypoints or ()), faults=s.faults, noise=s.noise,
                meshes=_meshes(s))


def _meshes(s: config.Scenario) -> tuple:
  """What distinguishes the meshes of ``s``'s model (object polygon and height, obstacles)."""
  if s.object_shape == "circle" and not s.obstacles:
    return ()
  obj = None
  if s.object_shape != "circle":
    poly = shapes.object_polygon(s.object_shape, s.object_size_m, s.object_aspect,
                                 s.shape_vertices)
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


def params_of(s: config.Scenario) -> Params:
  """Numpy-valued ``Params`` of one scenario (stack several with ``stack``)."""
  if s.object_shape == "circle":
    verts = np.zeros((1, 2))
  else:
    verts = shapes.object_polygon(s.object_shape, s.object_size_m, s.object_aspect,
                                  s.shape_vertices)
  f32 = lambda x: np.asarray(x, np.float32)
  return Params(
      n_active=np.asarray(s.n_robots, np.int32),
      robot_radius=f32(s.robot_radius_m),
      max_speed=f32(s.robot_max_speed_m_s),
      wheel_base=f32(s.robot_wheel_base_m),
      camera_range=f32(s.camera_range_m),
      half_fov=f32(0.5 * math.radians(s.camera_fov_deg)),
      proximity_range=f32(s.proximity_range_m),
      lost_distance=f32(s.lost_distance_m),
      object_memory=np.asarray(s.object_memory, bool),
      circle_distance=f32(s.circle_distance_m),
      circle_band=f32(s.circle_band_m),
      lookahead=f32(s.lookahead_s),
      walk_turn_rate=f32(s.walk_turn_rate),
      avoid_turn_rate=f32(s.avoid_turn_rate),
      heading_gain=f32(s.heading_gain),
      state_timeout=f32(s.chen_state_timeout_s),
      rest_s=f32(s.chen_rest_s),
      obj_verts=f32(verts),
      obj_radius=f32(s.object_radius_m),
      goal_xy=f32(s.final_goal),
      goal_radius=f32(s.goal_radius_m),
      half_w=f32(0.5 * s.arena_width_m),
      half_h=f32(0.5 * s.arena_height_m),
      object_height=f32(s.object_height_m),
      min_path=f32(min_path_of(s)),
      control_dt=f32(s.substeps * s.dt_s),
      n_control_steps=np.asarray(s.n_control_steps, np.int32),
      fault_fraction=f32(s.fault_fraction),
      fault_time=f32(s.fault_time_s),
      fault_spread=f32(s.fault_time_spread_s),
      fault_kind=np.asarray(config.FAULT_KINDS.index(s.fault_kind), np.int32),
      noise_false_occluded=f32(s.noise_los_false_occluded),
      noise_false_visible=f32(s.noise_los_false_visible),
      noise_camera_miss=f32(s.noise_camera_miss),
      noise_camera_range=f32(s.noise_camera_range_m),
      noise_proximity=f32(s.noise_proximity_m),
      obstacle_verts=f32(obstacle_array(s)),
      waypoints=f32(s.goal_waypoints or (s.goal_pos,)),
      goal_speed=f32(s.goal_speed_m_s),
      goal_wait=f32(s.goal_wait_distance_m),
  )


def stack(items):
  """Stacks pytrees with equal structure along a new leading axis (numpy)."""
  return jax.tree_util.tree_map(lambda *xs: np.stack(xs), *items)


def to_device(tree):
  return jax.tree_util.tree_map(jnp.asarray, tree)
