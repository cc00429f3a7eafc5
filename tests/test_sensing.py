"""Sensing against plain NumPy references on random geometry, for every shape."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_swarm import config, controller, params, sensing, shapes

POLYGONS = [s for s in shapes.SHAPES if s not in ("circle", "polygon", "random_polygon")]


def _np_segments_intersect(p, q, a, b):
  def orient(u, v, w):
    return np.sign((v[0] - u[0]) * (w[1] - u[1]) - (v[1] - u[1]) * (w[0] - u[0]))

  return orient(p, q, a) != orient(p, q, b) and orient(a, b, p) != orient(a, b, q)


def _np_inside(pt, verts):
  e = np.roll(verts, -1, 0) - verts
  return np.all(e[:, 0] * (pt[1] - verts[:, 1]) - e[:, 1] * (pt[0] - verts[:, 0]) >= 0)


def np_segment_hits_polygon(p, q, verts):
  """Reference: an endpoint inside, or the segment crosses an edge."""
  if _np_inside(p, verts) or _np_inside(q, verts):
    return True
  return any(
    _np_segments_intersect(p, q, verts[i], verts[(i + 1) % len(verts)]) for i in range(len(verts))
  )


def np_ray_polygon(o, u, verts):
  """Reference: smallest positive crossing of the ray with any edge (0 when inside)."""
  if _np_inside(o, verts):
    return 0.0
  best = np.inf
  for i in range(len(verts)):
    a, b = verts[i], verts[(i + 1) % len(verts)]
    m = np.array([u, a - b]).T
    if abs(np.linalg.det(m)) < 1e-12:
      continue
    s, t = np.linalg.solve(m, a - o)
    if s >= 0 and 0 <= t <= 1:
      best = min(best, s)
  return best


@pytest.mark.parametrize("shape", POLYGONS)
def test_segment_polygon_and_ray_polygon_match_numpy(shape):
  rng = np.random.default_rng(len(shape))
  local = shapes.object_polygon(shape, 0.4)
  seg = jax.jit(jax.vmap(sensing.segment_hits_polygon, in_axes=(0, 0, None)))
  ray = jax.jit(jax.vmap(sensing.ray_polygon, in_axes=(0, 0, None)))
  for _ in range(5):
    pose = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(-np.pi, np.pi)]
    verts = np.asarray(sensing.polygon_world(jnp.asarray(local), jnp.asarray(pose)))
    p = rng.uniform(-0.8, 0.8, (200, 2))
    q = rng.uniform(-0.8, 0.8, (200, 2))
    ang = rng.uniform(-np.pi, np.pi, 200)
    u = np.stack([np.cos(ang), np.sin(ang)], 1)
    got = np.asarray(seg(jnp.asarray(p), jnp.asarray(q), jnp.asarray(verts)))
    want = np.array([np_segment_hits_polygon(a, b, verts) for a, b in zip(p, q, strict=True)])
    assert (got == want).mean() >= 0.995  # float32 may flip grazing cases
    assert want.any() and not want.all()
    d = np.asarray(ray(jnp.asarray(p), jnp.asarray(u), jnp.asarray(verts)))
    ref = np.array([np_ray_polygon(a, b, verts) for a, b in zip(p, u, strict=True)])
    hit = np.isfinite(ref)
    assert np.all((d >= sensing.INF) == ~hit)
    np.testing.assert_allclose(d[hit], ref[hit], atol=1e-5)


def test_circle_segment_and_ray_match_numpy():
  rng = np.random.default_rng(0)
  c, r = np.array([0.1, -0.2]), 0.25
  p = rng.uniform(-1, 1, (500, 2))
  q = rng.uniform(-1, 1, (500, 2))
  got = np.asarray(jax.vmap(sensing.segment_hits_circle, in_axes=(0, 0, None, None))(p, q, c, r))
  t = np.clip(np.sum((c - p) * (q - p), 1) / np.sum((q - p) ** 2, 1), 0, 1)
  want = np.linalg.norm(p + t[:, None] * (q - p) - c, axis=1) <= r
  assert (got == want).mean() >= 0.998
  ang = rng.uniform(-np.pi, np.pi, 500)
  u = np.stack([np.cos(ang), np.sin(ang)], 1)
  d = np.asarray(jax.vmap(sensing.ray_circle, in_axes=(0, 0, None, None))(p, u, c, r))
  b = np.sum((p - c) * u, 1)
  disc = b**2 - (np.sum((p - c) ** 2, 1) - r * r)
  s = -b - np.sqrt(np.maximum(disc, 0))
  inside = np.linalg.norm(p - c, axis=1) <= r
  ref = np.where(inside, 0.0, np.where((disc >= 0) & (s >= 0), s, sensing.INF))
  np.testing.assert_allclose(d, ref, atol=1e-5)


def test_point_polygon_distance_matches_numpy():
  rng = np.random.default_rng(3)
  verts = shapes.object_polygon("pentagon", 0.5)
  pts = rng.uniform(-0.6, 0.6, (300, 2))
  got = np.asarray(jax.vmap(sensing.point_polygon_distance, in_axes=(0, None))(pts, verts))
  for pt, g in zip(pts, got, strict=True):
    if _np_inside(pt, verts):
      assert g == 0.0
    else:
      e = np.roll(verts, -1, 0) - verts
      t = np.clip(np.sum((pt - verts) * e, 1) / np.sum(e * e, 1), 0, 1)
      assert g == pytest.approx(
        np.min(np.linalg.norm(verts + t[:, None] * e - pt, axis=1)), abs=1e-5
      )


def test_ray_box_inside_matches_walls():
  o = np.array([0.5, -0.2])
  for ang, want in [(0.0, 1.5), (np.pi / 2, 1.45), (np.pi, 2.5), (-np.pi / 2, 1.05)]:
    u = np.array([np.cos(ang), np.sin(ang)])
    assert float(sensing.ray_box_inside(o, u, 2.0, 1.25)) == pytest.approx(want, abs=1e-5)


@pytest.mark.parametrize("shape", ["circle", *POLYGONS])
def test_goal_occlusion_of_observe_matches_numpy(shape):
  """observe()'s goal line of sight, for every shape, against the NumPy reference."""
  s = config.make(n_robots=30, object_shape=shape)
  st = params.static_of(s, 30)
  p = params.to_device(params.params_of(s))
  rng = np.random.default_rng(7)
  robots = np.c_[rng.uniform(-2, 2, (30, 2)), rng.uniform(-np.pi, np.pi, 30)]
  robots[:10, 0] = rng.uniform(-2.0, -1.6, 10)  # some behind the object
  robots[:10, 1] = rng.uniform(-0.2, 0.2, 10)
  obj = np.array([-1.25, 0.05, 0.3])
  obs = jax.jit(lambda r, o: controller.observe(p, st, r, o))(robots, obj)
  if shape == "circle":
    t = np.clip(
      np.sum((obj[:2] - robots[:, :2]) * (np.array(s.goal_pos) - robots[:, :2]), 1)
      / np.sum((np.array(s.goal_pos) - robots[:, :2]) ** 2, 1),
      0,
      1,
    )
    foot = robots[:, :2] + t[:, None] * (np.array(s.goal_pos) - robots[:, :2])
    want = np.linalg.norm(foot - obj[:2], axis=1) <= s.object_radius_m
  else:
    verts = np.asarray(sensing.polygon_world(p.object_polygon_m, jnp.asarray(obj)))
    want = np.array([np_segment_hits_polygon(r[:2], np.array(s.goal_pos), verts) for r in robots])
  np.testing.assert_array_equal(np.asarray(obs.goal_occluded), want)
  assert want[:10].sum() >= 5  # the robots behind the object are mostly in its shadow


def test_inactive_slots_do_not_sense_or_get_sensed():
  s = config.make(n_robots=2)
  st = params.static_of(s, 4)
  p = params.to_device(params.params_of(s))
  robots = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, np.pi], [0.1, 0.0, 0.0], [-1.5, 0.0, 0.0]])
  obs = controller.observe(p, st, jnp.asarray(robots), jnp.array([-1.25, 0.0, 0.0]))
  assert not bool(obs.goal_occluded[3]) and not bool(obs.sees_object[3])
  # Robot 0 faces slot 2, 0.1 m ahead, but slot 2 is inactive: no obstacle.
  assert float(obs.obstacle_dist[0, 1]) > 0.3


def test_camera_cone():
  f = jax.jit(sensing.in_camera_cone)
  half = np.radians(28)
  assert f(jnp.zeros(2), 0.0, jnp.array([1.0, 0.0]), 0.2, 1.2, half)
  assert not f(jnp.zeros(2), np.pi, jnp.array([1.0, 0.0]), 0.2, 1.2, half)
  assert not f(jnp.zeros(2), 0.0, jnp.array([1.5, 0.0]), 0.2, 1.2, half)  # 1.3 m to its edge
  assert f(jnp.zeros(2), 0.0, jnp.array([1.3, 0.0]), 0.2, 1.2, half)
  # 40 deg off axis, but its edge pokes into the 28 deg cone.
  assert f(jnp.zeros(2), 0.0, 0.6 * jnp.array([np.cos(0.7), np.sin(0.7)]), 0.2, 1.2, half)


def _np_ray_circle(o, u, c, r):
  """Reference: the nearer root of |o + s u - c| = r with s >= 0 (0 when o is inside)."""
  oc = o - c
  if oc @ oc <= r * r:
    return 0.0
  b = oc @ u
  disc = b * b - (oc @ oc - r * r)
  if disc < 0 or -b - np.sqrt(disc) < 0:
    return np.inf
  return -b - np.sqrt(disc)


@pytest.mark.parametrize("layout", config.PROXIMITY_LAYOUTS)
def test_proximity_layout_rays_read_the_object_and_walls_as_numpy_does(layout):
  """Each ray of the layout, at its bearing, reads the object (and, separately, walls) at the
  NumPy ray-circle distance beyond the body. An object 2 cm off the robot's left side is read
  by the e-puck's side sensor and by no ray ahead within range; the three front rays do not
  read it."""
  assert set(params.RAY_LAYOUTS) == set(config.PROXIMITY_LAYOUTS)
  s = config.make(n_robots=1, proximity_layout=layout)
  st = params.static_of(s, 1)
  assert st.ray_angles == params.RAY_LAYOUTS[layout]
  p = params.to_device(params.params_of(s))
  r_obj, r_rob = s.object_radius_m, s.robot_radius_m
  obj = np.array([-1.25, 0.0])
  heading = 0.3
  left = np.array([-np.sin(heading), np.cos(heading)])
  robot_xy = obj - left * (r_obj + r_rob + 0.02)  # the object on its left, 2 cm from the body
  pose = np.r_[robot_xy, heading]
  obs = controller.observe(p, st, jnp.asarray(pose[None], jnp.float32), jnp.r_[obj, 0.0])
  want = []
  for a in st.ray_angles:
    u = np.array([np.cos(heading + a), np.sin(heading + a)])
    want.append(_np_ray_circle(robot_xy, u, obj, r_obj) - r_rob)
  got = np.asarray(obs.object_dist[0], np.float64)
  want = np.array(want)
  hit = np.isfinite(want)
  np.testing.assert_allclose(got[hit], want[hit], atol=1e-5)
  assert np.all(got[~hit] >= sensing.INF - 1)
  near, ahead = float(obs.object_near_m()[0]), float(obs.object_ahead_m()[0])
  in_range = s.proximity_range_m
  if layout == "epuck8":
    assert near == pytest.approx(0.02, abs=1e-5)  # ps5, at +90 deg, faces the object
    assert ahead > in_range  # ps6 (49 deg) sees it only beyond the IR's range
  else:
    assert near > in_range and ahead > in_range
  # Walls: every ray reads the arena's box at the NumPy distance.
  for a, d in zip(st.ray_angles, np.asarray(obs.obstacle_dist[0], np.float64), strict=True):
    u = np.array([np.cos(heading + a), np.sin(heading + a)])
    lim = np.array([s.arena_width_m / 2, s.arena_height_m / 2])
    t = np.where(u > 0, (lim - robot_xy) / np.where(u > 0, u, 1), (-lim - robot_xy) / u)
    assert d == pytest.approx(t.min() - r_rob, abs=1e-5)


def test_obstacle_sides_are_the_rays_ahead_on_each_side():
  """Avoidance reads the rays within 60 deg of the heading: for front3 the +0.4 rad ray is its
  left and the -0.4 rad ray its right (the centre ray neither); epuck8's side and rear rays
  never count as ahead."""
  d = np.arange(8, dtype=np.float32)[None] + 1.0
  e8 = controller.Obs(
    goal_occluded=jnp.zeros(1, bool),
    sees_object=jnp.zeros(1, bool),
    object_xy=jnp.zeros((1, 2)),
    obstacle_dist=jnp.asarray(d),
    object_dist=jnp.asarray(d[:, ::-1]),
    ray_angles=params.RAY_LAYOUTS["epuck8"],
  )
  # ps0..ps7 hold 1..8: ahead are ps0, ps1 (right) and ps6, ps7 (left).
  left, right = e8.obstacle_sides_m()
  assert (float(left[0]), float(right[0])) == (7.0, 1.0)
  assert float(e8.obstacle_ahead_m()[0]) == 1.0
  assert float(e8.object_ahead_m()[0]) == 1.0  # object_dist reversed: ps7 holds 1
  assert float(e8.object_near_m()[0]) == 1.0
  f3 = controller.Obs(
    goal_occluded=jnp.zeros(1, bool),
    sees_object=jnp.zeros(1, bool),
    object_xy=jnp.zeros((1, 2)),
    obstacle_dist=jnp.array([[3.0, 1.0, 2.0]]),
    object_dist=jnp.array([[3.0, 1.0, 2.0]]),
  )
  left, right = f3.obstacle_sides_m()
  assert (float(left[0]), float(right[0])) == (2.0, 3.0)
  assert float(f3.obstacle_ahead_m()[0]) == 1.0


@pytest.mark.parametrize("shape", POLYGONS)
def test_nearest_on_polygon_matches_numpy(shape):
  """The nearest boundary point: on the boundary, at point_polygon_distance from p (outside),
  and no farther than a dense NumPy sampling of the edges."""
  rng = np.random.default_rng(7 + len(shape))
  verts = shapes.object_polygon(shape, 0.4)
  f = jax.jit(jax.vmap(sensing.nearest_on_polygon, in_axes=(0, None)))
  pts = rng.uniform(-0.6, 0.6, (300, 2))
  got = np.asarray(f(jnp.asarray(pts, jnp.float32), jnp.asarray(verts, jnp.float32)))
  t = np.linspace(0.0, 1.0, 2001)[:, None]
  dense = np.concatenate(
    [a + t * (b - a) for a, b in zip(verts, np.roll(verts, -1, 0), strict=True)]
  )
  for p, q in zip(pts, got, strict=True):
    d_ref = np.min(np.linalg.norm(dense - p, axis=1))
    assert np.linalg.norm(q - p) == pytest.approx(d_ref, abs=2e-4)
    assert np.min(np.linalg.norm(dense - q, axis=1)) < 2e-4  # q lies on the boundary
