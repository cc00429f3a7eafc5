"""``mjx-swarm ui``: a local web page to set up a scenario and watch trials live.

Starlette serves the page (``ui_static/``: plain HTML + JS, no build step) and a WebSocket. The
simulation runs in this process on the CPU engine (``rollout.MujocoStepper``), stepped in a
worker thread (at most one frame's time per call, so stop and reset take effect at once), and
each state is sent to the page as a JSON message; the page draws it on a canvas as
``mjx-swarm render`` does.

Every message gets a reply. One that is not a JSON object (a list, ``NaN``, a binary frame), or
that holds a bad value (``Infinity``, a list for a number, a speed above ``MAX_SPEED``), is
answered by ``invalid`` with the error naming the field.

WebSocket messages (JSON objects, ``type`` names the message):

page -> server
  validate {values}            check the form with ``config.make``; answered by ``validation``
  start {values, arenas, seed, speed}
  pause / resume / reset / stop answered by status
  speed {value}                simulated seconds per real second, 0 to MAX_SPEED; 0 = as fast
                               as possible; answered by speed {value}
server -> page
  validation {errors: {field: message}, error}   (``error``: a message naming no field)
  invalid {errors, error}      the start was refused: the form has a bad value
  status {state, message}      idle, compiling, running, paused, finished, error
  scene {arenas: [geometry], rows, cols}
  frame {arenas: [{robots: [[x, y, heading, behaviour]...], obj: [x, y, theta], done,
         time_s, path_length_m, angular_error_deg}]}
  results {final, arenas: [{status, time_s, path_efficiency, angular_error_deg} | null]}

Access: the server binds 127.0.0.1 and ``LocalOnly`` refuses (HTTP 403) any client whose address
is not loopback, and any request whose Host header is not a loopback name (DNS rebinding), unless
``--allow-remote``. A WebSocket whose Origin differs from its Host is refused in either case.

About 520 lines: the server, the WebSocket protocol with its validation, and the worker that
steps the batch, which share the session state.
"""

from __future__ import annotations

import asyncio
import ipaddress
import json
import math
import re
import threading
import time
from pathlib import Path
from urllib.parse import urlsplit

from starlette.applications import Starlette
from starlette.requests import HTTPConnection, Request
from starlette.responses import FileResponse, JSONResponse, PlainTextResponse
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from mjx_swarm import config

STATIC = Path(__file__).resolve().parent / "ui_static"
MAX_ARENAS = 9
FRAME_S = 0.05  # target time between frames sent to the page (20 per second)
# Simulated seconds per real second. The worker never runs longer than one frame per call
# whatever the speed (``_advance``); this bound keeps the number a page can ask for meaningful.
MAX_SPEED = 1e4
MAX_MESSAGE_CHARS = 1 << 20  # a form is a few kB
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")
# Form sections: a section starts at its first field and runs until the next one.
GROUP_STARTS = {
  "n_robots": "robots",
  "camera_range_m": "sensing",
  "circle_distance_m": "behaviour",
  "object_shape": "object",
  "arena_width_m": "arena",
  "controller": "simulation",
}
LEGEND = (
  ("push_to_goal", "push to goal"),
  ("approach_object", "approach / circle object"),
  ("random_walk", "avoid obstacle / random walk"),
)


# --- access control ---------------------------------------------------------------------------


def is_loopback(host: str | None) -> bool:
  """Whether a client address is this machine's loopback (IPv4, IPv6, or IPv4-mapped IPv6)."""
  if host is None:
    return False
  try:
    ip = ipaddress.ip_address(host.strip("[]").split("%")[0])
  except ValueError:
    return False
  mapped = getattr(ip, "ipv4_mapped", None)
  return bool(ip.is_loopback or (mapped is not None and mapped.is_loopback))


def _host_name(host_header: str) -> str:
  """The name part of a Host header value ("127.0.0.1:8765" -> "127.0.0.1", "[::1]:80" -> "::1")."""
  h = host_header.strip().lower()
  if h.startswith("["):
    return h[1:].split("]", 1)[0]
  return h.rsplit(":", 1)[0] if h.count(":") == 1 else h


class LocalOnly:
  """ASGI middleware: refuses non-loopback clients with 403 unless ``allow_remote``.

  Also refuses, unless ``allow_remote``, a Host header that is not a loopback name (a page of
  another site reaching this server through DNS rebinding), and, always, a WebSocket whose Origin
  is not this server (another site's page opening a socket to it from the user's browser).
  """

  def __init__(self, app, allow_remote: bool = False):
    self.app, self.allow_remote = app, allow_remote

  def refusal(self, scope) -> str | None:
    conn = HTTPConnection(scope)
    host = conn.client.host if conn.client else None
    headers = conn.headers
    if not self.allow_remote:
      if not is_loopback(host):
        return f"client {host} is not on this machine (start the ui with --allow-remote)"
      if _host_name(headers.get("host", "")) not in LOOPBACK_NAMES:
        return "Host header is not a loopback name (start the ui with --allow-remote)"
    origin = headers.get("origin")
    if scope["type"] == "websocket" and origin and origin != "null":
      if urlsplit(origin).netloc.lower() != headers.get("host", "").lower():
        return f"WebSocket origin {origin} is not this server"
    return None

  async def __call__(self, scope, receive, send):
    if scope["type"] in ("http", "websocket"):
      why = self.refusal(scope)
      if why is not None:
        if scope["type"] == "http":
          await PlainTextResponse(f"403 forbidden: {why}\n", status_code=403)(scope, receive, send)
        else:  # closing during the handshake makes the server answer HTTP 403
          await send({"type": "websocket.close", "code": 1008, "reason": why[:120]})
        return
    await self.app(scope, receive, send)


# --- form values ------------------------------------------------------------------------------


def variables() -> list[dict]:
  """``config.describe()`` made JSON-friendly, with the form section of each variable."""
  out, group = [], "robots"
  for v in config.describe():
    group = GROUP_STARTS.get(v["name"], group)
    d = dict(v, group=group)
    d["choices"] = list(v["choices"]) if v["choices"] is not None else None
    if isinstance(d["default"], tuple):
      d["default"] = json.dumps(d["default"])
    out.append(d)
  return out


def field_of_message(msg: str) -> str | None:
  """The scenario variable a ``ScenarioError`` message starts with, if any."""
  m = re.match(r"([a-z][a-z0-9_]*)", msg)
  return m.group(1) if m and m.group(1) in config.FIELDS else None


def parse_values(raw: dict) -> dict:
  """Form values (strings, numbers, booleans) to ``config.make`` arguments.

  Raises:
    config.ScenarioError naming the field when a value is not a number, not JSON...
  """
  if not isinstance(raw, dict):
    raise config.ScenarioError("values: expected an object of scenario variables")
  out = {}
  for name, v in raw.items():
    if isinstance(v, NonFinite):
      raise config.ScenarioError(f"{name}: must be finite, got {v!r}")
    # config.make names an unknown variable, among all that are unknown
    out[name] = config.coerce(name, v) if name in config.FIELDS else v
  return out


def check(raw: dict) -> tuple[config.Scenario | None, dict, str | None]:
  """(scenario, {field: message}, message naming no field) for form values."""
  try:
    return config.make(**parse_values(raw)), {}, None
  except config.ScenarioError as e:
    msg = str(e)
    field = field_of_message(msg)
    return None, ({field: msg} if field else {}), (None if field else msg)


class NonFinite:
  """What a JSON ``NaN``, ``Infinity`` or ``-Infinity`` parses to, so that the field holding it
  is named in the error (``json.loads`` would otherwise give a float that passes as a number)."""

  def __init__(self, text: str):
    self.text = text

  def __repr__(self) -> str:
    return self.text


def parse_message(text) -> dict:
  """A page message as a dict; ``config.ScenarioError`` for anything that is not a JSON object."""
  if not isinstance(text, str):
    raise config.ScenarioError("message: expected JSON text, got a binary frame")
  if len(text) > MAX_MESSAGE_CHARS:
    raise config.ScenarioError(f"message: longer than {MAX_MESSAGE_CHARS} characters")
  try:
    msg = json.loads(text, parse_constant=NonFinite)
  except (json.JSONDecodeError, RecursionError) as e:
    raise config.ScenarioError(f"message: not valid JSON ({getattr(e, 'msg', e)})") from None
  if not isinstance(msg, dict):
    got = repr(msg) if isinstance(msg, NonFinite) else type(msg).__name__
    raise config.ScenarioError(f"message: expected a JSON object, got {got}")
  return msg


def check_number(where: str, v, lo: float, hi: float, integer: bool = False):
  """A start/speed number from the page (a number or numeric string) in [lo, hi]."""
  kind = "an integer" if integer else "a number"
  lo, hi = (int(lo), int(hi)) if integer else (lo, hi)
  if isinstance(v, str):
    try:
      v = float(v) if v.strip() else v
    except ValueError:
      pass
  if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
    raise config.ScenarioError(f"{where}: expected {kind} from {lo} to {hi}, got {v!r}")
  if integer and not float(v).is_integer():
    raise config.ScenarioError(f"{where}: expected {kind} from {lo} to {hi}, got {v!r}")
  if not lo <= v <= hi:
    raise config.ScenarioError(f"{where}: {v!r} is outside {lo} to {hi}")
  return int(v) if integer else float(v)


# --- simulation session -----------------------------------------------------------------------


def _num(x, nd: int = 4):
  x = float(x)
  return round(x, nd) if math.isfinite(x) else None


def geometry_of(s: config.Scenario) -> dict:
  """What the page needs to draw one arena of scenario ``s`` (SI units, radians)."""
  from mjx_swarm import render

  facts = render.arena_facts(s)
  if facts["object_polygon_m"] is not None:
    facts["object_polygon_m"] = facts["object_polygon_m"].round(5).tolist()
  return dict(
    arena_width_m=s.arena_width_m,
    arena_height_m=s.arena_height_m,
    goal_pos=list(s.goal_pos),
    **facts,
  )


def frame_message(frame: dict, n_robots: int, control_dt: float) -> dict:
  """A ``frame`` message of a batch from ``MujocoStepper.frame()``."""
  arenas = []
  for a in range(frame["steps"].shape[0]):
    rp = frame["robot_pose"][a, :n_robots]
    beh = frame["behaviour"][a, :n_robots]
    arenas.append(
      dict(
        robots=[[_num(x), _num(y), _num(h), int(b)] for (x, y, h), b in zip(rp, beh, strict=True)],
        obj=[_num(v) for v in frame["obj_pose"][a]],
        done=bool(frame["done"][a]),
        time_s=_num(int(frame["steps"][a]) * control_dt, 3),
        path_length_m=_num(frame["path_length_m"][a]),
        angular_error_deg=_num(math.degrees(float(frame["angular_error_rad"][a])), 2),
      )
    )
  return dict(type="frame", arenas=arenas)


def results_of(table: dict, done) -> list[dict | None]:
  out = []
  for a, d in enumerate(done):
    if not d:
      out.append(None)
      continue
    out.append(
      dict(
        status=str(table["status"][a]),
        time_s=_num(table["time_s"][a], 3),
        path_efficiency=_num(table["path_efficiency"][a]),
        angular_error_deg=_num(table["angular_error_deg"][a], 2),
      )
    )
  return out


class Session:
  """One page's simulation: at most one batch at a time, started, paused and reset by messages."""

  def __init__(self, ws: WebSocket):
    self.ws = ws
    self.task: asyncio.Task | None = None
    self.running = asyncio.Event()
    self.speed = 10.0
    self.lock = asyncio.Lock()  # one sender at a time
    self.halt = threading.Event()  # set: the worker thread returns at its next control step
    self.worker: asyncio.Future | None = None  # the worker thread's call in progress

  async def send(self, msg: dict) -> None:
    async with self.lock:
      await self.ws.send_text(json.dumps(msg, allow_nan=False))

  async def status(self, state: str, message: str = "") -> None:
    await self.send(dict(type="status", state=state, message=message))

  async def invalid(self, e: config.ScenarioError) -> None:
    """The reply to a message that is refused: the error, with its field where it names one."""
    msg = str(e)
    field = field_of_message(msg)
    await self.send(dict(type="invalid", errors={field: msg} if field else {}, error=msg))

  def state(self) -> str:
    if self.task is None:
      return "idle"
    if self.task.done():
      return "finished"
    return "running" if self.running.is_set() else "paused"

  async def handle(self, msg: dict) -> None:
    """Answers one message; every message gets at least one reply."""
    kind = msg.get("type")
    if kind == "validate":
      _, errors, error = check(msg.get("values", {}))
      await self.send(dict(type="validation", errors=errors, error=error))
    elif kind == "start":
      await self.start(msg)
    elif kind == "pause":
      if self.task and not self.task.done():
        self.running.clear()
      await self.status(self.state())
    elif kind == "resume":
      if self.task and not self.task.done():
        self.running.set()
      await self.status(self.state())
    elif kind in ("reset", "stop"):
      await self.stop()
      await self.status("idle", kind)
    elif kind == "speed":
      try:
        self.speed = check_number("speed", msg.get("value"), 0, MAX_SPEED)
      except config.ScenarioError as e:
        await self.invalid(e)
        return
      await self.send(dict(type="speed", value=self.speed))
    else:
      await self.status("error", f"unknown message type {kind!r}")

  async def start(self, msg: dict) -> None:
    scenario, errors, error = check(msg.get("values", {}))
    try:
      n = check_number("arenas", msg.get("arenas", 1), 1, MAX_ARENAS, integer=True)
      seed = check_number("seed", msg.get("seed", 0), 0, config.SEED_MAX, integer=True)
      speed = check_number("speed", msg.get("speed", self.speed), 0, MAX_SPEED)
    except config.ScenarioError as e:
      error = str(e)
      errors = {**errors, field_of_message(error) or error.split(":")[0]: error}
    if scenario is None or error:
      await self.send(dict(type="invalid", errors=errors, error=error))
      await self.status("idle", "not started: fix the highlighted values")
      return
    await self.stop()
    self.speed = speed
    self.running.set()
    self.halt = threading.Event()
    self.task = asyncio.create_task(self.simulate(scenario, n, seed, self.halt))

  async def stop(self) -> None:
    """Stops the batch: the worker thread sees ``halt`` at its next control step and returns,
    and this waits for it, so no thread is left stepping after a reset."""
    self.halt.set()
    self.running.set()  # a paused batch wakes to see the halt
    if self.task and not self.task.done():
      self.task.cancel()
      try:
        await self.task
      except asyncio.CancelledError:
        pass
      except Exception:  # noqa: BLE001 - already reported to the page by simulate
        pass
    worker, self.worker, self.task = self.worker, None, None
    if worker is not None and not worker.done():
      await asyncio.wait([worker])

  async def work(self, fn, *args):
    """``fn(*args)`` in a worker thread, remembered so that ``stop`` can wait for it."""
    self.worker = asyncio.get_running_loop().run_in_executor(None, fn, *args)
    return await asyncio.shield(self.worker)

  async def simulate(self, s: config.Scenario, n: int, seed: int, halt: threading.Event) -> None:
    from mjx_swarm import metrics, rollout

    try:
      await self.status("compiling", "building the arenas and compiling the controller")
      seeds = [rollout.trial_seed(seed, 0, t) for t in range(n)]
      prep = await self.work(rollout.prepare, [s] * n, seeds)
      st = await self.work(rollout.MujocoStepper, prep)
      rows = math.ceil(n / math.ceil(math.sqrt(n)))
      await self.send(
        dict(
          type="scene",
          arenas=[geometry_of(s)] * n,
          rows=rows,
          cols=math.ceil(n / rows),
          seeds=seeds,
        )
      )
      dt = s.substeps * s.dt_s
      await self.send(frame_message(st.frame(), s.n_robots, dt))
      await self.status("running")
      owed, reported = 0.0, None
      while True:
        if not self.running.is_set():
          await self.running.wait()
        t0 = time.perf_counter()
        if halt.is_set():
          return
        if self.speed > 0:
          owed += self.speed * FRAME_S / dt
          k = int(owed)
        else:
          k = 10**9
        finished, taken = await self.work(_advance, st, k, t0 + FRAME_S, halt)
        owed = max(0.0, owed - taken) if self.speed > 0 and taken == k else 0.0
        frame = st.frame()
        await self.send(frame_message(frame, s.n_robots, dt))
        done = tuple(bool(d) for d in frame["done"])
        if any(done) and done != reported:  # an arena finished: its results so far
          reported = done
          table = metrics.to_table(st.carry.m, prep.params)
          await self.send(dict(type="results", final=all(done), arenas=results_of(table, done)))
        if finished or all(done):
          await self.status("finished")
          return
        await asyncio.sleep(max(0.0, FRAME_S - (time.perf_counter() - t0)))
    except asyncio.CancelledError:
      raise
    except Exception as e:  # shown on the page rather than lost in the server log
      try:
        await self.status("error", f"{type(e).__name__}: {e}")
      except Exception:  # noqa: BLE001 - the page has gone
        return
      raise


def _advance(st, k: int, until: float, halt: threading.Event | None = None) -> tuple[bool, int]:
  """Up to ``k`` control steps, stopping at wall time ``until`` or when ``halt`` is set, so one
  call never outlasts a frame by more than a control step whatever the speed. Returns (whether
  every arena finished, steps taken)."""
  for i in range(k):
    if st.advance():
      return True, i + 1
    if time.perf_counter() >= until or (halt is not None and halt.is_set()):
      return bool(st.done.all()), i + 1
  return bool(st.done.all()), k


# --- app --------------------------------------------------------------------------------------


async def index(_request: Request):
  return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})


async def api_variables(_request: Request):
  from mjx_swarm import controller

  return JSONResponse(
    dict(
      variables=variables(),
      behaviours=list(controller.BEHAVIOURS),
      colours={k: list(v) for k, v in controller.BEHAVIOUR_COLOURS.items()},
      legend=[
        dict(name=n, label=label, colour=list(controller.BEHAVIOUR_COLOURS[n]))
        for n, label in LEGEND
      ],
      max_arenas=MAX_ARENAS,
    )
  )


async def ws_endpoint(ws: WebSocket):
  await ws.accept()
  session = Session(ws)
  try:
    await session.status("idle")
    while True:
      frame = await ws.receive()
      if frame["type"] == "websocket.disconnect":
        break
      try:
        msg = parse_message(
          frame.get("text") if frame.get("text") is not None else frame.get("bytes")
        )
      except config.ScenarioError as e:
        await session.invalid(e)
        continue
      try:
        await session.handle(msg)
      except config.ScenarioError as e:
        await session.invalid(e)
  except WebSocketDisconnect:
    pass
  finally:
    await session.stop()


def make_app(allow_remote: bool = False):
  """The ASGI app: page, static files, variables and the WebSocket, behind ``LocalOnly``."""
  app = Starlette(
    routes=[
      Route("/", index),
      Route("/api/variables", api_variables),
      WebSocketRoute("/ws", ws_endpoint),
      Mount("/static", StaticFiles(directory=STATIC), name="static"),
    ]
  )
  return LocalOnly(app, allow_remote=allow_remote)
