"""The ui server without a browser: access control (direct ASGI calls) and form checks."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

from mjx_swarm import config, ui


def asgi_call(app, scope_type: str, client, headers=None, path: str = "/"):
  """Calls an ASGI app once with a fake connection; returns the messages it sent."""
  headers = headers if headers is not None else {"host": "127.0.0.1:8765"}
  scope = {
    "type": scope_type,
    "asgi": {"version": "3.0"},
    "http_version": "1.1",
    "scheme": "ws" if scope_type == "websocket" else "http",
    "method": "GET",
    "path": path,
    "raw_path": path.encode(),
    "query_string": b"",
    "root_path": "",
    "headers": [(k.encode(), v.encode()) for k, v in headers.items()],
    "client": client,
    "server": ("127.0.0.1", 8765),
  }
  if scope_type == "websocket":
    scope["subprotocols"] = []
  sent = []
  finished = asyncio.Event()
  incoming = [
    {"type": "websocket.connect"}
    if scope_type == "websocket"
    else {"type": "http.request", "body": b"", "more_body": False}
  ]

  async def receive():
    if incoming:
      return incoming.pop(0)
    if scope_type == "http":  # the client stays until the response is complete
      await finished.wait()
    await asyncio.sleep(0.05)
    return (
      {"type": "websocket.disconnect", "code": 1000}
      if scope_type == "websocket"
      else {"type": "http.disconnect"}
    )

  async def send(msg):
    sent.append(msg)
    if msg["type"] == "http.response.body" and not msg.get("more_body", False):
      finished.set()

  asyncio.run(asyncio.wait_for(app(scope, receive, send), 10))
  return sent


def http_status(sent) -> int:
  return next(m["status"] for m in sent if m["type"] == "http.response.start")


def body(sent) -> bytes:
  return b"".join(m.get("body", b"") for m in sent if m["type"] == "http.response.body")


@pytest.mark.parametrize(
  "client",
  [
    ("10.1.2.3", 1234),
    ("192.168.0.7", 5),
    ("::ffff:10.0.0.1", 9),
    ("2001:db8::1", 7),
    ("testclient", 50000),
  ],
)
def test_non_loopback_client_refused_with_403(client):
  app = ui.make_app()
  sent = asgi_call(app, "http", client)
  assert http_status(sent) == 403
  assert b"not on this machine" in body(sent)
  sent = asgi_call(app, "http", client, path="/api/variables")
  assert http_status(sent) == 403


def test_non_loopback_websocket_refused():
  sent = asgi_call(ui.make_app(), "websocket", ("10.1.2.3", 1234), path="/ws")
  assert sent and sent[0]["type"] == "websocket.close"  # closed during the handshake: HTTP 403
  assert not any(m["type"] == "websocket.accept" for m in sent)


@pytest.mark.parametrize(
  "client", [("127.0.0.1", 40000), ("::1", 40000), ("::ffff:127.0.0.1", 40000)]
)
def test_loopback_client_gets_the_page(client):
  sent = asgi_call(ui.make_app(), "http", client)
  assert http_status(sent) == 200
  assert b"<canvas" in body(sent)


def test_allow_remote_admits_other_clients():
  app = ui.make_app(allow_remote=True)
  sent = asgi_call(app, "http", ("10.1.2.3", 1234), headers={"host": "10.0.0.5:8765"})
  assert http_status(sent) == 200


def test_testclient_with_remote_client_is_refused():
  from starlette import testclient

  with testclient.TestClient(ui.make_app(), client=("10.1.2.3", 1234)) as c:
    assert c.get("/").status_code == 403
  with testclient.TestClient(
    ui.make_app(), client=("127.0.0.1", 1234), base_url="http://127.0.0.1:8765"
  ) as c:
    r = c.get("/api/variables")
    assert r.status_code == 200
    names = [v["name"] for v in r.json()["variables"]]
    assert names == list(config.FIELDS)


def test_dns_rebinding_host_and_foreign_origin_refused():
  app = ui.make_app()
  sent = asgi_call(app, "http", ("127.0.0.1", 1), headers={"host": "evil.example:8765"})
  assert http_status(sent) == 403
  sent = asgi_call(
    app,
    "websocket",
    ("127.0.0.1", 1),
    path="/ws",
    headers={"host": "127.0.0.1:8765", "origin": "http://evil.example"},
  )
  assert sent[0]["type"] == "websocket.close"
  sent = asgi_call(app, "http", ("127.0.0.1", 1), headers={"host": "[::1]:8765"})
  assert http_status(sent) == 200


def test_is_loopback():
  assert ui.is_loopback("127.0.0.1") and ui.is_loopback("127.5.0.1") and ui.is_loopback("::1")
  assert ui.is_loopback("::ffff:127.0.0.1")
  assert not ui.is_loopback("10.1.2.3") and not ui.is_loopback(None)
  assert not ui.is_loopback("localhost.evil") and not ui.is_loopback("")


def test_check_names_the_field_with_the_simulators_message():
  s, errors, error = ui.check({"n_robots": "-3"})
  assert s is None and error is None
  assert "n_robots" in errors and "outside the allowed range" in errors["n_robots"]
  s, errors, _ = ui.check({"n_robots": "400"})
  assert "do not fit" in errors["n_robots"]
  s, errors, _ = ui.check({"object_size_m": "abc"})
  assert "expected a number" in errors["object_size_m"]
  s, errors, _ = ui.check({"object_shape": "polygon", "object_vertices": "[[0,0],[1,0]"})
  assert "object_vertices" in errors
  s, errors, error = ui.check(
    {
      "n_robots": "5",
      "object_shape": "square",
      "timeout_s": "3",
      "robot_collisions": True,
      "object_vertices": "",
    }
  )
  assert s is not None and not errors and error is None
  assert (s.n_robots, s.object_shape, s.timeout_s) == (5, "square", 3.0)


def test_variables_are_json_with_a_group_each():
  vs = ui.variables()
  json.dumps(vs)
  assert [v["name"] for v in vs] == list(config.FIELDS)
  assert {v["group"] for v in vs} >= {"robots", "object", "arena", "simulation"}
  shape = next(v for v in vs if v["name"] == "object_shape")
  assert shape["choices"] and "square" in shape["choices"]


def test_the_page_reads_only_geometry_the_server_sends():
  """Every field ui.js reads of an arena's geometry (``g.NAME`` in layoutOf and drawArena) is
  a key of geometry_of's message, named as the scenario's (and Params') own fields."""
  import re

  js = (Path(ui.__file__).parent / "ui_static" / "ui.js").read_text(encoding="utf-8")
  start = js.index("function layoutOf(g")
  body = js[start : js.index("\n}\n", js.index("function drawArena(")) + 2]
  read = set(re.findall(r"\bg\.(\w+)", body))
  for shape in ("circle", "rectangle"):
    sent = ui.geometry_of(config.make(object_shape=shape))
    assert read and read <= set(sent), read - set(sent)
  assert {"arena_width_m", "goal_radius_m", "object_radius_m", "robot_radius_m"} <= read
