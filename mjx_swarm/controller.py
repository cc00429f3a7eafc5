"""The occlusion-based transport controllers, in pure JAX, for one arena.

A controller sees only each robot's own sensors and memory: no communication, no global
knowledge. ``observe`` turns the physical state into per-robot sensor readings; a policy turns
readings and memory into wheel commands and the robot's active behaviour.

The ``seed`` policy is the dissertation's subsumption stack, highest priority first:
  1. push_to_goal     goal occluded by the object: head for the goal, pushing the object
  2. approach_object  object known (seen, or remembered while ``object_memory`` is on and it is
                      within ``lost_distance``) but farther than ``circle_distance``: head for it
  3. circle_object    object known and close: go round it, with the trajectory check (4.4.2)
  4. avoid_obstacle   wall, robot or goal ahead: large turn away
  5. random_walk      forward with a small random turn (version 3)
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from mjx_swarm import config, sensing
from mjx_swarm import params as params_lib

PUSH_TO_GOAL, APPROACH_OBJECT, CIRCLE_OBJECT, AVOID_OBSTACLE, RANDOM_WALK = range(5)
BEHAVIOURS = ("push_to_goal", "approach_object", "circle_object", "avoid_obstacle",
              "random_walk")
# Colours of the dissertation's interface: red searching, yellow object found but goal visible,
# green goal occluded and pushing.
BEHAVIOUR_COLOURS = {
    "push_to_goal": (40, 170, 60),
    "approach_object": (230, 200, 30),
    "circle_object": (230, 200, 30),
    "avoid_obstacle": (210, 40, 40),
    "random_walk": (210, 40, 40),
}


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ControllerState:
  """Per-robot memory of one arena."""

  behaviour: jax.Array  # (n_robots,) int32, index into BEHAVIOURS
  mem_xy: jax.Array  # (n_robots, 2) m, last seen object position
  has_mem: jax.Array  # (n_robots,) bool, object found and not lost
  turn_dir: jax.Array  # (n_robots,) float32, +1 left / -1 right, kept while a turn lasts
  timer: jax.Array  # (n_robots,) s, chen2015: time at the object (>= 0) or rest left (< 0)
  key: jax.Array  # PRNG key of this arena
  fail_t: jax.Array  # (n_robots,) s, when the robot fails (inf: never)
  failed: jax.Array  # (n_robots,) bool, the robot has failed
  fail_pose: jax.Array  # (n_robots, 3) pose at the failure (where a stopped robot stays)


# Streams derived from the arena's key by fold_in: they never change the key's own sequence
# (the random walk's), so a mechanism that is off leaves every other draw as it was.
FAULT_STREAM, NOISE_STREAM = 9001, 9002
STOP, SENSING = 0, 1  # indices into config.FAULT_KINDS


def init_state(n_slots: int, key: jax.Array, p: params_lib.Params | None = None
               ) -> ControllerState:
  """Initial memory of every slot; with ``p``, which robots fail and when (from ``key``)."""
  fail_t = jnp.full((n_slots,), jnp.inf, jnp.float32)
  if p is not None:
    fail_t = fault_times(p, n_slots, key)
  return ControllerState(
      behaviour=jnp.full((n_slots,), RANDOM_WALK, jnp.int32),
      mem_xy=jnp.zeros((n_slots, 2), jnp.float32),
      has_mem=jnp.zeros((n_slots,), bool),
      turn_dir=jnp.ones((n_slots,), jnp.float32),
      timer=jnp.zeros((n_slots,), jnp.float32),
      key=key,
      fail_t=fail_t,
      failed=jnp.zeros((n_slots,), bool),
      fail_pose=jnp.zeros((n_slots, 3), jnp.float32))


def fault_times(p: params_lib.Params, n_slots: int, key: jax.Array) -> jax.Array:
  """(n_slots,) [s] failure time of each slot: inf for robots that never fail.

  round(fault_fraction x n_active) active robots, drawn at random, fail at uniform times in
  [fault_time, fault_time + fault_spread]. Parked (inactive) slots never fail.
  """
  k_pick, k_time = jax.random.split(jax.random.fold_in(key, FAULT_STREAM))
  active = jnp.arange(n_slots) < p.n_active
  u = jnp.where(active, jax.random.uniform(k_pick, (n_slots,)), 2.0)
  rank = jnp.argsort(jnp.argsort(u))
  n_fail = jnp.floor(p.fault_fraction * p.n_active + 0.5).astype(jnp.int32)
  chosen = active & (rank < n_fail)
  t = p.fault_time + jax.random.uniform(k_time, (n_slots,)) * p.fault_spread
  return jnp.where(chosen, t, jnp.inf).astype(jnp.float32)


def update_faults(cs: ControllerState, robot_pose: jax.Array, t: jax.Array) -> ControllerState:
  """Robots whose failure time has come fail, and remember where (a failure is permanent)."""
  failed = cs.failed | (t >= cs.fail_t)
  fresh = failed & ~cs.failed
  fail_pose = jnp.where(fresh[:, None], robot_pose, cs.fail_pose)
  return dataclasses.replace(cs, failed=failed, fail_pose=fail_pose)


def stopped(p: params_lib.Params, cs: ControllerState) -> jax.Array:
  """(n_robots,) bool: failed robots of kind stop, held in place by the physics."""
  return cs.failed & (p.fault_kind == STOP)


def blind(p: params_lib.Params, cs: ControllerState, obs: Obs, robot_pose: jax.Array) -> Obs:
  """Sensing faults: a failed robot's sensors read nothing (no goal, object or obstacle)."""
  off = cs.failed & (p.fault_kind == SENSING)
  far = robot_pose[:, :2] + jnp.array([sensing.INF, 0.0])  # an object too far to be near
  return Obs(goal_occluded=obs.goal_occluded & ~off, sees_object=obs.sees_object & ~off,
             object_xy=jnp.where(off[:, None], far, obs.object_xy),
             obstacle_dist=jnp.where(off[:, None], sensing.INF, obs.obstacle_dist),
             object_dist=jnp.where(off[:, None], sensing.INF, obs.object_dist))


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
  occluded = jnp.where(obs.goal_occluded, u >= p.noise_false_visible,
                       u < p.noise_false_occluded)
  sees = obs.sees_object & (jax.random.uniform(k_cam, (n,)) >= p.noise_camera_miss)
  d = obs.object_xy - robot_pose[:, :2]
  bearing = d / jnp.maximum(jnp.linalg.norm(d, axis=1, keepdims=True), 1e-9)
  object_xy = obs.object_xy + bearing * (p.noise_camera_range
                                         * jax.random.normal(k_rng, (n, 1)))

  def prox(dist, k):
    err = p.noise_proximity * jax.random.normal(k, dist.shape)
    return jnp.where(dist >= 0.5 * sensing.INF, dist, dist + err)

  return Obs(goal_occluded=occluded, sees_object=sees, object_xy=object_xy,
             obstacle_dist=prox(obs.obstacle_dist, k_obs),
             object_dist=prox(obs.object_dist, k_obj))


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Obs:
  """Per-robot sensor readings (n_robots leading axis)."""

  goal_occluded: jax.Array  # bool, the object blocks the line of sight to the goal
  sees_object: jax.Array  # bool, the object is in the camera cone
  object_xy: jax.Array  # (2,) m, object position as seen (valid when sees_object)
  obstacle_dist: jax.Array  # (n_rays,) m, wall, robot, goal, obstacle per ray (INF: none)
  object_dist: jax.Array  # (n_rays,) m, object along each front ray (INF: none)


def object_verts_world(p: params_lib.Params, obj_pose: jax.Array) -> jax.Array:
  return sensing.polygon_world(p.obj_verts, obj_pose)


def observe(p: params_lib.Params, static: params_lib.Static, robot_pose: jax.Array,
            obj_pose: jax.Array) -> Obs:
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
  active = jnp.arange(n) < p.n_active
  verts = object_verts_world(p, obj_pose)
  ray_angles = jnp.asarray(params_lib.RAY_ANGLES)

  def hits_object_segment(a, b):
    if static.is_circle:
      return sensing.segment_hits_circle(a, b, obj_pose[:2], p.obj_radius)
    return sensing.segment_hits_polygon(a, b, verts)

  def ray_object(o, u):
    if static.is_circle:
      return sensing.ray_circle(o, u, obj_pose[:2], p.obj_radius)
    return sensing.ray_polygon(o, u, verts)

  def one(i, pose):
    xy, th = pose[:2], pose[2]
    occluded = hits_object_segment(xy, p.goal_xy)
    if static.n_obstacles:  # obstacles hide the goal too
      occluded = occluded | jnp.any(jax.vmap(
          lambda v: sensing.segment_hits_polygon(xy, p.goal_xy, v))(p.obstacle_verts))
    sees = sensing.in_camera_cone(xy, th, obj_pose[:2], p.obj_radius, p.camera_range,
                                  p.half_fov)

    def ray(a):
      u = jnp.array([jnp.cos(th + a), jnp.sin(th + a)])
      wall = sensing.ray_box_inside(xy, u, p.half_w, p.half_h)
      d_rob = jax.vmap(lambda c: sensing.ray_circle(xy, u, c, p.robot_radius))(robot_pose[:, :2])
      d_rob = jnp.where(active & (jnp.arange(n) != i), d_rob, sensing.INF)
      goal = sensing.ray_circle(xy, u, p.goal_xy, p.goal_radius)
      near = jnp.minimum(jnp.minimum(wall, jnp.min(d_rob)), goal)
      if static.n_obstacles:
        near = jnp.minimum(near, jnp.min(jax.vmap(
            lambda v: sensing.ray_polygon(xy, u, v))(p.obstacle_verts)))
      return near, ray_object(xy, u)

    obstacle, obj = jax.vmap(ray)(ray_angles)
    # Readings are distances beyond the robot's own body.
    return occluded, sees, obstacle - p.robot_radius, obj - p.robot_radius

  occ, sees, obstacle, obj = jax.vmap(one)(jnp.arange(n), robot_pose)
  return Obs(goal_occluded=occ & active, sees_object=sees & active,
             object_xy=jnp.broadcast_to(obj_pose[:2], (n, 2)),
             obstacle_dist=obstacle, object_dist=obj)


def wheel_command(p: params_lib.Params, v: jax.Array, w: jax.Array):
  """Limits (forward speed, turn rate) to what two wheels of speed <= max_speed can do.

  Turning has priority: the turn rate is kept and forward speed gives way.

  Returns:
    (v [m/s], w [rad/s]) arrays of the same shape as the inputs.
  """
  half = 0.5 * p.wheel_base
  w = jnp.clip(w, -p.max_speed / half, p.max_speed / half)
  v_room = p.max_speed - jnp.abs(w) * half
  return jnp.clip(v, -v_room, v_room), w


def _towards(p, pose, target):
  d = target - pose[:, :2]
  err = sensing.angle_wrap(jnp.arctan2(d[:, 1], d[:, 0]) - pose[:, 2])
  return p.heading_gain * err


def _avoid_direction(obs: Obs, cs: ControllerState):
  """Turn away from the nearer side; kept while the avoidance lasts (no dithering in corners)."""
  left, right = obs.obstacle_dist[:, -1], obs.obstacle_dist[:, 0]
  fresh = jnp.where(left < right, -1.0, 1.0)
  return jnp.where(cs.behaviour == AVOID_OBSTACLE, cs.turn_dir, fresh)


def _circle_turn(p: params_lib.Params, robot_pose: jax.Array, centre: jax.Array,
                 obs: Obs) -> jax.Array:
  """Turn rate that moves a robot around the object's extent (section 4.4.2).

  Follows the tangent of the object's swept circle in the current sense of travel, steering to
  hold the gap at half circle_distance; the trajectory check turns the robot back when its
  heading, followed for `lookahead`, would take it beyond circle_distance + band; an object
  right ahead turns it away.
  """
  xy, th = robot_pose[:, :2], robot_pose[:, 2]
  heading = jnp.stack([jnp.cos(th), jnp.sin(th)], axis=1)
  radial = xy - centre
  dist = jnp.maximum(jnp.linalg.norm(radial, axis=1, keepdims=True), 1e-6)
  r_hat = radial / dist
  gap = dist[:, 0] - p.obj_radius
  tangent = jnp.stack([-r_hat[:, 1], r_hat[:, 0]], axis=1)
  sense = jnp.where(jnp.sum(tangent * heading, axis=1) >= 0, 1.0, -1.0)[:, None]
  hold = 0.5 * p.circle_distance
  predicted = xy + heading * p.max_speed * p.lookahead
  predicted_gap = jnp.linalg.norm(centre - predicted, axis=1) - p.obj_radius
  correction = jnp.clip((gap - hold) / jnp.maximum(hold, 1e-3), -1.0, 1.0)
  correction = jnp.where(predicted_gap > p.circle_distance + p.circle_band, 1.0, correction)
  desired = sense * tangent - correction[:, None] * r_hat
  w = p.heading_gain * sensing.angle_wrap(jnp.arctan2(desired[:, 1], desired[:, 0]) - th)
  obj_ahead = jnp.min(obs.object_dist, axis=1) <= p.proximity_range
  away_from_obj = -jnp.sign(jnp.sum(sense * tangent * heading, axis=1) + 1e-6)
  return jnp.where(obj_ahead & (gap < hold), away_from_obj * p.avoid_turn_rate, w)


def _drive(p, n, w):
  v, w = wheel_command(p, jnp.full((n,), p.max_speed), w)
  active = jnp.arange(n) < p.n_active
  return jnp.where(active, v, 0.0), jnp.where(active, w, 0.0)


def seed_policy(p: params_lib.Params, robot_pose: jax.Array, obs: Obs, cs: ControllerState):
  """The dissertation's subsumption stack for every robot slot of one arena.

  Returns:
    (v, w, new controller state): forward speed [m/s] and turn rate [rad/s] per slot.
  """
  n = robot_pose.shape[0]
  key, k_walk = jax.random.split(cs.key)
  xy = robot_pose[:, :2]
  mem_xy = jnp.where(obs.sees_object[:, None], obs.object_xy, cs.mem_xy)
  gap = jnp.linalg.norm(mem_xy - xy, axis=1) - p.obj_radius  # gap to the real extent
  remembered = cs.has_mem & p.object_memory  # memory off: only what the camera sees now
  has_mem = (remembered | obs.sees_object) & (gap <= p.lost_distance)
  ahead = jnp.min(obs.obstacle_dist, axis=1) <= p.proximity_range
  turn_dir = _avoid_direction(obs, cs)
  walk_w = jax.random.uniform(k_walk, (n,), minval=-1.0, maxval=1.0) * p.walk_turn_rate

  behaviour = jnp.select(
      [obs.goal_occluded, has_mem & (gap > p.circle_distance), has_mem, ahead],
      [PUSH_TO_GOAL, APPROACH_OBJECT, CIRCLE_OBJECT, AVOID_OBSTACLE],
      RANDOM_WALK).astype(jnp.int32)
  w = jnp.select(
      [behaviour == PUSH_TO_GOAL, behaviour == APPROACH_OBJECT, behaviour == CIRCLE_OBJECT,
       behaviour == AVOID_OBSTACLE],
      [_towards(p, robot_pose, p.goal_xy), _towards(p, robot_pose, mem_xy),
       _circle_turn(p, robot_pose, mem_xy, obs), turn_dir * p.avoid_turn_rate],
      walk_w)
  v, w = _drive(p, n, w)
  return v, w, dataclasses.replace(cs, behaviour=behaviour, mem_xy=mem_xy, has_mem=has_mem,
                                   turn_dir=turn_dir, key=key)


def chen2015_policy(p: params_lib.Params, robot_pose: jax.Array, obs: Obs,
                    cs: ControllerState):
  """The published strategy (Chen et al. 2015) as a state machine, for every robot slot.

  States: random_walk / avoid_obstacle (search), approach_object, circle_object (move around),
  push_to_goal (push). Unlike the seed controller there is no object memory: a searching robot
  approaches only an object it sees, and loses it when it no longer sees it. A robot at the
  object (within circle_distance + band of its extent, where its camera and proximity sensors
  track it) pushes while the goal is occluded, driving straight into the object (forces normal
  to the occluded surface, as in the paper's proof), and moves around it otherwise. Pushing and
  moving around share one timer; past ``state_timeout`` the robot leaves for a random walk and
  ignores the object for ``rest_s`` (the re-implementation brenocq/object-transportation uses a
  60 s shared timeout).

  Returns:
    (v, w, new controller state).
  """
  n = robot_pose.shape[0]
  key, k_walk = jax.random.split(cs.key)
  xy = robot_pose[:, :2]
  obj = obs.object_xy
  gap = jnp.linalg.norm(obj - xy, axis=1) - p.obj_radius
  near = gap <= p.circle_distance + p.circle_band
  prev = cs.behaviour
  at_object = (prev == CIRCLE_OBJECT) | (prev == PUSH_TO_GOAL)
  timer = jnp.where(at_object | (cs.timer < 0), cs.timer + p.control_dt, 0.0)
  resting = timer < 0
  timed_out = at_object & (timer >= p.state_timeout)
  ahead = jnp.min(obs.obstacle_dist, axis=1) <= p.proximity_range
  search = jnp.where(ahead, AVOID_OBSTACLE, RANDOM_WALK)
  at_goal_side = jnp.where(obs.goal_occluded, PUSH_TO_GOAL, CIRCLE_OBJECT)
  from_search = jnp.where(obs.sees_object & ~resting, APPROACH_OBJECT, search)
  from_approach = jnp.where(~obs.sees_object, search,
                            jnp.where(gap <= p.circle_distance, at_goal_side, APPROACH_OBJECT))
  from_object = jnp.where(~near | timed_out, search, at_goal_side)
  behaviour = jnp.where(at_object, from_object,
                        jnp.where(prev == APPROACH_OBJECT, from_approach, from_search))
  behaviour = behaviour.astype(jnp.int32)
  timer = jnp.where(timed_out, -p.rest_s, timer)
  timer = jnp.where((behaviour == APPROACH_OBJECT) | ((prev == APPROACH_OBJECT) & (
      (behaviour == CIRCLE_OBJECT) | (behaviour == PUSH_TO_GOAL))), 0.0, timer)

  turn_dir = _avoid_direction(obs, cs)
  walk_w = jax.random.uniform(k_walk, (n,), minval=-1.0, maxval=1.0) * p.walk_turn_rate
  w = jnp.select(
      [behaviour == PUSH_TO_GOAL, behaviour == APPROACH_OBJECT, behaviour == CIRCLE_OBJECT,
       behaviour == AVOID_OBSTACLE],
      [_towards(p, robot_pose, obj), _towards(p, robot_pose, obj),
       _circle_turn(p, robot_pose, obj, obs), turn_dir * p.avoid_turn_rate],
      walk_w)
  v, w = _drive(p, n, w)
  return v, w, dataclasses.replace(cs, behaviour=behaviour, turn_dir=turn_dir, timer=timer,
                                   key=key)


# The one registry of controllers: a name (the ``controller`` scenario variable) -> its policy.
# ``config.CONTROLLERS`` lists the same names, in this order, for the jax-free config.
POLICIES = {"seed": seed_policy, "chen2015": chen2015_policy}
if tuple(POLICIES) != config.CONTROLLERS:
  raise ImportError(f"controller.POLICIES names {tuple(POLICIES)} but config.CONTROLLERS "
                    f"{config.CONTROLLERS}: add the name to both, in the same order")


def policy(static: params_lib.Static):
  if static.controller not in POLICIES:
    raise ValueError(f"controller {static.controller!r} is not implemented; "
                     f"choose from {sorted(POLICIES)}")
  return POLICIES[static.controller]
