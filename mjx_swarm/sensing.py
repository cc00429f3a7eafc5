"""Robot sensing in pure JAX: line of sight to the goal, ray casts, and the camera cone.

Every function is written for one robot (or one query) and vmapped by the caller. Geometry is 2-D
in the arena plane. A polygon is (k, 2) world vertices in counter-clockwise order; the circle
object is its centre and radius. ``INF`` marks a ray that hits nothing.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

INF = 1e6  # [m] distance reported for a miss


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
  s = jnp.where(u > 0, (lim - o) / jnp.where(u > 0, u, 1.0),
                jnp.where(u < 0, (-lim - o) / jnp.where(u < 0, u, 1.0), INF))
  return jnp.maximum(jnp.min(s), 0.0)


def point_polygon_distance(p: jax.Array, verts: jax.Array) -> jax.Array:
  """Distance from p to the convex polygon (0 inside)."""
  a, e, n = _edges(verts)
  t = jnp.clip(jnp.sum((p - a) * e, axis=1) / jnp.sum(e * e, axis=1), 0.0, 1.0)
  d = jnp.min(jnp.linalg.norm(a + t[:, None] * e - p, axis=1))
  inside = jnp.all(jnp.sum(n * (p - a), axis=1) <= 0)
  return jnp.where(inside, 0.0, d)


def angle_wrap(a: jax.Array) -> jax.Array:
  """Wraps angles to [-pi, pi)."""
  return (a + jnp.pi) % (2 * jnp.pi) - jnp.pi


def in_camera_cone(p: jax.Array, heading, target: jax.Array, target_radius, cam_range,
                   half_fov) -> jax.Array:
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
