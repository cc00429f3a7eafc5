"""Shared fixtures: tiny arenas so the suite runs in minutes on two CPU cores."""

import dataclasses
import os

import pytest

from mjx_swarm import config, scene


def _solver_override() -> None:
  """``MJX_SWARM_TEST_SOLVER=cg:30`` (or ``newton:N``) builds every arena model of the session
  with that constraint solver and iteration count instead of the arena's Newton 8, so that the
  physics checks (tests/test_physics.py, the padding and convergence tests) judge a solver
  setting before any study runs with it (BENCHMARKS.md). Tests that compare against stored
  trials then fail by design; unset, nothing changes."""
  raw = os.environ.get("MJX_SWARM_TEST_SOLVER", "").strip()
  if not raw:
    return
  from mjx_swarm import bench

  name, iters = bench.parse_solver(raw)
  build = scene.build_xml

  def build_xml(s, n_slots):  # the scenario's own solver variables, as a study would set them
    return build(dataclasses.replace(s, solver=name, solver_iterations=iters or 0), n_slots)

  scene.build_xml = build_xml


_solver_override()

# A small, fast arena: 3 robots in 1.6 x 1.2 m (tests import it: `from conftest import TINY`).
TINY = dict(
  n_robots=3,
  arena_width_m=1.6,
  arena_height_m=1.2,
  goal_distance_m=0.9,
  object_size_m=0.3,
  init_x_min_m=-0.1,
  init_x_max_m=0.25,
  init_y_min_m=-0.55,
  init_y_max_m=0.55,
)


# A tiny transport whose trial 0 times out at 60 s and whose trials 1-7 succeed (seed).
TRANSPORT = dict(
  n_robots=3,
  arena_width_m=1.6,
  arena_height_m=1.0,
  goal_distance_m=0.8,
  object_size_m=0.2,
  init_x_min_m=-0.3,
  init_x_max_m=0.1,
  init_y_min_m=-0.35,
  init_y_max_m=0.35,
  timeout_s=60.0,
  object_density_kg_m2=1.0,
)
# TRANSPORT's robots started behind the object (the goal hidden): they push it at once.
BEHIND = dict(init_x_min_m=-0.75, init_x_max_m=-0.55)


@pytest.fixture
def tiny():
  """A small, fast scenario: 3 robots in a 1.6 x 1.2 m arena."""
  return config.make(**TINY, timeout_s=5.0)
