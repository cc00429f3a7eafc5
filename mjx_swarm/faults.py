"""Robot faults, in pure JAX: which robots fail and when, and what a failure does.

A failed robot either stops (``stopped``: the engines hold it where it failed) or keeps driving
with sensors that read nothing (``blind``). The fault fields of the controller state
(``fail_t``, ``failed``, ``fail_pose``) are written here only.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from mjx_swarm import params as params_lib
from mjx_swarm import sensing

# The fault stream, derived from the arena's key by fold_in: it never changes the key's own
# sequence (the random walk's), so faults that are off leave every other draw as it was.
FAULT_STREAM = 9001
STOP, SENSING = 0, 1  # indices into config.FAULT_KINDS


def fault_times(p: params_lib.Params, n_slots: int, key: jax.Array) -> jax.Array:
  """(n_slots,) [s] failure time of each slot: inf for robots that never fail.

  round(fault_fraction x n_robots) active robots, drawn at random, fail at uniform times in
  [fault_time_s, fault_time_s + fault_time_spread_s]. Parked (inactive) slots never fail.
  """
  k_pick, k_time = jax.random.split(jax.random.fold_in(key, FAULT_STREAM))
  active = jnp.arange(n_slots) < p.n_robots
  u = jnp.where(active, jax.random.uniform(k_pick, (n_slots,)), 2.0)
  rank = jnp.argsort(jnp.argsort(u))
  n_fail = jnp.floor(p.fault_fraction * p.n_robots + 0.5).astype(jnp.int32)
  chosen = active & (rank < n_fail)
  t = p.fault_time_s + jax.random.uniform(k_time, (n_slots,)) * p.fault_time_spread_s
  return jnp.where(chosen, t, jnp.inf).astype(jnp.float32)


def update_faults(cs, robot_pose: jax.Array, t: jax.Array):
  """Robots whose failure time has come fail, and remember where (a failure is permanent).

  ``cs`` is any policy's controller state: they all carry the fault fields.
  """
  failed = cs.failed | (t >= cs.fail_t)
  fresh = failed & ~cs.failed
  fail_pose = jnp.where(fresh[:, None], robot_pose, cs.fail_pose)
  return dataclasses.replace(cs, failed=failed, fail_pose=fail_pose)


def stopped(p: params_lib.Params, cs) -> jax.Array:
  """(n_robots,) bool: failed robots of kind stop, held in place by the physics."""
  return cs.failed & (p.fault_kind == STOP)


def blind(p: params_lib.Params, cs, obs: sensing.Obs, robot_pose: jax.Array) -> sensing.Obs:
  """Sensing faults: a failed robot's sensors read nothing (no goal, object or obstacle)."""
  off = cs.failed & (p.fault_kind == SENSING)
  far = robot_pose[:, :2] + jnp.array([sensing.INF, 0.0])  # an object too far to be near
  return sensing.Obs(
    goal_occluded=obs.goal_occluded & ~off,
    sees_object=obs.sees_object & ~off,
    object_xy=jnp.where(off[:, None], far, obs.object_xy),
    obstacle_dist=jnp.where(off[:, None], sensing.INF, obs.obstacle_dist),
    object_dist=jnp.where(off[:, None], sensing.INF, obs.object_dist),
    object_verts=None
    if obs.object_verts is None
    else obs.object_verts + (far - robot_pose[:, :2])[:, None, :] * off[:, None, None],
    ray_angles=obs.ray_angles,
  )
