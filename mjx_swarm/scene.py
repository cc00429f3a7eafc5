"""The arena as MJCF, built in code: walls, floor, the object and the robot slots.

Physical model (the README's "Physics" section explains each choice):
- Robots are planar bodies (slide x, slide y, hinge z) with a sphere collider. They do not touch
  the floor. A differential drive is three velocity servos: forward (site transmission along the
  heading, force bounded by ``robot_push_force_n``), sideways (held at zero with a force bounded
  by ``robot_lateral_grip_n``: the wheels resist sliding sideways until they slip) and yaw
  (torque bounded by ``robot_torque_nm``). The controller sets wheel speeds, bounded by
  ``robot_max_speed_m_s``.
- The object is a free rigid prism on the floor plane with elliptic Coulomb friction
  ``object_friction``, so a total horizontal push below mu m g does not move it, in any direction.
- Walls are four planes. The goal is not a collider: it is sensed, and success is geometric.
- The solver runs a fixed number of iterations (tolerance 0): its stopping test scales with nv,
  so otherwise padding a batch with parked robot slots would change the active arenas' physics.
  Newton with 8 iterations and 20 line-search steps holds a push of 0.9 mu m g to under 0.3 mm
  of creep in 2 s, as 12 and 20 did, and MJX and the C engine then agree to 0.4 mm over 30
  pushing steps (4 iterations: 1.4 mm). BENCHMARKS.md has the measurements.
- Contacts are explicit ``<pair>``s, chosen on purpose: robot-object, robot-wall, object-floor,
  object-wall and, unless ``robot_collisions`` is off, robot-robot. Nothing else is evaluated.
- MJX evaluates every candidate pair and, without a limit, hands all of them to a dense solver
  (305 contacts, 915 constraint rows at 20 robots). The model's ``max_contact_points`` numeric
  (``config.contact_budget``) keeps the closest K each step. MuJoCo's C engine ignores it and solves
  every touching contact, so the two backends agree while fewer than K contacts touch; the
  rollout counts the steps at which all K were touching (``contact_overflow_steps``).
- Unused robot slots (padding for a robot-count sweep) are parked below the floor on a grid inside
  the walls: they touch nothing, and sensing and metrics mask them out.
"""

from __future__ import annotations

import functools
import math

import mujoco
import numpy as np

from mjx_swarm import config, shapes
from mjx_swarm.config import START_GAP_M, contact_budget, start_cells

PARK_Z = -2.0  # [m] height of the parked (inactive) robot slots
WALL_FRICTION = 0.3  # [assumed] wall-object friction
ROBOT_ROBOT_FRICTION = 0.1  # [assumed] shells slide past each other
LATERAL_TIME_CONSTANT_S = 0.01  # [assumed] stiffness of the no-sideways-slip servo
YAW_TIME_CONSTANT_S = 0.05  # [assumed] response time of the turn-rate servo
OBSTACLE_HEIGHT_M = 0.3  # [assumed] static obstacles stand taller than any object
OBSTACLE_FRICTION = 0.3  # [assumed] like a wall
CIRCLE_HULL_SIDES = 16  # a circle object meets obstacles as this regular polygon (see below)


def restitution_to_dampratio(e: float) -> float:
  """MuJoCo contact damping ratio whose impact gives restitution coefficient ``e``.

  A contact is a damped spring; a half-period of an underdamped oscillator with damping ratio
  z ends with speed ratio exp(-pi z / sqrt(1 - z^2)). Inverting gives z. e = 0 maps to z = 1.
  """
  if e <= 0.0:
    return 1.0
  le = math.log(e)
  return -le / math.sqrt(math.pi**2 + le**2)


CONTACT_TIMECONST_S = 0.02  # MuJoCo's default solref time constant (an inelastic impact)
IMPACT_STEPS = 12  # [assumed] physics steps a bouncing impact lasts (half a contact period)
IMPACT_PHASES = 8  # impact start times, within one step, that the calibration averages over


PROBE_SPEED_M_S = 0.1  # approach speed of the calibration's impact


def _impact_probe(dt: float) -> mujoco.MjModel:
  """A sphere on a slide joint that hits a fixed box head on (no gravity), under the arena's
  integrator and its default solver (Newton 8, for a CG arena too: the restitution checks pass
  under CG 30 with this calibration, BENCHMARKS.md); its contact's solref is set per
  evaluation (`_rebound`)."""
  return mujoco.MjModel.from_xml_string(f"""<mujoco><option timestep="{dt:.9g}" gravity="0 0 0"
    integrator="Euler" cone="elliptic" impratio="10" solver="Newton"
    iterations="{SOLVER_ITERATIONS}" ls_iterations="{LS_ITERATIONS}" tolerance="0"/>
    <worldbody><body><joint type="slide" axis="1 0 0"/>
    <geom name="ball" type="sphere" size="0.035" mass="0.2"/></body>
    <geom name="box" type="box" pos="0.135 0 0" size="0.1 0.5 0.5"/></worldbody>
    <contact><pair geom1="ball" geom2="box" condim="1"/></contact></mujoco>""")


def _rebound(m: mujoco.MjModel, solref: tuple[float, float], offset: float) -> float:
  """Rebound / approach speed of `_impact_probe` ``m`` under ``solref``; the contact starts
  2 + ``offset`` steps into the run."""
  m.pair_solref[0] = solref
  d = mujoco.MjData(m)
  v, dt = PROBE_SPEED_M_S, m.opt.timestep
  d.qpos[0], d.qvel[0] = -v * dt * (2 + offset), v
  for _ in range(4 * IMPACT_STEPS + 10):
    mujoco.mj_step(m, d)
  return -float(d.qvel[0]) / v


@functools.lru_cache(maxsize=64)
def restitution_solref(e: float, dt: float) -> tuple[float, float]:
  """MuJoCo solref (time constant, damping ratio) of impacts that rebound at restitution ``e``.

  e = 0: MuJoCo's default (0.02 s, critically damped). Otherwise a linear spring-damper of
  damping ratio z bounces at exp(-pi z / sqrt(1 - z^2)) (`restitution_to_dampratio`), but only
  when its impact spans several steps: at solref 0.02 s and dt 0.01 s a nominal 0.5 rebounds at
  0.25 and 0.75 gains energy. So the time constant makes the impact last `IMPACT_STEPS` steps
  at that z, and z is then found by bisection so that the rebound of `_rebound`, averaged over
  `IMPACT_PHASES` start times within a step, equals e (tests/test_physics.py checks other
  speeds, masses and phases).
  """
  if e <= 0.0:
    return CONTACT_TIMECONST_S, 1.0
  z0 = restitution_to_dampratio(e)
  timeconst = max(CONTACT_TIMECONST_S, IMPACT_STEPS * dt * math.sqrt(1 - z0 * z0) / (math.pi * z0))

  probe = _impact_probe(dt)

  def rebound(z: float) -> float:
    phases = (k / IMPACT_PHASES for k in range(IMPACT_PHASES))
    return float(np.mean([_rebound(probe, (timeconst, z), f) for f in phases]))

  lo, hi = 1e-3, 1.0  # the rebound falls as z rises
  for _ in range(30):
    mid = 0.5 * (lo + hi)
    lo, hi = (mid, hi) if rebound(mid) > e else (lo, mid)
  return timeconst, 0.5 * (lo + hi)


def park_positions(s: config.Scenario, n_slots: int) -> np.ndarray:
  """(n_slots, 2) [m] grid positions of parked slots, below the floor but inside the walls.

  The walls are infinite planes, so a parked slot must lie between them too; the grid spacing
  (at least a robot diameter plus 1 cm) keeps parked slots from touching each other.
  """
  hw, hh, r = 0.5 * s.arena_width_m, 0.5 * s.arena_height_m, s.robot_radius_m
  pitch = 2 * r + 0.01
  nx = max(1, int((2 * hw - 2 * r - 0.01) // pitch) + 1)
  ny = max(1, int((2 * hh - 2 * r - 0.01) // pitch) + 1)
  if nx * ny < n_slots:
    raise config.ScenarioError(
      f"n_robots: {n_slots} robot slots do not fit the "
      f"{s.arena_width_m} x {s.arena_height_m} m arena"
    )
  k = np.arange(n_slots)
  edge = r + 0.005
  return np.stack([-hw + edge + (k % nx) * pitch, -hh + edge + (k // nx) * pitch], axis=1)


def initial_qpos(s: config.Scenario, n_slots: int, rng: np.random.Generator) -> np.ndarray:
  """Initial qpos of one trial: robots in random free cells with random headings.

  Args:
    s: the scenario; s.n_robots <= n_slots.
    n_slots: robot slots of the model.
    rng: this trial's generator (derived from the trial's seed).

  Returns:
    (nq,) float64.
  """
  cells = start_cells(s)
  c = 2 * s.robot_radius_m + START_GAP_M
  jitter = 0.5 * (c - 2 * s.robot_radius_m) - 0.005
  pick = rng.choice(len(cells), size=s.n_robots, replace=False)
  xy = cells[pick] + rng.uniform(-jitter, jitter, size=(s.n_robots, 2))
  heading = rng.uniform(-np.pi, np.pi, size=s.n_robots)
  robots = np.zeros((n_slots, 3))
  robots[:, :2] = park_positions(s, n_slots)
  robots[: s.n_robots, :2] = xy
  robots[: s.n_robots, 2] = heading
  ox, oy = s.object_start
  obj = np.array([ox, oy, 0.5 * s.object_height_m, 1.0, 0.0, 0.0, 0.0])
  return np.concatenate([robots.reshape(-1), obj])


FOOT_RADIUS_M = 0.004  # their spheres, each inside the footprint by at least this much


def floor_support_points(s: config.Scenario) -> np.ndarray:
  """(config.FLOOR_FEET, 2) points [m] of the object's body frame on which a ``uniform`` floor
  support rests: the centres of a centroidal Voronoi tessellation of the footprint (inset by the
  foot radius; k-means of a fine grid over it, from evenly spaced grid nodes), moved so that
  their mean is the centre of mass. Each point stands for about 1/FLOOR_FEET of the area, and
  equal contacts under a level rigid body bear equal loads, so the floor's friction is spread
  over the footprint as a uniform pressure's is."""
  from scipy.cluster.vq import kmeans2

  if s.object_shape == "circle":
    poly = s.object_radius_m * shapes._regular(64, 0.0)
  else:
    poly = np.asarray(
      shapes.object_polygon(s.object_shape, s.object_size_m, s.object_aspect, s.shape_vertices)
    )
  inset = _inset(poly, FOOT_RADIUS_M)
  lo, hi = inset.min(0), inset.max(0)
  h = math.sqrt(shapes.polygon_area_centroid(inset)[0] / 4000.0)  # about 4,000 grid nodes
  xs, ys = (np.arange(a + 0.5 * h, b, h) for a, b in zip(lo, hi, strict=True))
  grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
  grid = grid[_inside(inset, grid)]
  start = grid[np.linspace(0, len(grid) - 1, config.FLOOR_FEET).round().astype(int)]
  pts, _ = kmeans2(grid, start, iter=100, minit="matrix")
  return pts - pts.mean(0)


def _inside(poly: np.ndarray, p: np.ndarray) -> np.ndarray:
  """Points ``p`` (n, 2) inside the convex ccw polygon ``poly`` (or on its boundary)."""
  e = np.roll(poly, -1, 0) - poly
  rel = p[:, None, :] - poly[None]
  return np.all(e[None, :, 0] * rel[..., 1] - e[None, :, 1] * rel[..., 0] >= -1e-12, axis=1)


def _inset(poly: np.ndarray, d: float) -> np.ndarray:
  """The convex ccw polygon ``poly`` with every edge moved ``d`` inwards."""
  e = np.roll(poly, -1, 0) - poly
  n = np.stack([-e[:, 1], e[:, 0]], 1) / np.hypot(*e.T)[:, None]  # inward normals (ccw)
  p = poly + d * n  # a point on each moved edge
  out = []
  for i in range(len(poly)):
    j = (i - 1) % len(poly)  # the edge before vertex i meets edge i
    a = np.array([[e[j, 0], -e[i, 0]], [e[j, 1], -e[i, 1]]])
    t = np.linalg.solve(a, p[i] - p[j])
    out.append(p[j] + t[0] * e[j])
  return np.array(out)


SOLVER_ITERATIONS = config.SOLVER_ITERATIONS["newton"]  # per step (fixed: tolerance 0)
_MJ_SOLVER = {"newton": "Newton", "cg": "CG"}  # config.SOLVERS as MJCF spells them
LS_ITERATIONS = 20  # line-search steps per Newton iteration (12 breaks padding exactness)


def _range(bound: float) -> str:
  """A symmetric actuator force range; a zero bound compiles as 1 (MuJoCo rejects an empty
  range) and `build_model` then sets it to 0 exactly."""
  return _fmt(-(bound or 1.0), bound or 1.0)


# The drive's actuators, each with the scenario field that bounds its force.
DRIVE_BOUNDS = (
  ("fwd", "robot_push_force_n"),
  ("lat", "robot_lateral_grip_n"),
  ("yaw", "robot_torque_nm"),
)


def _fmt(*xs) -> str:
  return " ".join(f"{float(x):.9g}" for x in xs)


def build_xml(s: config.Scenario, n_slots: int) -> str:
  """MJCF of one arena with ``n_slots`` robot slots, of which the first ``s.n_robots`` are used."""
  if s.n_robots > n_slots:
    raise ValueError(f"n_robots {s.n_robots} exceeds the {n_slots} robot slots")
  hw, hh = 0.5 * s.arena_width_m, 0.5 * s.arena_height_m
  r, h = s.robot_radius_m, s.object_height_m
  mass = s.object_mass_kg
  solref = _fmt(*restitution_solref(s.object_restitution, s.dt_s))
  assets, obj_geom = "", ""
  if s.object_shape == "circle":
    obj_geom = f'type="cylinder" size="{_fmt(s.object_radius_m, 0.5 * h)}"'
  else:
    poly = shapes.object_polygon(s.object_shape, s.object_size_m, s.object_aspect, s.shape_vertices)
    verts = [_fmt(x, y, z) for z in (-0.5 * h, 0.5 * h) for x, y in poly]
    assets = f'<asset><mesh name="object" vertex="{" ".join(verts)}"/></asset>'
    obj_geom = 'type="mesh" mesh="object"'
  kv_fwd = s.robot_mass_kg / s.robot_drive_time_constant_s
  kv_lat = s.robot_mass_kg / LATERAL_TIME_CONSTANT_S
  yaw_inertia = 0.4 * s.robot_mass_kg * r**2  # solid sphere
  kv_yaw = yaw_inertia / YAW_TIME_CONSTANT_S
  robots, actuators, pairs = [], [], []
  for i in range(n_slots):
    z = r if i < s.n_robots else PARK_Z
    robots.append(
      f'<body name="robot{i}" pos="0 0 {z:.9g}">'
      f'<joint name="r{i}x" type="slide" axis="1 0 0"/>'
      f'<joint name="r{i}y" type="slide" axis="0 1 0"/>'
      f'<joint name="r{i}yaw" type="hinge" axis="0 0 1"/>'
      f'<geom name="robot{i}" type="sphere" size="{r:.9g}" mass="{s.robot_mass_kg:.9g}" '
      f'rgba="0.8 0.2 0.2 1"/>'
      f'<site name="robot{i}"/></body>'
    )
    actuators.append(
      f'<velocity name="r{i}fwd" site="robot{i}" gear="1 0 0 0 0 0" kv="{kv_fwd:.9g}" '
      f'forcelimited="true" forcerange="{_range(s.robot_push_force_n)}"/>'
      f'<velocity name="r{i}lat" site="robot{i}" gear="0 1 0 0 0 0" kv="{kv_lat:.9g}" '
      f'forcelimited="true" forcerange="{_range(s.robot_lateral_grip_n)}"/>'
      f'<velocity name="r{i}yaw" joint="r{i}yaw" kv="{kv_yaw:.9g}" forcelimited="true" '
      f'forcerange="{_range(s.robot_torque_nm)}"/>'
    )
    pairs.append(
      f'<pair geom1="robot{i}" geom2="object" condim="3" '
      f'friction="{_fmt(s.robot_friction, s.robot_friction)}" '
      f'solref="{solref}"/>'
    )
    for w in ("wxn", "wxp", "wyn", "wyp"):
      pairs.append(
        f'<pair geom1="robot{i}" geom2="{w}" condim="3" '
        f'friction="{_fmt(s.robot_friction, s.robot_friction)}"/>'
      )
    if s.robot_collisions:
      for j in range(i):
        pairs.append(
          f'<pair geom1="robot{j}" geom2="robot{i}" condim="3" '
          f'friction="{_fmt(ROBOT_ROBOT_FRICTION, ROBOT_ROBOT_FRICTION)}"/>'
        )
  mu = s.object_friction
  feet = ""
  if s.object_floor_support == "uniform":
    z = FOOT_RADIUS_M - 0.5 * h
    for k, (x, y) in enumerate(floor_support_points(s)):
      feet += (
        f'<geom name="foot{k}" type="sphere" size="{FOOT_RADIUS_M:.9g}" pos="{_fmt(x, y, z)}" '
        f'mass="0" rgba="0 0 0 0"/>'
      )
      pairs.append(f'<pair geom1="floor" geom2="foot{k}" condim="3" friction="{_fmt(mu, mu)}"/>')
  else:
    pairs.append(f'<pair geom1="floor" geom2="object" condim="3" friction="{_fmt(mu, mu)}"/>')
  for w in ("wxn", "wxp", "wyn", "wyp"):
    pairs.append(
      f'<pair geom1="{w}" geom2="object" condim="3" '
      f'friction="{_fmt(WALL_FRICTION, WALL_FRICTION)}" solref="{solref}"/>'
    )
  obstacle_assets, obstacle_geoms = _obstacles(s, n_slots, pairs, solref)
  assets = assets + obstacle_assets
  ox, oy = s.object_start
  return f"""<mujoco model="mjx_swarm_arena">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{s.dt_s:.9g}" integrator="Euler" cone="elliptic" impratio="10"
          solver="{_MJ_SOLVER[s.solver]}" iterations="{s.solver_steps}"
          ls_iterations="{LS_ITERATIONS}" tolerance="0"/>
  <default><geom contype="0" conaffinity="0"/></default>
  <custom><numeric name="max_contact_points" data="{contact_budget(s, n_slots)}"/></custom>
  {assets}
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" rgba="0.9 0.9 0.9 1"/>
    <geom name="wxn" type="plane" pos="{_fmt(-hw, 0, 0)}" zaxis="1 0 0" size="0 0 1"/>
    <geom name="wxp" type="plane" pos="{_fmt(hw, 0, 0)}" zaxis="-1 0 0" size="0 0 1"/>
    <geom name="wyn" type="plane" pos="{_fmt(0, -hh, 0)}" zaxis="0 1 0" size="0 0 1"/>
    <geom name="wyp" type="plane" pos="{_fmt(0, hh, 0)}" zaxis="0 -1 0" size="0 0 1"/>
    {obstacle_geoms}
    {"".join(robots)}
    <body name="object" pos="{_fmt(0, 0, 0)}">
      <freejoint name="object"/>
      <geom name="object" {obj_geom} mass="{mass:.9g}" rgba="0.2 0.4 0.8 1"/>
      {_circle_hull_geom(s)}{feet}
    </body>
  </worldbody>
  <actuator>{"".join(actuators)}</actuator>
  <contact>{"".join(pairs)}</contact>
</mujoco>"""


def _obstacles(s: config.Scenario, n_slots: int, pairs: list, solref: str) -> tuple[str, str]:
  """Assets and world geoms of the static obstacles; appends their contact pairs to ``pairs``.

  Each obstacle is a convex prism (a mesh) standing on the floor, placed at its centroid. It
  touches every robot slot and the object (a circle object through its polygon hull, since MJX
  has no cylinder-mesh collision). Without obstacles nothing is added.
  """
  if not s.obstacles:
    return "", ""
  assets, geoms = [], []
  h = OBSTACLE_HEIGHT_M
  fr = _fmt(OBSTACLE_FRICTION, OBSTACLE_FRICTION)
  for k, poly in enumerate(s.obstacles):
    v = np.asarray(poly, float)
    _, c = shapes.polygon_area_centroid(v)
    verts = " ".join(_fmt(x, y, z) for z in (0.0, h) for x, y in v - c)
    assets.append(f'<mesh name="obstacle{k}" vertex="{verts}"/>')
    geoms.append(
      f'<geom name="obstacle{k}" type="mesh" mesh="obstacle{k}" '
      f'pos="{_fmt(c[0], c[1], 0)}" rgba="0.35 0.35 0.35 1"/>'
    )
    obj = "object_hull" if s.object_shape == "circle" else "object"
    pairs.append(
      f'<pair geom1="obstacle{k}" geom2="{obj}" condim="3" friction="{fr}" solref="{solref}"/>'
    )
    for i in range(n_slots):
      pairs.append(f'<pair geom1="robot{i}" geom2="obstacle{k}" condim="3" friction="{fr}"/>')
  extra = ""
  if s.object_shape == "circle":
    r, hh = s.object_radius_m, 0.5 * s.object_height_m
    a = 2 * np.pi * np.arange(CIRCLE_HULL_SIDES) / CIRCLE_HULL_SIDES
    verts = " ".join(_fmt(r * np.cos(t), r * np.sin(t), z) for z in (-hh, hh) for t in a)
    extra = f'<mesh name="object_hull" vertex="{verts}"/>'
  return "<asset>" + "".join(assets) + extra + "</asset>", "".join(geoms)


def _circle_hull_geom(s: config.Scenario) -> str:
  """A circle object's massless polygon stand-in, used only by its obstacle contact pairs."""
  if not (s.obstacles and s.object_shape == "circle"):
    return ""
  return '<geom name="object_hull" type="mesh" mesh="object_hull" mass="0" rgba="0 0 0 0"/>'


def build_model(s: config.Scenario, n_slots: int | None = None) -> mujoco.MjModel:
  """Compiles the arena of ``s`` into a CPU MuJoCo model."""
  n_slots = s.n_robots if n_slots is None else n_slots
  m = mujoco.MjModel.from_xml_string(build_xml(s, n_slots))
  for suffix, field in DRIVE_BOUNDS:  # the exact bounds, zero included (see _range)
    bound = getattr(s, field)
    for i in range(n_slots):
      m.actuator_forcerange[m.actuator(f"r{i}{suffix}").id] = (-bound, bound)
  # Box2D-style damping (dv/dt = -c v) as joint damping b = c * (mass or inertia).
  obj = m.body("object").id
  dof = m.jnt_dofadr[m.body_jntadr[obj]]
  m.dof_damping[dof : dof + 3] = s.object_linear_damping * m.body_mass[obj]
  m.dof_damping[dof + 5] = s.object_angular_damping * m.body_inertia[obj][2]
  return m
