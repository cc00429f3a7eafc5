"""How the object rests on the floor (``object_floor_support``), against hand-derived results.

A rigid prism on a floor with Coulomb friction mu starts to turn about its centre of mass under
a pure torque tau > mu m g r_bar, where r_bar is the mean distance of its footprint from the
centroid if its weight presses uniformly. MuJoCo's convex-plane contact holds the object up at
the corners of its base instead (3 rim points for a cylinder), which resists turning more.
"""

import math
import pathlib

import mujoco
import numpy as np
import pytest
from matplotlib.path import Path
from test_physics import _settled

from mjx_swarm import config, scene, shapes

G = 9.81
# The Table I objects (sweeps/table1.toml) and two regular ones.
OBJECTS = {
  "circle": dict(object_size_m=0.40, object_height_m=0.10, object_density_kg_m2=1.76662),
  "scalene_triangle": dict(object_size_m=0.8544004, object_height_m=0.14, object_density_kg_m2=3.2),
  "rectangle": dict(
    object_size_m=0.6003749,
    object_aspect=0.2307692,
    object_height_m=0.065,
    object_density_kg_m2=2.02596,
  ),
  "square": dict(object_size_m=0.5),
  "pentagon": dict(object_size_m=0.5),
}
# How much more the corners resist turning than a uniform pressure (config.object_floor_support)
CORNER_RATIOS = {"circle": 1.3, "scalene_triangle": 2.1, "rectangle": 1.9}


def _scenario(shape, support):
  return config.make(
    n_robots=1,
    object_shape=shape,
    controller="chen2015",
    object_floor_support=support,
    **OBJECTS[shape],
  )


def _footprint(s) -> np.ndarray:
  if s.object_shape == "circle":
    a = np.linspace(0.0, 2.0 * np.pi, 4000, endpoint=False)
    return s.object_radius_m * np.stack([np.cos(a), np.sin(a)], 1)
  return np.asarray(
    shapes.object_polygon(s.object_shape, s.object_size_m, s.object_aspect, s.shape_vertices)
  )


def _mean_radius(s) -> float:
  """r_bar of the footprint about its centroid: 2R/3 for a disc, else quadrature on a grid."""
  if s.object_shape == "circle":
    return 2.0 * s.object_radius_m / 3.0
  poly = _footprint(s)
  lo, hi = poly.min(0), poly.max(0)
  xs, ys = (np.linspace(a, b, 800) for a, b in zip(lo, hi, strict=True))
  g = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)
  g = g[Path(poly).contains_points(g)]
  return float(np.hypot(*(g - g.mean(0)).T).mean())


def _turns(m, d0, tau: float) -> bool:
  """Whether a pure torque tau about z turns the settled object by over 1 mrad in 2 s."""
  obj = m.body("object").id
  d = mujoco.MjData(m)
  d.qpos[:], d.qvel[:] = d0.qpos, 0.0
  for _ in range(200):
    d.xfrc_applied[obj, 5] = tau
    mujoco.mj_step(m, d)
    if abs(2.0 * math.atan2(d.qpos[-1], d.qpos[-4])) > 1e-3:
      return True
  return False


def _turning_torque(s) -> float:
  """The smallest pure torque that turns the object, by bisection to 0.1 %."""
  m, d = _settled(s, steps=100)
  lo, hi = 0.0, 2.0 * s.object_friction * s.object_mass_kg * G * s.object_radius_m
  assert _turns(m, d, hi)
  while hi - lo > 1e-3 * hi:
    mid = 0.5 * (lo + hi)
    lo, hi = (lo, mid) if _turns(m, d, mid) else (mid, hi)
  return hi


@pytest.mark.parametrize("shape", list(OBJECTS))
def test_support_points_spread_over_the_footprint(shape):
  s = _scenario(shape, "uniform")
  p = scene.floor_support_points(s)
  assert p.shape == (config.FLOOR_FEET, 2)
  np.testing.assert_allclose(p.mean(0), 0.0, atol=1e-12)  # under the centre of mass
  # Each foot's sphere lies inside the footprint.
  inner = _footprint(s) * (1.0 - 1e-9)
  if shape == "circle":
    assert np.all(np.hypot(*p.T) <= s.object_radius_m - scene.FOOT_RADIUS_M + 1e-9)
  else:
    assert np.all(Path(inner).contains_points(p))
    e = np.roll(inner, -1, 0) - inner
    dist = (
      e[None, :, 0] * (p[:, None, 1] - inner[None, :, 1])
      - e[None, :, 1] * (p[:, None, 0] - inner[None, :, 0])
    ) / np.hypot(*e.T)
    assert dist.min() >= scene.FOOT_RADIUS_M - 1e-6
  # Their mean distance from the centroid is the footprint's, to 5 %.
  assert np.hypot(*p.T).mean() == pytest.approx(_mean_radius(s), rel=0.05)


@pytest.mark.parametrize("shape", ["circle", "scalene_triangle", "rectangle"])
def test_uniform_support_bears_equal_loads_and_keeps_coulomb_sliding(shape):
  """Each of the FLOOR_FEET contacts bears m g / FLOOR_FEET, so a push below mu m g moves
  nothing and one above it accelerates the object at (F - mu m g) / m, as with the corners."""
  s = _scenario(shape, "uniform")
  m, d = _settled(s, steps=100)
  loads = []
  f6 = np.zeros(6)
  for i in range(d.ncon):
    names = {m.geom(d.contact[i].geom1).name, m.geom(d.contact[i].geom2).name}
    if "floor" in names:
      assert any(n.startswith("foot") for n in names)  # the base itself never touches
      mujoco.mj_contactForce(m, d, i, f6)
      loads.append(f6[0])
  mg = s.object_mass_kg * G
  assert len(loads) == config.FLOOR_FEET
  np.testing.assert_allclose(loads, mg / config.FLOOR_FEET, rtol=0.01)

  obj = m.body("object").id
  mu_mg = s.object_friction * mg
  for k, moved in ((0.9, False), (1.2, True)):
    d2 = mujoco.MjData(m)
    d2.qpos[:], d2.qvel[:] = d.qpos, 0.0
    d2.xfrc_applied[obj, 0] = k * mu_mg
    p0 = d.xpos[obj, 0]
    for _ in range(100):  # 1 s
      mujoco.mj_step(m, d2)
    disp = d2.xpos[obj, 0] - p0
    if moved:
      assert disp == pytest.approx(0.5 * (k - 1.0) * mu_mg / s.object_mass_kg, rel=0.05)
    else:
      assert abs(disp) < 1e-3


@pytest.mark.parametrize("shape", ["circle", "scalene_triangle", "rectangle"])
def test_torque_that_turns_the_object(shape):
  """Uniform support: the turning torque is mu m g r_bar (to 5 %, the feet's sampling). The
  corners: it is the ratio quoted in config's object_floor_support source times that."""
  uniform = _scenario(shape, "uniform")
  expected = uniform.object_friction * uniform.object_mass_kg * G * _mean_radius(uniform)
  assert _turning_torque(uniform) == pytest.approx(expected, rel=0.05)
  ratio = _turning_torque(_scenario(shape, "corners")) / expected
  assert round(ratio, 1) == CORNER_RATIOS[shape]
  quoted = config.FIELDS["object_floor_support"].metadata["source"]
  name = {"circle": "circle", "scalene_triangle": "Table I triangle"}.get(
    shape, "Table I rectangle"
  )
  assert f"{CORNER_RATIOS[shape]}x ({name})" in quoted
  readme = " ".join(
    (pathlib.Path(__file__).parents[1] / "README.md").read_text(encoding="utf-8").split()
  )
  assert f"{CORNER_RATIOS[shape]}× ({name})" in readme


def _spin_up(s, tau: float, seconds: float = 0.5) -> float:
  """The measured turn rate after ``seconds`` of a pure torque, over the rigid-body Coulomb rate
  (tau - tau_turn) t / I_zz, tau_turn the measured turning torque."""
  m, d = _settled(s, steps=100)
  obj = m.body("object").id
  rot = np.zeros(9)
  mujoco.mju_quat2Mat(rot, m.body_iquat[obj])
  rot = rot.reshape(3, 3)
  izz = (rot @ np.diag(m.body_inertia[obj]) @ rot.T)[2, 2]
  threshold = _turning_torque(s)
  d.xfrc_applied[obj, 5] = tau
  for _ in range(round(seconds / s.dt_s)):
    mujoco.mj_step(m, d)
  return d.qvel[-1] / ((tau - threshold) * seconds / izz)


SPIN_UP = {"corners": (0.91, 0.94), "uniform": (0.29, 0.48)}  # at 1.5 and 2x the turning torque


@pytest.mark.parametrize("support", ["corners", "uniform"])
def test_spin_up_above_the_turning_torque(support):
  """Above its turning torque the Table I triangle spins up at (tau - tau_turn) / I_zz if the
  floor's friction is Coulomb's. On its corners it does, to within 10 %; on 24 feet it rocks as
  it turns (stick-slip near the threshold), and spins up at only the fractions the README
  quotes. So 'uniform' gets the torque that starts a turn right, and not the turn's rate."""
  s = _scenario("scalene_triangle", support)
  threshold = _turning_torque(s)
  got = [_spin_up(s, k * threshold) for k in (1.5, 2.0)]
  np.testing.assert_allclose(got, SPIN_UP[support], atol=0.006)
  readme = " ".join((pathlib.Path(__file__).parents[1] / "README.md").read_text("utf-8").split())
  pct = " and ".join(f"{100 * x:.0f} %" for x in SPIN_UP[support])
  assert pct in readme


def test_corners_is_the_default_and_uniform_its_own_compile_group():
  s = config.make()
  assert s.object_floor_support == "corners"
  xml = scene.build_xml(s, s.n_robots)
  assert '<pair geom1="floor" geom2="object"' in xml and "foot0" not in xml
  u = config.make(object_floor_support="uniform")
  assert u.static_key() != s.static_key()
  xml = scene.build_xml(u, u.n_robots)
  assert '<pair geom1="floor" geom2="object"' not in xml
  assert xml.count('<pair geom1="floor" geom2="foot') == config.FLOOR_FEET
  assert config.contact_budget(u, 20) == config.contact_budget(s, 20) + config.FLOOR_FEET
  with pytest.raises(config.ScenarioError, match="object_floor_support"):
    config.make(object_floor_support="grid")
