"""Top-down videos of trials, drawn with Pillow from a rollout's recorded states.

Rendering only reads ``Result.recording`` (see ``rollout.record_frame``): it never feeds back into
the simulation, so a rendered trial is the same trial as an unrendered one with the same seed.

- ``geometry(scenario)`` fixes the picture: size, scale and the world-to-pixel transform.
- ``draw_frame(geom, frame, trail)`` draws one arena at one recorded step (pure, deterministic).
- ``render_frames(...)`` turns a whole recording (one arena or a grid of them) into frames.
- ``mjx-swarm render`` runs a trial (or replays a row of a results table) and writes an MP4
  (imageio-ffmpeg) or a GIF (Pillow), plus a PNG of the last frame.

About 580 lines: most of it is the drawing of one frame (arena, goal, object, robots, cones of
sight, header, results box), which only makes sense together.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from mjx_swarm import config, shapes

# Colours (RGB). Behaviour colours are the controller's, so render and UI agree.
BACKGROUND = (255, 255, 255)
FLOOR = (246, 246, 242)
WALL = (45, 45, 45)
GOAL_FILL = (200, 222, 255)
GOAL_EDGE = (40, 80, 160)
OBJECT_FILL = (70, 110, 190)
OBJECT_EDGE = (25, 45, 95)
OBJECT_MARK = (255, 255, 255)
TRAIL = (120, 90, 170)
OBSTACLE_FILL = (150, 150, 150)
FAILED_ROBOT = (120, 120, 120)  # a robot failed by a fault (fault_fraction)
ROBOT_EDGE = (20, 20, 20)
TEXT = (20, 20, 20)
GRID_GAP = (200, 200, 200)
CONE_ALPHA = 38  # of 255: the cones of sight are faint so overlapping ones stay readable
LEGEND = (
  ("push_to_goal", "push"),
  ("approach_object", "approach / circle"),
  ("random_walk", "avoid / walk"),
)
MACRO_BLOCK = 16  # video codecs want frame sides that are multiples of this
MAX_WIDTH_PX = 4096  # --width of one arena
# Host memory one rendered trial takes: its recorded frames (robot poses and behaviours every
# --every control steps of a 600 s trial) and its tile of the frame being drawn. [assumed]
RENDER_TRIAL_BYTES = 16 << 20


def behaviour_colour(index: int) -> tuple[int, int, int]:
  """RGB of behaviour ``index`` (into ``controller.BEHAVIOURS``)."""
  from mjx_swarm import controller  # imported late: it brings in jax, which the CLI defers

  return controller.BEHAVIOUR_COLOURS[controller.BEHAVIOURS[int(index)]]


def behaviour_colour_of(name: str) -> tuple[int, int, int]:
  from mjx_swarm import controller

  return controller.BEHAVIOUR_COLOURS[name]


@dataclasses.dataclass(frozen=True, eq=False)
class Geometry:
  """What a picture of one arena needs of its scenario, and where the arena lies in pixels.

  Pixel coordinates are continuous: pixel (col, row) covers [col, col + 1) x [row, row + 1);
  the image is ``width`` x ``height`` px with a text band of ``header`` px on top.
  """

  half_width_m: float  # m
  half_height_m: float  # m
  goal_xy_m: tuple[float, float]  # m
  goal_radius_m: float  # m
  object_polygon_m: np.ndarray | None  # (k, 2) m, body frame; None for the circle
  object_radius_m: float  # m, half the swept diameter
  robot_radius_m: float  # m
  camera_range_m: float  # m
  half_fov_rad: float  # rad
  n_robots: int  # active slots (the rest are parked and not drawn)
  control_period_s: float  # s
  width: int  # px
  height: int  # px
  header: int  # px
  scale: float  # px per m
  origin: tuple[float, float]  # px of the world origin
  label: str = ""
  obstacles: tuple = ()  # ((k, 2) m arrays) static obstacles
  waypoints: np.ndarray | None = None  # (k, 2) m, a moving goal's path; None: a fixed goal

  def world_to_px(self, xy) -> np.ndarray:
    """World points [..., 2] (m, y up) to pixel coordinates [..., 2] (col, row; row down)."""
    xy = np.asarray(xy, float)
    return np.stack(
      [self.origin[0] + self.scale * xy[..., 0], self.origin[1] - self.scale * xy[..., 1]], axis=-1
    )

  def pixel_index(self, xy) -> tuple[int, int]:
    """(row, col) index into a drawn frame of the pixel that contains world point ``xy``."""
    c, r = self.world_to_px(xy)
    return int(math.floor(r)), int(math.floor(c))


def arena_facts(s: config.Scenario) -> dict:
  """What any drawing of an arena of scenario ``s`` needs, in SI units and radians: the video
  frames here (``geometry``) and the live page (``ui.geometry_of``) both start from it."""
  poly = None
  if s.object_shape != "circle":
    poly = shapes.object_polygon(s.object_shape, s.object_size_m, s.object_aspect, s.shape_vertices)
  return dict(
    goal_radius_m=s.goal_radius_m,
    object_polygon_m=poly,  # (k, 2) m, body frame; None for the circle
    object_radius_m=s.object_radius_m,
    robot_radius_m=s.robot_radius_m,
    camera_range_m=s.camera_range_m,
    half_fov_rad=0.5 * math.radians(s.camera_fov_deg),
    n_robots=s.n_robots,
    control_period_s=s.substeps * s.dt_s,
  )


def geometry(s: config.Scenario, width: int = 640, label: str = "") -> Geometry:
  """The picture of scenario ``s``, ``width`` px wide (height follows the arena's aspect)."""
  margin = max(6, width // 60)
  header = 2 * _font_px(width) + 3 * max(3, width // 160)
  scale = (width - 2 * margin) / s.arena_width_m
  arena_h = int(math.ceil(scale * s.arena_height_m))
  height = header + arena_h + 2 * margin
  return Geometry(
    **arena_facts(s),
    half_width_m=0.5 * s.arena_width_m,
    half_height_m=0.5 * s.arena_height_m,
    goal_xy_m=tuple(float(v) for v in s.goal_pos),
    width=width,
    height=height,
    header=header,
    scale=scale,
    origin=(0.5 * width, header + margin + 0.5 * scale * s.arena_height_m),
    label=label,
    obstacles=tuple(np.asarray(o, float) for o in s.obstacles),
    waypoints=None if s.goal_waypoints is None else np.asarray(s.goal_waypoints, float),
  )


def goal_at(geom: Geometry, frame: dict) -> tuple[float, float]:
  """Where the goal is in a frame: along the moving goal's waypoints, else fixed."""
  if geom.waypoints is None or "goal_s" not in frame:
    return geom.goal_xy_m
  w, s = geom.waypoints, float(frame["goal_s"])
  for a, b in zip(w[:-1], w[1:], strict=True):
    n = float(np.linalg.norm(b - a))
    if s <= n:
      return tuple(a + (b - a) * (s / max(n, 1e-9)))
    s -= n
  return tuple(w[-1])


def _font_px(width: int) -> int:
  return max(10, min(18, width // 42))


_FONTS: dict[int, ImageFont.ImageFont] = {}


def _font(px: int):
  if px not in _FONTS:
    try:
      _FONTS[px] = ImageFont.load_default(size=px)  # Pillow's bundled font (needs FreeType)
    except (TypeError, OSError):
      _FONTS[px] = ImageFont.load_default()
  return _FONTS[px]


def _fmt(v, spec: str, none: str = "-") -> str:
  try:
    v = float(v)
  except (TypeError, ValueError):
    return none
  return none if not math.isfinite(v) else format(v, spec)


def outcome(res: dict) -> str:
  """A trial's outcome in a few words, for a title: "success at 91.0 s", "timeout at 600.0 s"."""
  status = str(res.get("status", "")) or "done"
  at = res.get("diverged_at_s") if status == "diverged" else res.get("time_s")
  return f"{status} at {_fmt(at, '.1f')} s"


def results_lines(res: dict) -> list[str]:
  """The results of a trial as text: status, time, path efficiency, angular error."""
  status = str(res.get("status", "")).upper() or "DONE"
  return [
    status,
    f"time {_fmt(res.get('time_s'), '.1f')} s",
    f"path efficiency {_fmt(res.get('path_efficiency'), '.3f')}",
    f"angular error {_fmt(res.get('angular_error_deg'), '.1f')} deg",
  ]


def draw_frame(
  geom: Geometry, frame: dict, trail, results: dict | None = None, supersample: int = 2
) -> np.ndarray:
  """Draws one arena at one recorded step.

  Args:
    geom: from ``geometry``.
    frame: one arena's ``rollout.record_frame`` values: robot_pose (n_slots, 3) [m, m, rad],
      obj_pose (3,) [m, m, rad], behaviour (n_slots,) int, path_length_m, angular_error_rad, steps.
    trail: (k, 2) [m] the object's positions so far (may be empty).
    results: optional dict (status, time_s, path_efficiency, angular_error_deg) shown in a box
      over the arena, for a finished trial.
    supersample: drawn at this factor and reduced by block averaging (antialiasing; 1: off).

  Returns:
    (height, width, 3) uint8.
  """
  k = int(supersample)
  w, h = geom.width * k, geom.height * k
  px = lambda xy: geom.world_to_px(xy) * k  # world -> supersampled pixels
  sc = geom.scale * k
  img = Image.new("RGB", (w, h), BACKGROUND)
  d = ImageDraw.Draw(img)
  # Arena floor and walls.
  (x0, y0), (x1, y1) = (
    px((-geom.half_width_m, geom.half_height_m)),
    px((geom.half_width_m, -geom.half_height_m)),
  )
  wall = max(2, round(2.5 * k))
  d.rectangle([x0 - wall, y0 - wall, x1 + wall, y1 + wall], fill=WALL)
  d.rectangle([x0, y0, x1, y1], fill=FLOOR)
  # Obstacles; a moving goal's path and final goal ring; the goal disc.
  for poly in geom.obstacles:
    d.polygon([tuple(q) for q in px(poly)], fill=OBSTACLE_FILL, outline=WALL, width=max(1, k))
  gr = geom.goal_radius_m * sc
  if geom.waypoints is not None:
    if len(geom.waypoints) > 1:
      d.line([tuple(q) for q in px(geom.waypoints)], fill=GOAL_EDGE, width=max(1, k))
    fx, fy = px(geom.waypoints[-1])
    d.ellipse([fx - gr, fy - gr, fx + gr, fy + gr], outline=GOAL_EDGE, width=max(1, k))
  gx, gy = px(goal_at(geom, frame))
  d.ellipse(
    [gx - gr, gy - gr, gx + gr, gy + gr], fill=GOAL_FILL, outline=GOAL_EDGE, width=max(1, k)
  )
  # Cones of sight, translucent, under everything that moves.
  robots = np.asarray(frame["robot_pose"], float)[: geom.n_robots]
  beh = np.asarray(frame["behaviour"])[: geom.n_robots]
  ok = np.all(np.isfinite(robots), axis=1)
  over = Image.new("RGBA", (w, h), (0, 0, 0, 0))
  od = ImageDraw.Draw(over)
  cr = geom.camera_range_m * sc
  fov = math.degrees(2 * geom.half_fov_rad)
  for (x, y, th), b, good in zip(robots, beh, ok, strict=True):
    if not good:
      continue
    cx, cy = px((x, y))
    box = [cx - cr, cy - cr, cx + cr, cy + cr]
    fill = (*behaviour_colour(b), CONE_ALPHA)
    if fov >= 359.9:
      od.ellipse(box, fill=fill)
    else:  # Pillow's angles are clockwise in the image, i.e. minus the world's
      a = -math.degrees(th)
      od.pieslice(box, a - 0.5 * fov, a + 0.5 * fov, fill=fill)
  floor = (math.ceil(x0), math.ceil(y0), math.floor(x1) + 1, math.floor(y1) + 1)
  region = Image.alpha_composite(img.crop(floor).convert("RGBA"), over.crop(floor))
  img.paste(region.convert("RGB"), floor[:2])  # the cones are clipped to the arena
  d = ImageDraw.Draw(img)
  # The object's path so far.
  trail = np.asarray(trail, float).reshape(-1, 2)
  trail = trail[np.all(np.isfinite(trail), axis=1)]
  if len(trail) >= 2:
    d.line([tuple(p) for p in px(trail)], fill=TRAIL, width=max(1, round(1.5 * k)), joint="curve")
  # The object, with a line from its centre along its orientation.
  ox, oy, oth = (float(v) for v in np.asarray(frame["obj_pose"], float))
  if math.isfinite(ox + oy + oth):
    c, s_ = math.cos(oth), math.sin(oth)
    if geom.object_polygon_m is None:
      cx, cy = px((ox, oy))
      r = geom.object_radius_m * sc
      d.ellipse(
        [cx - r, cy - r, cx + r, cy + r], fill=OBJECT_FILL, outline=OBJECT_EDGE, width=max(1, k)
      )
    else:
      rot = np.array([[c, -s_], [s_, c]])
      verts = px(geom.object_polygon_m @ rot.T + np.array([ox, oy]))
      d.polygon([tuple(p) for p in verts], fill=OBJECT_FILL, outline=OBJECT_EDGE, width=max(1, k))
    tip = px((ox + 0.85 * geom.object_radius_m * c, oy + 0.85 * geom.object_radius_m * s_))
    d.line([tuple(px((ox, oy))), tuple(tip)], fill=OBJECT_MARK, width=max(1, round(1.5 * k)))
  # Robots, coloured by behaviour, with a heading line from the centre past the rim.
  rr = geom.robot_radius_m * sc
  failed = np.asarray(frame.get("failed", np.zeros(len(ok), bool)))[: geom.n_robots]
  for (x, y, th), b, good, dead in zip(robots, beh, ok, failed, strict=True):
    if not good:
      continue
    cx, cy = px((x, y))
    d.ellipse(
      [cx - rr, cy - rr, cx + rr, cy + rr],
      fill=FAILED_ROBOT if dead else behaviour_colour(b),
      outline=ROBOT_EDGE,
      width=max(1, k // 2),
    )
    hx, hy = px(
      (x + 1.5 * geom.robot_radius_m * math.cos(th), y + 1.5 * geom.robot_radius_m * math.sin(th))
    )
    d.line([(cx, cy), (hx, hy)], fill=ROBOT_EDGE, width=max(1, k))
  _draw_header(d, geom, frame, k)
  if results is not None:
    _draw_results(d, geom, results, k)
  if k > 1:
    img = img.reduce(k)
  return np.asarray(img, np.uint8)


def _draw_header(d: ImageDraw.ImageDraw, geom: Geometry, frame: dict, k: int) -> None:
  fpx = _font_px(geom.width)
  font = _font(fpx * k)
  pad = max(3, geom.width // 160) * k
  t = float(np.asarray(frame["steps"])) * geom.control_period_s
  line1 = f"t = {t:.1f} s"
  if geom.label:
    line1 = f"{geom.label}   {line1}"
  line2 = (
    f"path {_fmt(frame['path_length_m'], '.2f')} m   "
    f"ang. err {_fmt(np.degrees(float(np.asarray(frame['angular_error_rad']))), '.1f')} deg"
  )
  d.text((pad, pad), line1, fill=TEXT, font=font)
  d.text((pad, 2 * pad + fpx * k), line2, fill=TEXT, font=font)
  # Legends at the right of each line, if there is room: robot behaviours on the first, what
  # the object and the goal look like on the second.
  sw = fpx * k
  rows = (
    (pad, line1, [(behaviour_colour_of(n), ROBOT_EDGE, "rect", t) for n, t in LEGEND]),
    (
      2 * pad + fpx * k,
      line2,
      [(OBJECT_FILL, OBJECT_EDGE, "rect", "object"), (GOAL_FILL, GOAL_EDGE, "disc", "goal")],
    ),
  )
  for y, line, items in rows:
    widths = [sw + pad + d.textlength(text, font=font) + 3 * pad for *_, text in items]
    x = geom.width * k - pad - sum(widths)
    if x < pad + d.textlength(line, font=font) + 2 * pad:
      continue
    for (fill, edge, mark, text), wd in zip(items, widths, strict=True):
      box = [x, y + sw // 6, x + sw * 2 // 3, y + sw * 5 // 6]
      (d.ellipse if mark == "disc" else d.rectangle)(box, fill=fill, outline=edge)
      d.text((x + sw * 2 // 3 + pad, y), text, fill=TEXT, font=font)
      x += wd


def _draw_results(d: ImageDraw.ImageDraw, geom: Geometry, res: dict, k: int) -> None:
  fpx = _font_px(geom.width) * k
  font = _font(fpx)
  lines = results_lines(res)
  pad = fpx // 2
  tw = max(d.textlength(t, font=font) for t in lines)
  bw, bh = tw + 2 * pad, len(lines) * (fpx + pad // 2) + 2 * pad
  cx = 0.5 * geom.width * k
  cy = (geom.header + 0.5 * (geom.height - geom.header)) * k
  x0, y0 = cx - 0.5 * bw, cy - 0.5 * bh
  colour = {"SUCCESS": (40, 140, 60), "TIMEOUT": (170, 110, 20)}.get(lines[0], (180, 40, 40))
  d.rectangle([x0, y0, x0 + bw, y0 + bh], fill=(255, 255, 255), outline=colour, width=2 * k)
  for i, t in enumerate(lines):
    d.text(
      (x0 + pad, y0 + pad + i * (fpx + pad // 2)), t, font=font, fill=colour if i == 0 else TEXT
    )


def tile(images: Sequence[np.ndarray], rows: int, cols: int, gap: int = 4) -> np.ndarray:
  """Tiles equal-sized frames row by row into a rows x cols grid (blank where none is left)."""
  h, w, _ = images[0].shape
  out = np.empty((rows * h + (rows - 1) * gap, cols * w + (cols - 1) * gap, 3), np.uint8)
  out[:] = GRID_GAP
  for i in range(rows * cols):
    r, c = divmod(i, cols)
    y, x = r * (h + gap), c * (w + gap)
    out[y : y + h, x : x + w] = images[i] if i < len(images) else BACKGROUND
  return out


def pad_to_block(img: np.ndarray, block: int = MACRO_BLOCK) -> np.ndarray:
  """Pads the bottom and right edges with background so both sides are multiples of ``block``."""
  h, w, _ = img.shape
  hh, ww = -(-h // block) * block, -(-w // block) * block
  if (hh, ww) == (h, w):
    return img
  out = np.empty((hh, ww, 3), np.uint8)
  out[:] = BACKGROUND
  out[:h, :w] = img
  return out


def frame_of(recording: dict, i: int, arena: int) -> dict:
  """Recorded frame ``i`` of one arena (arrays with the two leading axes removed)."""
  return {k: v[i, arena] for k, v in recording.items()}


def results_row(table: dict, arena: int) -> dict:
  return {
    k: table[k][arena]
    for k in (
      "status",
      "time_s",
      "path_efficiency",
      "path_length_m",
      "angular_error_deg",
      "diverged_at_s",
    )
    if k in table
  }


def iter_frames(
  geoms: Sequence[Geometry],
  recording: dict,
  table: dict,
  *,
  grid: tuple[int, int] | None = None,
  hold_frames: int = 0,
  supersample: int = 2,
) -> Iterator[np.ndarray]:
  """Every frame of a video of a recorded batch, one at a time (long trials stay small).

  Args:
    geoms: one ``Geometry`` per arena to show (arena a is ``recording[...][:, a]``), same size.
    recording: ``Result.recording``.
    table: ``Result.table`` (per-arena results, shown in a tile once its arena is done).
    grid: (rows, cols) tiling; default (1, n): the arenas side by side.
    hold_frames: extra copies of the last frame, so the results stay on screen.
    supersample: see ``draw_frame``.

  Yields:
    (H, W, 3) uint8 frames, sides padded to multiples of 16: ``n_recorded + hold_frames``.
  """
  n_frames = recording["steps"].shape[0]
  n = len(geoms)
  rows, cols = grid or (1, n)
  if rows * cols < n:
    raise ValueError(f"a {rows} x {cols} grid cannot show {n} arenas")
  obj = np.asarray(recording["obj_pose"])
  done = np.asarray(recording["done"])
  frozen: dict[int, np.ndarray] = {}  # a finished arena's state no longer changes
  img = None
  for i in range(n_frames):
    tiles = []
    for a, g in enumerate(geoms):
      if a in frozen:
        tiles.append(frozen[a])
        continue
      last = i == n_frames - 1
      res = results_row(table, a) if (done[i, a] or last) else None
      t = draw_frame(g, frame_of(recording, i, a), obj[: i + 1, a, :2], res, supersample)
      if done[i, a] and i > 0 and done[i - 1, a]:
        frozen[a] = t
      tiles.append(t)
    img = pad_to_block(tiles[0] if (rows, cols) == (1, 1) else tile(tiles, rows, cols))
    yield img
  for _ in range(max(0, int(hold_frames))):
    yield img


def render_frames(
  geoms: Sequence[Geometry], recording: dict, table: dict, **kw
) -> list[np.ndarray]:
  """``iter_frames`` as a list (arguments as there)."""
  return list(iter_frames(geoms, recording, table, **kw))


def write_video(frames: Iterable[np.ndarray], path: Path, fps: float) -> Path:
  """Writes an MP4 (H.264 through imageio-ffmpeg) or, for a .gif path, a looping GIF.

  Frames are consumed one at a time for an MP4; a GIF (Pillow) holds every frame until written,
  so it suits short clips.
  """
  from mjx_swarm import store

  path = Path(path)
  path.parent.mkdir(parents=True, exist_ok=True)
  frames = iter(frames)
  with store.atomic(path) as tmp:  # a video cut short by an error or Ctrl-C is not left behind
    if path.suffix.lower() == ".gif":
      first = Image.fromarray(next(frames))
      first.save(
        tmp,
        save_all=True,
        append_images=(Image.fromarray(f) for f in frames),
        duration=round(1000 / fps),
        loop=0,
        optimize=False,
      )
      return path
    import imageio.v2 as iio

    with warnings.catch_warnings():
      # imageio-ffmpeg starts ffmpeg with fork + exec, which JAX warns about; exec follows.
      warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
      _write_mp4(iio, frames, tmp, fps)
  return path


def _write_mp4(iio, frames, path: Path, fps: float) -> None:
  with iio.get_writer(
    path,
    format="FFMPEG",
    mode="I",
    fps=fps,
    codec="libx264",
    quality=7,
    pixelformat="yuv420p",
    macro_block_size=MACRO_BLOCK,
    ffmpeg_log_level="error",
  ) as w:
    for f in frames:
      w.append_data(f)


# --- trials to render -------------------------------------------------------------------------


@dataclasses.dataclass
class Job:
  """The arenas of one video: a scenario and a trial seed each, and labels."""

  scenarios: list[config.Scenario]
  seeds: list[int]
  labels: list[str]
  n_slots: int | None = None
  expected: list[dict] | None = None  # the results table's rows, when replaying
  backend: str = "mujoco"  # the engine: a replayed row's own, else the C engine


FIRST_SUCCESS_SEARCH = 8  # trials tried for a default render that shows the transport working


def first_success(
  s: config.Scenario, seed: int, point: int, n: int = FIRST_SUCCESS_SEARCH
) -> int | None:
  """The first of trials 0..n-1 of ``s`` (as ``run`` seeds them) that succeeds, or None; run
  as one batch on the CPU engine without recording."""
  from mjx_swarm import api

  df, _ = api.run_trials([s] * n, [point] * n, list(range(n)), seed, backend="mujoco")
  ok = df.index[df["status"] == "success"]
  return None if not len(ok) else int(df.loc[ok[0], "trial"])


def job_from_scenario(s: config.Scenario, seed: int, point: int, trials: Sequence[int]) -> Job:
  """Trials of one scenario with the trial seeds ``run`` uses: trial_seed(seed, point, trial)."""
  from mjx_swarm import rollout

  return Job(
    scenarios=[s] * len(trials),
    seeds=[rollout.trial_seed(seed, point, t) for t in trials],
    labels=[f"point {point} trial {t}" for t in trials],
  )


def read_table(path: Path):
  """A results table: a folder with trials.parquet (or trials.csv), or the file itself."""
  from mjx_swarm import results

  return results.read_trials(path)


def scenario_of_row(row) -> config.Scenario:
  """The scenario of one results row (its columns named as the Scenario fields)."""
  return config.make(
    **{name: config.coerce(name, row[name]) for name in config.FIELDS if name in row.index}
  )


def job_from_results(path: Path, point: int, trials: Sequence[int]) -> Job:
  """The trials (point, trial) of a results table, replayed from their rows' parameters and seed.

  Robot slots are the rows' ``n_slots`` (the table's largest robot count in a table written
  without that column, as sweeps then padded), so the padding (and so the physics) matches the
  run that wrote the table.
  """
  df = read_table(path)
  for col in ("point_id", "trial", "seed", "n_robots"):
    if col not in df.columns:
      raise ValueError(f"{path}: the results table has no {col!r} column")
  scenarios, seeds, labels, expected, slots = [], [], [], [], []
  for t in trials:
    rows = df[(df["point_id"] == point) & (df["trial"] == t)]
    if rows.empty:
      have = sorted(set(zip(df["point_id"].astype(int), df["trial"].astype(int), strict=True)))
      raise ValueError(
        f"{path}: no row with point_id {point} and trial {t} "
        f"(the table has {len(have)} (point, trial) pairs, e.g. {have[:5]})"
      )
    row = rows.iloc[0]
    # Tables written before the n_slots column padded every arena to the largest count.
    slots.append(int(row["n_slots"]) if "n_slots" in row.index else int(df["n_robots"].max()))
    scenarios.append(scenario_of_row(row))
    seeds.append(int(row["seed"]))
    labels.append(f"point {point} trial {t}")
    expected.append(
      {
        k: row[k]
        for k in ("status", "time_s", "path_length_m", "angular_error_deg")
        if k in row.index
      }
    )
  backend = str(df["backend"].iloc[0]) if "backend" in df.columns else "mujoco"
  return Job(
    scenarios=scenarios,
    seeds=seeds,
    labels=labels,
    n_slots=max(slots),
    expected=expected,
    backend=backend,
  )


def simulate(job: Job, every: int):
  """Runs the job's arenas as one batch on its engine, recording every ``every`` steps.

  On an MJX engine a lone arena is padded to two, as ``sweep.replay`` pads it, so that a
  replayed row computes what its sweep computed; the padding is neither recorded nor returned.
  """
  from mjx_swarm import rollout

  n = len(job.scenarios)
  pad = 1 if job.backend != "mujoco" and n == 1 else 0
  prep = rollout.prepare(
    job.scenarios + job.scenarios[:pad], job.seeds + job.seeds[:pad], n_slots=job.n_slots
  )
  res = rollout.run(
    prep, backend=job.backend, record_every=max(1, int(every)), record_arenas=n if pad else None
  )
  if pad:
    res = dataclasses.replace(res, table={k: v[:n] for k, v in res.table.items()})
  return res


def render_job(
  job: Job,
  *,
  every: int = 5,
  width: int = 640,
  grid=None,
  hold_frames: int = 0,
  supersample: int = 2,
):
  """Simulates a job and draws its video. Returns (frames, rollout.Result)."""
  result = simulate(job, every)
  geoms = [geometry(s, width, label) for s, label in zip(job.scenarios, job.labels, strict=True)]
  frames = render_frames(
    geoms,
    result.recording,
    result.table,
    grid=grid,
    hold_frames=hold_frames,
    supersample=supersample,
  )
  return frames, result


def grid_shape(n: int) -> tuple[int, int]:
  """A near-square (rows, cols) grid for n arenas, wider than tall."""
  cols = math.ceil(math.sqrt(n))
  return math.ceil(n / cols), cols
