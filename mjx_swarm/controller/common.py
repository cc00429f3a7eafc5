"""What every controller shares: the behaviours, the state every policy carries, and the drive
tail that turns a behaviour into wheel commands.

A policy (``seed.py``, ``chen2015.py``) decides each robot's behaviour from its sensor readings
(``sensing.Obs``) and its own memory; ``drive`` then steers each behaviour the same way for every
policy: push_to_goal and approach_object head for a target, circle_object goes round the object,
avoid_obstacle turns away, random_walk turns a little at random; at full speed within the
wheels' limits unless the policy gives a speed fraction per robot (chen2015 does).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from mjx_swarm import faults, sensing
from mjx_swarm import params as params_lib

# Indices into BEHAVIOURS (columns.py: the behaviour names are also the share_* columns').
PUSH_TO_GOAL, APPROACH_OBJECT, CIRCLE_OBJECT, AVOID_OBSTACLE, RANDOM_WALK = range(5)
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
  """Per-robot state of one arena that every policy carries; a policy's own memory is a
  subclass's fields (``seed.State``, ``chen2015.State``)."""

  behaviour: jax.Array  # (n_robots,) int32, index into BEHAVIOURS
  turn_dir: jax.Array  # (n_robots,) float32, +1 left / -1 right, kept while a turn lasts
  key: jax.Array  # PRNG key of this arena
  fail_t: jax.Array  # (n_robots,) s, when the robot fails (inf: never); see faults.py
  failed: jax.Array  # (n_robots,) bool, the robot has failed
  fail_pose: jax.Array  # (n_robots, 3) pose at the failure (where a stopped robot stays)


def shared_state(n_slots: int, key: jax.Array, p: params_lib.Params | None = None) -> dict:
  """The initial ``ControllerState`` fields of every slot, as keywords for a policy's ``State``;
  with ``p``, which robots fail and when (from ``key``)."""
  fail_t = jnp.full((n_slots,), jnp.inf, jnp.float32)
  if p is not None:
    fail_t = faults.fault_times(p, n_slots, key)
  return dict(
    behaviour=jnp.full((n_slots,), RANDOM_WALK, jnp.int32),
    turn_dir=jnp.ones((n_slots,), jnp.float32),
    key=key,
    fail_t=fail_t,
    failed=jnp.zeros((n_slots,), bool),
    fail_pose=jnp.zeros((n_slots, 3), jnp.float32),
  )


def wheel_command(p: params_lib.Params, v: jax.Array, w: jax.Array):
  """Limits (forward speed, turn rate) to what two wheels of speed <= robot_max_speed_m_s can do.

  Turning has priority: the turn rate is kept and forward speed gives way.

  Returns:
    (v [m/s], w [rad/s]) arrays of the same shape as the inputs.
  """
  half = 0.5 * p.robot_wheel_base_m
  w = jnp.clip(w, -p.robot_max_speed_m_s / half, p.robot_max_speed_m_s / half)
  v_room = p.robot_max_speed_m_s - jnp.abs(w) * half
  return jnp.clip(v, -v_room, v_room), w


def _towards(p, pose, target):
  d = target - pose[:, :2]
  err = sensing.angle_wrap(jnp.arctan2(d[:, 1], d[:, 0]) - pose[:, 2])
  return p.heading_gain * err


def _avoid_direction(obs: sensing.Obs, cs: ControllerState):
  """Turn away from the nearer side; kept while the avoidance lasts (no dithering in corners)."""
  left, right = obs.obstacle_sides_m()
  fresh = jnp.where(left < right, -1.0, 1.0)
  return jnp.where(cs.behaviour == AVOID_OBSTACLE, cs.turn_dir, fresh)


def _circle_turn(
  p: params_lib.Params,
  robot_pose: jax.Array,
  centre: jax.Array,
  obs: sensing.Obs,
  extent: jax.Array,
  boundary: tuple | None = None,
) -> jax.Array:
  """Turn rate that moves a robot around the object's extent (section 4.4.2).

  Follows the tangent of the object's swept circle in the current sense of travel, steering to
  hold the gap at half circle_distance; the trajectory check turns the robot back when its
  heading, followed for `lookahead`, would take it beyond circle_distance + band; an object
  right ahead turns it away. Gaps are distances from the robot's centre to ``centre`` less
  ``extent`` (seed: the object's radius plus the robot's, so a gap is body to object).

  ``boundary`` = (on, verts): where ``on`` (a traced bool), the robot follows the object's body
  instead: gaps run from its body to the polygon ``verts`` ((n, k, 2); None: the circle, whose
  body is its swept circle), held at half proximity_range, with the trajectory check at
  proximity_range.
  """
  xy, th = robot_pose[:, :2], robot_pose[:, 2]
  heading = jnp.stack([jnp.cos(th), jnp.sin(th)], axis=1)
  predicted = xy + heading * p.robot_max_speed_m_s * p.lookahead_s
  radial = xy - centre
  dist = jnp.maximum(jnp.linalg.norm(radial, axis=1, keepdims=True), 1e-6)
  r_hat = radial / dist
  gap = dist[:, 0] - extent
  predicted_gap = jnp.linalg.norm(centre - predicted, axis=1) - extent
  hold = 0.5 * p.circle_distance_m
  limit = p.circle_distance_m + p.circle_band_m
  if boundary is not None:
    on, verts = boundary
    if verts is None:
      body = p.object_radius_m + p.robot_radius_m
      b_r_hat, b_gap = r_hat, dist[:, 0] - body
      b_predicted = jnp.linalg.norm(centre - predicted, axis=1) - body
    else:
      nearest = jax.vmap(sensing.nearest_on_polygon)(xy, verts)
      b_radial = xy - nearest
      b_dist = jnp.maximum(jnp.linalg.norm(b_radial, axis=1, keepdims=True), 1e-6)
      b_r_hat, b_gap = b_radial / b_dist, b_dist[:, 0] - p.robot_radius_m
      b_predicted = jax.vmap(sensing.point_polygon_distance)(predicted, verts) - p.robot_radius_m
    r_hat = jnp.where(on, b_r_hat, r_hat)
    gap = jnp.where(on, b_gap, gap)
    predicted_gap = jnp.where(on, b_predicted, predicted_gap)
    hold = jnp.where(on, 0.5 * p.proximity_range_m, hold)
    limit = jnp.where(on, p.proximity_range_m, limit)
  tangent = jnp.stack([-r_hat[:, 1], r_hat[:, 0]], axis=1)
  sense = jnp.where(jnp.sum(tangent * heading, axis=1) >= 0, 1.0, -1.0)[:, None]
  correction = jnp.clip((gap - hold) / jnp.maximum(hold, 1e-3), -1.0, 1.0)
  correction = jnp.where(predicted_gap > limit, 1.0, correction)
  desired = sense * tangent - correction[:, None] * r_hat
  w = p.heading_gain * sensing.angle_wrap(jnp.arctan2(desired[:, 1], desired[:, 0]) - th)
  obj_ahead = obs.object_ahead_m() <= p.proximity_range_m
  away_from_obj = -jnp.sign(jnp.sum(sense * tangent * heading, axis=1) + 1e-6)
  return jnp.where(obj_ahead & (gap < hold), away_from_obj * p.avoid_turn_rate, w)


def _full_speed(p, n, w, speed=None):
  v = jnp.full((n,), p.robot_max_speed_m_s) if speed is None else speed * p.robot_max_speed_m_s
  v, w = wheel_command(p, v, w)
  active = jnp.arange(n) < p.n_robots
  return jnp.where(active, v, 0.0), jnp.where(active, w, 0.0)


def drive(
  p: params_lib.Params,
  robot_pose: jax.Array,
  obs: sensing.Obs,
  cs: ControllerState,
  behaviour: jax.Array,
  push_to: jax.Array,
  object_xy: jax.Array,
  extent: jax.Array,
  speed: jax.Array | None = None,
  boundary: tuple | None = None,
):
  """Wheel commands for each robot's ``behaviour`` (the tail every policy shares).

  Args:
    push_to: (2,) or (n, 2) m, where push_to_goal heads.
    object_xy: (n, 2) m, the object as the policy knows it: approach_object heads for it and
      circle_object goes round it.
    extent: m, what circling subtracts from the centre distance to get its gap (see
      ``_circle_turn``).
    speed: (n,) forward speed as a fraction of robot_max_speed_m_s (None: full speed; a
      fraction of 1.0 is exactly full speed).
    boundary: (on, verts): circle_object follows the object's body where on (see
      ``_circle_turn``); None: its swept circle.

  Returns:
    (v, w, cs): forward speed [m/s] and turn rate [rad/s] per slot (0 for parked slots), and
    ``cs`` with the new behaviour, turn direction and key.
  """
  n = robot_pose.shape[0]
  key, k_walk = jax.random.split(cs.key)
  turn_dir = _avoid_direction(obs, cs)
  walk_w = jax.random.uniform(k_walk, (n,), minval=-1.0, maxval=1.0) * p.walk_turn_rate
  w = jnp.select(
    [
      behaviour == PUSH_TO_GOAL,
      behaviour == APPROACH_OBJECT,
      behaviour == CIRCLE_OBJECT,
      behaviour == AVOID_OBSTACLE,
    ],
    [
      _towards(p, robot_pose, push_to),
      _towards(p, robot_pose, object_xy),
      _circle_turn(p, robot_pose, object_xy, obs, extent, boundary),
      turn_dir * p.avoid_turn_rate,
    ],
    walk_w,
  )
  v, w = _full_speed(p, n, w, speed)
  return v, w, dataclasses.replace(cs, behaviour=behaviour, turn_dir=turn_dir, key=key)
