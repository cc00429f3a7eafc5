"""mjx_swarm.crowd: contact forces on the object, attributed to the behaviour of the robot."""

import mujoco
import numpy as np
import pytest
from conftest import BEHIND, TINY, TRANSPORT

from mjx_swarm import config, crowd, rollout


def _model_and_data(s):
  prep = rollout.prepare([s], [rollout.trial_seed(0, 0, 0)])
  m = prep.models[0]
  d = mujoco.MjData(m)
  d.qpos[:] = prep.qpos0[0]
  return m, d


def test_contact_forces_on_the_object_sum_to_its_external_force():
  """Sign and frame: the forces `contact_forces_on` gives add up to MuJoCo's own cfrc_ext
  (the contact forces on the body, in world axes) mid-trial, floor and robots included."""
  s = config.make(controller="chen2015", **{**TRANSPORT, **BEHIND})
  prep = rollout.prepare([s], [rollout.trial_seed(0, 0, 0)])
  st = rollout.MujocoStepper(prep)
  m = prep.models[0]
  d = mujoco.MjData(m)
  obj = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")
  robots = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"robot{i}") for i in range(3)}
  for _ in range(100):  # to the first control step with a robot at the object (10 s at most)
    st.advance()
    st.batch.get_data(0, d)
    d.ctrl[:] = st.ctrl[0]
    mujoco.mj_forward(m, d)
    forces = crowd.contact_forces_on(m, d, obj)
    if any(other in robots for other, _ in forces):
      break
  assert any(other in robots for other, _ in forces)
  mujoco.mj_rnePostConstraint(m, d)
  np.testing.assert_allclose(sum(f for _, f in forces), d.cfrc_ext[obj, 3:], atol=1e-9)


def test_a_robot_pressed_into_the_object_from_behind_pushes_it_towards_the_goal():
  """By hand: robot 0 overlapping the object's -x side by 2 mm pushes it along +x, and the
  force on the robot is equal and opposite."""
  s = config.make(controller="chen2015", **TINY)
  m, d = _model_and_data(s)
  ox, oy = s.object_start
  gap = s.object_size_m / 2 + s.robot_radius_m - 0.002
  d.qpos[0:3] = (ox - gap, oy, 0.0)
  mujoco.mj_forward(m, d)
  obj = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")
  r0 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "robot0")
  on_obj = [f for other, f in crowd.contact_forces_on(m, d, obj) if other == r0]
  on_robot = [f for other, f in crowd.contact_forces_on(m, d, r0) if other == obj]
  assert len(on_obj) == 1 and len(on_robot) == 1
  assert on_obj[0][0] > 0 and abs(on_obj[0][1]) < 1e-6 * abs(on_obj[0][0])
  np.testing.assert_allclose(on_obj[0], -on_robot[0], atol=1e-12)


def test_robots_started_behind_the_object_move_it_by_pushing():
  """chen2015 robots that start with the goal hidden behind the object push it at once: the
  x-impulse on it comes from push_to_goal and is towards the goal, and the object moves +x."""
  s = config.make(controller="chen2015", **{**TRANSPORT, **BEHIND})
  r = crowd.impulses(s, n_arenas=2, seconds=6.0)
  push = crowd.BEHAVIOURS.index("push_to_goal")
  assert r["seconds"] == 6.0
  assert r["object_ns"][push] > 0.2  # N s over 6 s: the push force is 0.25 N per robot
  assert r["object_ns"][push] > 5 * np.abs(np.delete(r["object_ns"], push)).sum()
  assert r["touching_s"][push] > 0.5 * r["touching_s"].sum()
  assert np.all(r["object_x"] > s.object_start[0] + 0.02)
  np.testing.assert_allclose(r["share"].sum(), 1.0)


def test_impulses_are_deterministic():
  s = config.make(controller="chen2015", **TINY)
  a, b = (crowd.impulses(s, n_arenas=1, seconds=3.0) for _ in range(2))
  for k in a:
    np.testing.assert_array_equal(a[k], b[k])


def test_table_has_a_row_per_count_variant_and_behaviour():
  """crowd.csv's rows: every (robot count, variant) has its 5 behaviours, whose time shares add
  up to 1, and its numbers are those `impulses` gives for the same scenario."""
  small = {k: v for k, v in TINY.items() if k != "n_robots"}
  t = crowd.table([2, 3], 1, 2.0, ["", "chen_approach_avoid=true"], controller="chen2015", **small)
  assert len(t) == 2 * 2 * len(crowd.BEHAVIOURS)
  assert set(t.variant) == {"defaults", "chen_approach_avoid=true"}
  np.testing.assert_allclose(t.groupby(["n_robots", "variant"]).time_share.sum(), 1.0)
  r = crowd.impulses(config.make(controller="chen2015", n_robots=3, **small), 1, 2.0)
  row = t[(t.n_robots == 3) & (t.variant == "defaults")]
  np.testing.assert_array_equal(row.object_impulse_x_ns, r["object_ns"])
  np.testing.assert_array_equal(row.relayed_impulse_x_ns, r["relayed_ns"])


def test_a_variant_that_is_not_a_scenario_variable_is_refused():
  assert crowd.variant_values("") == {}
  assert crowd.variant_values("chen_approach_avoid=true circle_band_m=0.05") == {
    "chen_approach_avoid": True,
    "circle_band_m": 0.05,
  }
  with pytest.raises(SystemExit, match="n_robots is set by --robots"):
    crowd.variant_values("n_robots=5")
  with pytest.raises(SystemExit, match="controller is set by --controller"):
    crowd.variant_values("controller=seed")
  with pytest.raises(SystemExit, match="'speed=2' is not NAME=VALUE"):
    crowd.variant_values("speed=2")
