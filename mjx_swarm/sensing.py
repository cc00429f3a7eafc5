"""Robot sensing in pure JAX: the geometry (line of sight to the goal, ray casts, the camera
cone) and the sensor model built on it (``Obs``, ``observe``, ``add_noise``).

Every geometry function is written for one robot (or one query) and vmapped by the caller.
Geometry is 2-D in the arena plane. A polygon is (k, 2) world vertices in counter-clockwise
order; the circle object is its centre and radius. ``INF`` marks a ray that hits nothing.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from mjx_swarm import params as params_lib

INF = 1e6  # [m] distance reported for a miss
# The noise stream, derived from the arena's key by fold_in: it never changes the key's own
# sequence (the random walk's), so noise that is off leaves every other draw as it was.
NOISE_STREAM = 9002
# [rad] rays within this bearing of the heading are "ahead": obstacle avoidance reads them.
FRONT_HALF_ANGLE_RAD = math.radians(60.0)


def rot2(theta: jax.Array) -> jax.Array:
  c, s = jnp.cos(theta), jnp.sin(theta)
  return jnp.array([[c, -s], [s, c]])


def polygon_world(local_verts: jax.Array, pose: jax.Array) -> jax.Array:
  """(k, 2) world vertices of a polygon with body-frame vertices and pose (x, y, theta)."""
  return local_verts @ rot2(pose[2]).T + pose[:2]


def _edges(verts: jax.Array):
  """Edge start points, edge vectors and outward normals (not unit) of a ccw polygon."""
  e = jnp.roll(verts, -1, axis=0) - verts
  n = jnp.stack([e[:, 1], -e[:, 0]], axis=1)
  return verts, e, n


def segment_hits_polygon(p0: jax.Array, p1: jax.Array, verts: jax.Array) -> jax.Array:
  """Whether the segment p0-p1 meets the convex polygon (Cyrus-Beck clipping)."""
  a, _, n = _edges(verts)
  d = p1 - p0
  num = jnp.sum(n * (a - p0), axis=1)  # n.(a - p0): >= 0 when p0 is inside the edge's half-plane
  den = jnp.sum(n * d, axis=1)
  t = num / jnp.where(den == 0, 1.0, den)
  entering = den < 0
  leaving = den > 0
  t_in = jnp.max(jnp.where(entering, t, 0.0), initial=0.0)
  t_out = jnp.min(jnp.where(leaving, t, 1.0), initial=1.0)
  parallel_out = jnp.any((den == 0) & (num < 0))
  return (t_in <= t_out) & ~parallel_out


def segment_hits_circle(p0: jax.Array, p1: jax.Array, c: jax.Array, r) -> jax.Array:
  """Whether the segment p0-p1 comes within r of c."""
  d = p1 - p0
  t = jnp.clip(jnp.dot(c - p0, d) / jnp.maximum(jnp.dot(d, d), 1e-12), 0.0, 1.0)
  return jnp.linalg.norm(p0 + t * d - c) <= r


def ray_circle(o: jax.Array, u: jax.Array, c: jax.Array, r) -> jax.Array:
  """Distance along the unit ray o + s u to the circle (c, r); 0 if o is inside; INF if none."""
  oc = o - c
  b = jnp.dot(oc, u)
  cc = jnp.dot(oc, oc) - r * r
  disc = b * b - cc
  s = -b - jnp.sqrt(jnp.maximum(disc, 0.0))
  hit = (disc >= 0) & (s >= 0)
  return jnp.where(cc <= 0, 0.0, jnp.where(hit, s, INF))


def ray_polygon(o: jax.Array, u: jax.Array, verts: jax.Array) -> jax.Array:
  """Distance along the unit ray o + s u to the convex polygon; 0 if o is inside; INF if none."""
  a, _, n = _edges(verts)
  num = jnp.sum(n * (a - o), axis=1)
  den = jnp.sum(n * u, axis=1)
  s = num / jnp.where(den == 0, 1.0, den)
  s_in = jnp.max(jnp.where(den < 0, s, -INF))
  s_out = jnp.min(jnp.where(den > 0, s, INF))
  parallel_out = jnp.any((den == 0) & (num < 0))
  hit = (s_in <= s_out) & (s_out >= 0) & ~parallel_out
  return jnp.where(hit, jnp.maximum(s_in, 0.0), INF)


def ray_box_inside(o: jax.Array, u: jax.Array, half_w, half_h) -> jax.Array:
  """Distance along the unit ray from inside the box |x| <= half_w, |y| <= half_h to its wall."""
  lim = jnp.array([half_w, half_h])
  s = jnp.where(
    u > 0,
    (lim - o) / jnp.where(u > 0, u, 1.0),
    jnp.where(u < 0, (-lim - o) / jnp.where(u < 0, u, 1.0), INF),
  )
  return jnp.maximum(jnp.min(s), 0.0)


def point_polygon_distance(p: jax.Array, verts: jax.Array) -> jax.Array:
  """Distance from p to the convex polygon (0 inside)."""
  a, e, n = _edges(verts)
  t = jnp.clip(jnp.sum((p - a) * e, axis=1) / jnp.sum(e * e, axis=1), 0.0, 1.0)
  d = jnp.min(jnp.linalg.norm(a + t[:, None] * e - p, axis=1))
  inside = jnp.all(jnp.sum(n * (p - a), axis=1) <= 0)
  return jnp.where(inside, 0.0, d)


def nearest_on_polygon(p: jax.Array, verts: jax.Array) -> jax.Array:
  """The point of the convex polygon's boundary nearest to p."""
  a, e, _ = _edges(verts)
  t = jnp.clip(jnp.sum((p - a) * e, axis=1) / jnp.maximum(jnp.sum(e * e, axis=1), 1e-12), 0.0, 1.0)
  q = a + t[:, None] * e
  return q[jnp.argmin(jnp.linalg.norm(q - p, axis=1))]


def angle_wrap(a: jax.Array) -> jax.Array:
  """Wraps angles to [-pi, pi)."""
  return (a + jnp.pi) % (2 * jnp.pi) - jnp.pi


def in_camera_cone(
  p: jax.Array, heading, target: jax.Array, target_radius, cam_range, half_fov
) -> jax.Array:
  """Whether any part of a disc (target, target_radius) lies in the camera cone.

  The cone has apex p, axis ``heading``, half-angle ``half_fov`` and range ``cam_range``,
  measured to the disc's edge. A polygon uses its swept circle, a conservative camera.
  """
  d = target - p
  dist = jnp.linalg.norm(d)
  bearing = angle_wrap(jnp.arctan2(d[1], d[0]) - heading)
  half_width = jnp.arcsin(jnp.clip(target_radius / jnp.maximum(dist, 1e-9), 0.0, 1.0))
  return (dist - target_radius <= cam_range) & (jnp.abs(bearing) <= half_fov + half_width)


def path_length(waypoints: jax.Array) -> jax.Array:
  """Length [m] of the polyline through (k, 2) waypoints."""
  return jnp.sum(jnp.linalg.norm(jnp.diff(waypoints, axis=0), axis=1))


def point_on_path(waypoints: jax.Array, s: jax.Array) -> jax.Array:
  """The point a distance s [m] along the polyline through (k, 2) waypoints (clamped to it)."""
  if waypoints.shape[0] == 1:
    return waypoints[0]
  seg = jnp.diff(waypoints, axis=0)
  length = jnp.linalg.norm(seg, axis=1)
  start = jnp.concatenate([jnp.zeros((1,), length.dtype), jnp.cumsum(length)[:-1]])
  i = jnp.clip(jnp.sum(s >= start) - 1, 0, seg.shape[0] - 1)
  frac = jnp.clip((s - start[i]) / jnp.maximum(length[i], 1e-9), 0.0, 1.0)
  return waypoints[i] + frac * seg[i]


# --- the sensor model -----------------------------------------------------------------------


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Obs:
  """Per-robot sensor readings (n_robots leading axis)."""

  goal_occluded: jax.Array  # bool, the object blocks the line of sight to the goal
  sees_object: jax.Array  # bool, the object is in the camera cone
  object_xy: jax.Array  # (2,) m, object position as seen (valid when sees_object)
  obstacle_dist: jax.Array  # (n_rays,) m, wall, robot, goal, obstacle per ray (INF: none)
  object_dist: jax.Array  # (n_rays,) m, object along each ray (INF: none)
  # (k, 2) m, the object's world polygon where the proximity sensors round the body would
  # trace it (chen_follow_boundary); None for the circle, whose body is its swept circle.
  object_verts: jax.Array | None = None
  # Each ray's bearing from the heading [rad] (Static.ray_angles; not traced).
  ray_angles: tuple = dataclasses.field(default=params_lib.RAY_ANGLES, metadata=dict(static=True))

  def _min(self, dist: jax.Array, rays: np.ndarray) -> jax.Array:
    return jnp.min(dist[:, np.flatnonzero(rays)], axis=1)

  def _front(self) -> np.ndarray:
    return np.abs(np.asarray(self.ray_angles)) <= FRONT_HALF_ANGLE_RAD

  def obstacle_ahead_m(self) -> jax.Array:
    """(n_robots,) nearest obstacle reading of the rays ahead (within FRONT_HALF_ANGLE_RAD)."""
    return self._min(self.obstacle_dist, self._front())

  def obstacle_sides_m(self) -> tuple[jax.Array, jax.Array]:
    """(left, right): the nearest obstacle reading of the rays ahead on each side."""
    a = np.asarray(self.ray_angles)
    return (
      self._min(self.obstacle_dist, self._front() & (a > 0)),
      self._min(self.obstacle_dist, self._front() & (a < 0)),
    )

  def object_ahead_m(self) -> jax.Array:
    """(n_robots,) nearest object reading of the rays ahead."""
    return self._min(self.object_dist, self._front())

  def object_near_m(self) -> jax.Array:
    """(n_robots,) nearest object reading of any ray round the body."""
    return jnp.min(self.object_dist, axis=1)


def object_verts_world(p: params_lib.Params, obj_pose: jax.Array) -> jax.Array:
  """(k, 2) world vertices of the object at ``obj_pose``."""
  return polygon_world(p.object_polygon_m, obj_pose)


def observe(
  p: params_lib.Params, static: params_lib.Static, robot_pose: jax.Array, obj_pose: jax.Array
) -> Obs:
  """Sensor readings of every robot slot.

  Args:
    p: this arena's parameters.
    static: compile-time configuration.
    robot_pose: (n_slots, 3) x [m], y [m], heading [rad].
    obj_pose: (3,) object x [m], y [m], orientation [rad].

  Returns:
    Obs with a leading (n_slots,) axis.
  """
  n = robot_pose.shape[0]
  active = jnp.arange(n) < p.n_robots
  verts = object_verts_world(p, obj_pose)
  ray_angles = jnp.asarray(static.ray_angles)

  def hits_object_segment(a, b):
    if static.is_circle:
      return segment_hits_circle(a, b, obj_pose[:2], p.object_radius_m)
    return segment_hits_polygon(a, b, verts)

  def ray_object(o, u):
    if static.is_circle:
      return ray_circle(o, u, obj_pose[:2], p.object_radius_m)
    return ray_polygon(o, u, verts)

  def one(i, pose):
    xy, th = pose[:2], pose[2]
    occluded = hits_object_segment(xy, p.goal_xy_m)
    if static.n_obstacles:  # obstacles hide the goal too
      occluded = occluded | jnp.any(
        jax.vmap(lambda v: segment_hits_polygon(xy, p.goal_xy_m, v))(p.obstacle_polygons_m)
      )
    sees = in_camera_cone(xy, th, obj_pose[:2], p.object_radius_m, p.camera_range_m, p.half_fov_rad)

    def ray(a):
      u = jnp.array([jnp.cos(th + a), jnp.sin(th + a)])
      wall = ray_box_inside(xy, u, p.half_width_m, p.half_height_m)
      d_rob = jax.vmap(lambda c: ray_circle(xy, u, c, p.robot_radius_m))(robot_pose[:, :2])
      d_rob = jnp.where(active & (jnp.arange(n) != i), d_rob, INF)
      goal = ray_circle(xy, u, p.goal_xy_m, p.goal_radius_m)
      near = jnp.minimum(jnp.minimum(wall, jnp.min(d_rob)), goal)
      if static.n_obstacles:
        near = jnp.minimum(
          near, jnp.min(jax.vmap(lambda v: ray_polygon(xy, u, v))(p.obstacle_polygons_m))
        )
      return near, ray_object(xy, u)

    obstacle, obj = jax.vmap(ray)(ray_angles)
    # Readings are distances beyond the robot's own body.
    return occluded, sees, obstacle - p.robot_radius_m, obj - p.robot_radius_m

  occ, sees, obstacle, obj = jax.vmap(one)(jnp.arange(n), robot_pose)
  return Obs(
    goal_occluded=occ & active,
    sees_object=sees & active,
    object_xy=jnp.broadcast_to(obj_pose[:2], (n, 2)),
    obstacle_dist=obstacle,
    object_dist=obj,
    object_verts=None if static.is_circle else jnp.broadcast_to(verts, (n, *verts.shape)),
    ray_angles=static.ray_angles,
  )


def add_noise(p: params_lib.Params, obs: Obs, key: jax.Array, robot_pose: jax.Array) -> Obs:
  """Sensor noise, fresh each control step from a stream of the arena's key.

  Line of sight: a visible goal reads occluded with probability noise_false_occluded, an
  occluded one visible with probability noise_false_visible. Camera: an object in view is missed
  with probability noise_camera_miss, and its seen position moves along the bearing by a normal
  error of standard deviation noise_camera_range. Proximity: each ray's reading gets a normal
  error of standard deviation noise_proximity (a ray that sees nothing stays so). At zero rates
  every reading is exactly the noiseless one.
  """
  n = obs.goal_occluded.shape[0]
  k_los, k_cam, k_rng, k_obs, k_obj = jax.random.split(jax.random.fold_in(key, NOISE_STREAM), 5)
  u = jax.random.uniform(k_los, (n,))
  occluded = jnp.where(
    obs.goal_occluded, u >= p.noise_los_false_visible, u < p.noise_los_false_occluded
  )
  sees = obs.sees_object & (jax.random.uniform(k_cam, (n,)) >= p.noise_camera_miss)
  d = obs.object_xy - robot_pose[:, :2]
  bearing = d / jnp.maximum(jnp.linalg.norm(d, axis=1, keepdims=True), 1e-9)
  object_xy = obs.object_xy + bearing * (p.noise_camera_range_m * jax.random.normal(k_rng, (n, 1)))

  def prox(dist, k):
    err = p.noise_proximity_m * jax.random.normal(k, dist.shape)
    return jnp.where(dist >= 0.5 * INF, dist, dist + err)

  return Obs(
    goal_occluded=occluded,
    sees_object=sees,
    object_xy=object_xy,
    obstacle_dist=prox(obs.obstacle_dist, k_obs),
    object_dist=prox(obs.object_dist, k_obj),
    object_verts=obs.object_verts,
    ray_angles=obs.ray_angles,
  )
