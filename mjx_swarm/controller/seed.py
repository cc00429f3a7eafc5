"""The ``seed`` controller: the dissertation's subsumption stack, highest priority first.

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

from mjx_swarm import params as params_lib
from mjx_swarm import sensing
from mjx_swarm.controller.common import (
  APPROACH_OBJECT,
  AVOID_OBSTACLE,
  CIRCLE_OBJECT,
  PUSH_TO_GOAL,
  RANDOM_WALK,
  ControllerState,
  drive,
  shared_state,
)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class State(ControllerState):
  """The shared state plus this policy's memory of the object."""

  mem_xy: jax.Array  # (n_robots, 2) m, last seen object position
  has_mem: jax.Array  # (n_robots,) bool, object found and not lost


def init_state(n_slots: int, key: jax.Array, p: params_lib.Params | None = None) -> State:
  return State(
    **shared_state(n_slots, key, p),
    mem_xy=jnp.zeros((n_slots, 2), jnp.float32),
    has_mem=jnp.zeros((n_slots,), bool),
  )


def policy(p: params_lib.Params, robot_pose: jax.Array, obs: sensing.Obs, cs: State):
  """The dissertation's subsumption stack for every robot slot of one arena.

  Returns:
    (v, w, new controller state): forward speed [m/s] and turn rate [rad/s] per slot.
  """
  xy = robot_pose[:, :2]
  mem_xy = jnp.where(obs.sees_object[:, None], obs.object_xy, cs.mem_xy)
  gap = jnp.linalg.norm(mem_xy - xy, axis=1) - p.object_radius_m  # gap to the real extent
  remembered = cs.has_mem & p.object_memory  # memory off: only what the camera sees now
  has_mem = (remembered | obs.sees_object) & (gap <= p.lost_distance_m)
  body_gap = gap - p.robot_radius_m  # body to object, as the proximity sensor reads it
  ahead = obs.obstacle_ahead_m() <= p.proximity_range_m
  behaviour = jnp.select(
    [obs.goal_occluded, has_mem & (body_gap > p.circle_distance_m), has_mem, ahead],
    [PUSH_TO_GOAL, APPROACH_OBJECT, CIRCLE_OBJECT, AVOID_OBSTACLE],
    RANDOM_WALK,
  ).astype(jnp.int32)
  v, w, cs = drive(
    p, robot_pose, obs, cs, behaviour, p.goal_xy_m, mem_xy, p.object_radius_m + p.robot_radius_m
  )
  return v, w, dataclasses.replace(cs, mem_xy=mem_xy, has_mem=has_mem)
