"""Nothing lost, nothing crashes: bad input at every entry point, generated.

Bad values for every scenario field are generated from its declared type and range in
``config.Scenario`` (a seeded generator draws the out-of-range numbers), and each is given to
every entry point: the Python API, a ``--scenario`` TOML file, a sweep file's ``[base]``, a
command-line option and the UI's WebSocket. Each must give a clean error naming the field, with
nothing created. The other inputs (seeds, counts, files, folders, UI messages) are the
``OTHER_CASES`` below. README's "Reliability" table is generated from these cases
(``python tests/test_reliability.py --readme`` rewrites it; a test checks it is current).
"""

from __future__ import annotations

import dataclasses
import json
import math
import random
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mjx_swarm import api, cli, config, store, ui  # noqa: E402
from mjx_swarm import sweep as sweep_lib  # noqa: E402

SEED = 19
GEOMETRY = config.POINT_LIST_FIELDS + config.POLYGON_LIST_FIELDS


# --- generated bad values ----------------------------------------------------------------------


def bad_values(name: str, rng: random.Random) -> list[tuple[str, object]]:
  """(kind, value) pairs that ``name`` must refuse, from its declared type and range."""
  f = config.FIELDS[name]
  t, m = config.type_of(name), f.metadata
  if name in GEOMETRY:
    return [
      ("geometry: a string", "abc"),
      ("geometry: a number", rng.randint(1, 99)),
      ("geometry: a point of one coordinate", [[rng.uniform(-1, 1)]]),
      ("geometry: text coordinates", [["a", "b"], ["c", "d"], ["e", "f"]]),
    ]
  if t in ("int", "float"):
    lo, hi = m["lo"], m["hi"]
    span = hi - lo
    below = lo - (rng.randint(1, 10**6) if t == "int" else rng.uniform(1e-6, 10) * span)
    above = hi + (rng.randint(1, 10**6) if t == "int" else rng.uniform(1e-6, 10) * span)
    out = [
      (f"{t}: a string", rng.choice(["ten", "abc", "1e", "--"])),
      (f"{t}: a list", [lo, hi]),
      (f"{t}: a boolean", rng.choice([True, False])),
      (f"{t}: below its range", below),
      (f"{t}: above its range", above),
      (f"{t}: infinite", rng.choice([math.inf, -math.inf])),
      (f"{t}: NaN", math.nan),
    ]
    if t == "int":
      out.append(("int: a fraction", lo + rng.choice([0.5, 0.25, 0.75])))
    return out
  if t == "bool":
    return [
      ("bool: a string", rng.choice(["maybe", "ja", "2"])),
      ("bool: a number", 1),
      ("bool: a list", [True]),
    ]
  return [
    ("choice: not one of them", "nope-" + str(rng.randint(0, 999))),
    ("choice: a number", rng.randint(0, 9)),
    ("choice: a list", [m["choices"][0]]),
  ]


def generated() -> list[tuple[str, str, object]]:
  """(field, kind, value) for every field of config.Scenario: the fuzz cases."""
  rng = random.Random(SEED)
  return [(name, kind, value) for name in config.FIELDS for kind, value in bad_values(name, rng)]


CASES = generated()
KINDS = sorted({k for _, k, _ in CASES})


def toml_value(v) -> str:
  if isinstance(v, bool):
    return "true" if v else "false"
  if isinstance(v, float):
    return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
  if isinstance(v, (list, tuple)):
    return "[" + ", ".join(toml_value(x) for x in v) + "]"
  if isinstance(v, str):
    return json.dumps(v)
  return repr(v)


def cli_value(v) -> str:
  if isinstance(v, (list, tuple)):
    return json.dumps(v)
  if isinstance(v, float) and math.isinf(v):
    return "inf" if v > 0 else "-inf"
  return str(v)


def run_cli(argv: list[str], capsys) -> tuple[int, str]:
  """cli.main's exit status (argparse's SystemExit included) and its stderr."""
  try:
    rc = cli.main(argv)
  except SystemExit as e:
    rc = e.code
  return rc, capsys.readouterr().err


def assert_clean(rc, err: str, *names: str) -> None:
  assert rc == 2, (rc, err)
  assert "Traceback" not in err, err
  lines = [ln for ln in err.strip().splitlines() if ln.strip()]
  assert 1 <= len(lines) <= 2, err  # one line (argparse adds its short usage)
  assert any(n in lines[0] for n in names), (names, err)


# --- the generated cases at each entry point ---------------------------------------------------

ENTRY_POINTS = ("API", "TOML --scenario", "TOML sweep [base]", "CLI option", "UI WebSocket")


def expressible(entry: str, kind: str) -> bool:
  """Whether ``kind`` can be written at ``entry`` at all (a CLI flag takes no bad boolean)."""
  return not (entry == "CLI option" and kind.startswith("bool"))


@pytest.mark.parametrize("field,kind,value", CASES, ids=[f"{f}-{k}" for f, k, _ in CASES])
def test_api_refuses_with_the_field_named(field, kind, value, monkeypatch):
  monkeypatch.setattr(api, "run_trials", _must_not_run)
  with pytest.raises(config.ScenarioError) as e:
    api.run(n_arenas=1, backend="mujoco", **{field: value})
  assert str(e.value).startswith(field), str(e.value)
  s = dataclasses.replace(config.Scenario(), **{field: value}) if field not in GEOMETRY else None
  if s is not None:  # a dataclass built by hand: api.run validates it the same way
    with pytest.raises(config.ScenarioError, match=f"^{field}"):
      api.run(s, n_arenas=1, backend="mujoco")


def _must_not_run(*_a, **_k):
  raise AssertionError("simulated although an input was bad")


def test_toml_scenario_and_sweep_files_refuse_every_case(tmp_path, capsys, monkeypatch):
  monkeypatch.setattr(api, "run_trials", _must_not_run)
  for i, (field, kind, value) in enumerate(CASES):
    f = tmp_path / f"s{i}.toml"
    f.write_text(f"{field} = {toml_value(value)}\n")
    out = tmp_path / f"out{i}"
    rc, err = run_cli(["run", "--scenario", str(f), "--out", str(out)], capsys)
    assert_clean(rc, err, field)
    assert not out.exists(), (field, kind)
    f.write_text(f"seed = 0\ntrials = 1\n[base]\n{field} = {toml_value(value)}\n")
    rc, err = run_cli(["sweep", str(f), "--out", str(out)], capsys)
    assert_clean(rc, err, field)
    assert not out.exists(), (field, kind)


def test_cli_options_refuse_every_case(tmp_path, capsys, monkeypatch):
  monkeypatch.setattr(api, "run_trials", _must_not_run)
  for i, (field, kind, value) in enumerate(CASES):
    if not expressible("CLI option", kind):
      continue
    flag = "--" + field.replace("_", "-")
    out = tmp_path / f"out{i}"
    rc, err = run_cli(["run", flag, cli_value(value), "--out", str(out)], capsys)
    assert_clean(rc, err, field, flag)
    assert not out.exists(), (field, kind)


def test_ui_refuses_every_case_naming_the_field():
  from starlette import testclient

  with (
    testclient.TestClient(
      ui.make_app(), client=("127.0.0.1", 1), base_url="http://127.0.0.1:8765"
    ) as c,
    c.websocket_connect("/ws", headers={"host": "127.0.0.1:8765"}) as ws,
  ):
    assert ws.receive_json()["type"] == "status"
    for field, kind, value in CASES:
      ws.send_text(json.dumps({"type": "validate", "values": {field: value}}))
      reply = ws.receive_json()
      assert reply["type"] == "validation" and field in reply["errors"], (field, kind, reply)
      ws.send_text(json.dumps({"type": "start", "values": {field: value}}))
      reply = ws.receive_json()
      assert reply["type"] == "invalid" and field in reply["errors"], (field, kind, reply)
      assert ws.receive_json()["state"] == "idle"


def test_every_field_and_type_is_fuzzed():
  """The generator covers every field of Scenario with several bad values each."""
  fields = {f for f, _, _ in CASES}
  assert fields == set(config.FIELDS)
  assert all(sum(f == name for f, _, _ in CASES) >= 3 for name in config.FIELDS)


# --- the other inputs: seeds, counts, files, folders, messages ----------------------------------


@dataclasses.dataclass
class Case:
  entry: str
  what: str
  outcome: str
  check: Callable  # check(tmp_path, capsys, monkeypatch)


def _sweep_file(tmp_path: Path, text: str = "") -> Path:
  f = tmp_path / "sw.toml"
  f.write_text(text or "seed = 0\ntrials = 1\n[base]\nn_robots = 2\ntimeout_s = 1.0\n")
  return f


def _cli_refuses(argv_of, *names, nothing: str = "out"):
  """A check: the command exits 2 with one line naming ``names``, creating nothing at
  ``tmp_path / nothing`` and running no trial."""

  def check(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(api, "run_trials", _must_not_run)
    monkeypatch.setattr(sweep_lib.run, "run_chunk", _must_not_run)
    monkeypatch.setattr(sweep_lib.chunk, "run_chunk", _must_not_run)  # replay
    argv = argv_of(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    rc, err = run_cli(argv, capsys)
    assert_clean(rc, err, *names)
    if nothing:
      assert not (tmp_path / nothing).exists()
    after = sorted(p.name for p in tmp_path.iterdir())
    assert after == before, (before, after)

  return check


def _holding(kind: str):
  """A folder holding a finished result of ``kind``, and its files' contents."""

  def make(tmp_path: Path) -> tuple[Path, dict]:
    d = tmp_path / "out"
    d.mkdir()
    files = {
      "run": {"trials.parquet": "run table", "provenance.json": "{}"},
      "sweep": {
        "trials.parquet": "sweep table",
        "provenance.json": json.dumps({"sweep_hash": "abc"}),
        "parts/sweep.json": "{}",
      },
      "figures": {"report.md": "# report"},
    }[kind]
    for name, text in files.items():
      (d / name).parent.mkdir(exist_ok=True)
      (d / name).write_text(text)
    return d, files

  return make


def _refuses_folder(kind: str, argv_of, *names, force_ok: bool = False):
  def check(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(api, "run_trials", _must_not_run)
    monkeypatch.setattr(sweep_lib.run, "run_chunk", _must_not_run)
    monkeypatch.setattr(sweep_lib.chunk, "run_chunk", _must_not_run)  # replay
    d, files = _holding(kind)(tmp_path)
    rc, err = run_cli(argv_of(tmp_path, d), capsys)
    assert_clean(rc, err, *names)
    for name, text in files.items():  # untouched
      assert (d / name).read_text() == text

  return check


def _refuses_busy(argv_of):
  def check(tmp_path, capsys, monkeypatch):
    import fcntl

    monkeypatch.setattr(api, "run_trials", _must_not_run)
    monkeypatch.setattr(sweep_lib.run, "run_chunk", _must_not_run)
    monkeypatch.setattr(sweep_lib.chunk, "run_chunk", _must_not_run)  # replay
    d = tmp_path / "out"
    d.mkdir()
    (d / "parts").mkdir()
    (d / "parts" / "part-000001.parquet").write_text("a running sweep's part")
    with open(d / store.LOCK, "a+") as f:
      fcntl.flock(f, fcntl.LOCK_EX)  # as a running sweep holds it
      f.write("sweep pid 1\n")
      f.flush()
      rc, err = run_cli(argv_of(tmp_path, d), capsys)
    assert_clean(rc, err, "in use by another running sweep")
    assert sorted(p.name for p in d.iterdir()) == [store.LOCK, "parts"]

  return check


def _ws(messages: list, expect: Callable, binary: bool = False):
  def check(_tmp_path, _capsys, _monkeypatch):
    from starlette import testclient

    with (
      testclient.TestClient(
        ui.make_app(), client=("127.0.0.1", 1), base_url="http://127.0.0.1:8765"
      ) as c,
      c.websocket_connect("/ws", headers={"host": "127.0.0.1:8765"}) as ws,
    ):
      ws.receive_json()
      for m in messages:
        ws.send_bytes(m) if binary else ws.send_text(m)
        expect(ws.receive_json())

  return check


def _invalid(field: str):
  def expect(reply):
    assert reply["type"] == "invalid", reply
    assert (reply["error"] or "").startswith(field) or field in reply["errors"], reply

  return expect


def _api_refuses(call, field):
  def check(_tmp_path, _capsys, monkeypatch):
    monkeypatch.setattr(api, "run_trials", _must_not_run)
    with pytest.raises(config.ScenarioError, match=field):
      call()

  return check


DUP = "n_robots = 3\nn_robots = 4\n"
BIG = "1000000000"
OTHER_CASES = [
  Case(
    "CLI run",
    "--seed -1",
    "exit 2 naming --seed, before compiling; nothing created",
    _cli_refuses(lambda t: ["run", "--seed", "-1", "--out", str(t / "out")], "--seed"),
  ),
  Case(
    "CLI run",
    f"--arenas {BIG}",
    "exit 2 naming --arenas and the memory bound",
    _cli_refuses(lambda t: ["run", "--arenas", BIG, "--out", str(t / "out")], "--arenas"),
  ),
  Case(
    "CLI run",
    "--arenas 0",
    "exit 2 naming --arenas",
    _cli_refuses(lambda t: ["run", "--arenas", "0", "--out", str(t / "out")], "--arenas"),
  ),
  Case(
    "CLI run",
    "--scenario FILE that does not exist",
    "exit 2 naming the file",
    _cli_refuses(
      lambda t: ["run", "--scenario", str(t / "no.toml"), "--out", str(t / "out")], "no.toml"
    ),
  ),
  Case(
    "CLI run",
    "--scenario FILE that is binary",
    "exit 2 naming the file",
    _cli_refuses(
      lambda t: (
        (t / "b.toml").write_bytes(b"\x89PNG\x00\xff")
        and ["run", "--scenario", str(t / "b.toml"), "--out", str(t / "out")]
      ),
      "b.toml",
    ),
  ),
  Case(
    "CLI run",
    "--scenario FILE that is a folder",
    "exit 2 naming the file",
    _cli_refuses(lambda t: ["run", "--scenario", str(t), "--out", str(t / "out")], "is a folder"),
  ),
  Case(
    "TOML --scenario",
    "a key given twice",
    "exit 2 naming the key and the file",
    _cli_refuses(
      lambda t: (
        (t / "d.toml").write_text(DUP)
        and ["run", "--scenario", str(t / "d.toml"), "--out", str(t / "out")]
      ),
      "n_robots",
    ),
  ),
  Case(
    "TOML --scenario",
    "an unknown variable",
    "exit 2 naming it",
    _cli_refuses(
      lambda t: (
        (t / "u.toml").write_text("n_robot = 3\n")
        and ["run", "--scenario", str(t / "u.toml"), "--out", str(t / "out")]
      ),
      "n_robot",
    ),
  ),
  Case(
    "CLI run",
    "--out PATH whose parent is a regular file",
    "exit 2 at once, before simulating, naming the file",
    _cli_refuses(
      lambda t: (
        (t / "f").write_text("x") and ["run", "--arenas", "1", "--out", str(t / "f" / "out")]
      ),
      "is a file",
      nothing="",
    ),
  ),
  Case(
    "CLI run",
    "--out DIR holding a finished sweep",
    "exit 2 naming the sweep; untouched",
    _refuses_folder("sweep", lambda t, d: ["run", "--arenas", "1", "--out", str(d)], "'sweep'"),
  ),
  Case(
    "CLI run",
    "--out DIR holding another run's results",
    "exit 2 naming the run; untouched (--force replaces)",
    _refuses_folder("run", lambda t, d: ["run", "--arenas", "1", "--out", str(d)], "'run'"),
  ),
  Case(
    "CLI run",
    "--out DIR of a running sweep (locked)",
    "exit 2: in use; untouched",
    _refuses_busy(lambda t, d: ["run", "--arenas", "1", "--out", str(d)]),
  ),
  Case(
    "CLI sweep",
    "FILE that does not exist",
    "exit 2 naming the file",
    _cli_refuses(lambda t: ["sweep", str(t / "no.toml"), "--out", str(t / "out")], "no.toml"),
  ),
  Case(
    "CLI sweep",
    "FILE that is binary",
    "exit 2 naming the file",
    _cli_refuses(
      lambda t: (
        (t / "b.toml").write_bytes(b"\xff\xfe\x00")
        and ["sweep", str(t / "b.toml"), "--out", str(t / "out")]
      ),
      "b.toml",
    ),
  ),
  Case(
    "TOML sweep",
    "a key given twice",
    "exit 2 naming the key and the file",
    _cli_refuses(
      lambda t: (
        _sweep_file(t, "seed = 0\ntrials = 1\n[base]\n" + DUP)
        and ["sweep", str(t / "sw.toml"), "--out", str(t / "out")]
      ),
      "n_robots",
    ),
  ),
  Case(
    "TOML sweep",
    f"trials = {BIG}",
    "exit 2 naming trials and the memory bound",
    _cli_refuses(
      lambda t: (
        _sweep_file(t, f"seed = 0\ntrials = {BIG}\n")
        and ["sweep", str(t / "sw.toml"), "--out", str(t / "out")]
      ),
      "trials",
    ),
  ),
  Case(
    "TOML sweep",
    "seed = -1",
    "exit 2 naming seed",
    _cli_refuses(
      lambda t: (
        _sweep_file(t, "seed = -1\ntrials = 1\n")
        and ["sweep", str(t / "sw.toml"), "--out", str(t / "out")]
      ),
      "seed",
    ),
  ),
  Case(
    "TOML sweep",
    'trials = "ten"',
    "exit 2 naming trials",
    _cli_refuses(
      lambda t: (
        _sweep_file(t, 'seed = 0\ntrials = "ten"\n')
        and ["sweep", str(t / "sw.toml"), "--out", str(t / "out")]
      ),
      "trials",
    ),
  ),
  Case(
    "CLI sweep",
    f"--trials {BIG}",
    "exit 2 naming --trials and the memory bound",
    _cli_refuses(
      lambda t: (
        _sweep_file(t) and ["sweep", str(t / "sw.toml"), "--trials", BIG, "--out", str(t / "out")]
      ),
      "trials",
    ),
  ),
  Case(
    "CLI sweep",
    "--points 7 (of one point)",
    "exit 2 naming --points; no folder, no .lock",
    _cli_refuses(
      lambda t: (
        _sweep_file(t) and ["sweep", str(t / "sw.toml"), "--points", "7", "--out", str(t / "out")]
      ),
      "--points",
    ),
  ),
  Case(
    "CLI sweep",
    "--chunk 0",
    "exit 2 naming --chunk; no folder, no .lock",
    _cli_refuses(
      lambda t: (
        _sweep_file(t) and ["sweep", str(t / "sw.toml"), "--chunk", "0", "--out", str(t / "out")]
      ),
      "--chunk",
    ),
  ),
  Case(
    "CLI sweep",
    "--concurrent 0",
    "exit 2 naming --concurrent; no folder, no .lock",
    _cli_refuses(
      lambda t: (
        _sweep_file(t)
        and ["sweep", str(t / "sw.toml"), "--concurrent", "0", "--out", str(t / "out")]
      ),
      "--concurrent",
    ),
  ),
  Case(
    "CLI sweep",
    "--out DIR holding a run's results",
    "exit 2 naming the run; untouched",
    _refuses_folder("run", lambda t, d: ["sweep", str(_sweep_file(t)), "--out", str(d)], "'run'"),
  ),
  Case(
    "CLI sweep",
    "--out PATH whose parent is a regular file",
    "exit 2 naming the file",
    _cli_refuses(
      lambda t: (
        (t / "f").write_text("x") and ["sweep", str(_sweep_file(t)), "--out", str(t / "f" / "o")]
      ),
      "is a file",
      nothing="",
    ),
  ),
  Case(
    "CLI figures",
    "--out DIR holding a sweep",
    "exit 2 naming the sweep; untouched",
    _refuses_folder("sweep", lambda t, d: ["figures", str(d), "--out", str(d)], "'sweep'"),
  ),
  Case(
    "CLI figures",
    "RESULTS that do not exist",
    "exit 2 naming them; nothing created",
    _cli_refuses(lambda t: ["figures", str(t / "none"), "--out", str(t / "out")], "none"),
  ),
  Case(
    "CLI render",
    f"--trials {BIG}",
    "exit 2 naming --trials and the memory bound",
    _cli_refuses(lambda t: ["render", "--trials", BIG, "--out", str(t / "out")], "--trials"),
  ),
  Case(
    "CLI render",
    "--out PATH whose parent is a regular file",
    "exit 2 naming the file",
    _cli_refuses(
      lambda t: (t / "f").write_text("x") and ["render", "--out", str(t / "f" / "o")],
      "is a file",
      nothing="",
    ),
  ),
  Case(
    "CLI render",
    "--out DIR holding a run's results",
    "exit 2 naming the run; untouched",
    _refuses_folder("run", lambda t, d: ["render", "--out", str(d)], "'run'"),
  ),
  Case(
    "CLI bench",
    "--set n_robots=ten",
    "exit 2 naming n_robots",
    _cli_refuses(lambda t: ["bench", "--set", "n_robots=ten", "--out", str(t / "out")], "n_robots"),
  ),
  Case(
    "CLI bench",
    f"--batch {BIG}",
    "exit 2 naming --batch and the memory bound",
    _cli_refuses(lambda t: ["bench", "--batch", BIG, "--out", str(t / "out")], "--batch"),
  ),
  Case(
    "CLI bench",
    "--out DIR holding a sweep",
    "exit 2 naming the sweep; untouched",
    _refuses_folder("sweep", lambda t, d: ["bench", "--no-mjx", "--out", str(d)], "'sweep'"),
  ),
  Case(
    "API",
    "api.run(seed=-1)",
    "ScenarioError naming seed, before compiling",
    _api_refuses(lambda: api.run(seed=-1, n_arenas=1), "^seed"),
  ),
  Case(
    "API",
    f"api.run(n_arenas={BIG})",
    "ScenarioError naming n_arenas and the bound",
    _api_refuses(lambda: api.run(n_arenas=10**9), "^n_arenas.*memory"),
  ),
  Case(
    "API",
    "api.run(n_arenas=0)",
    "ScenarioError naming n_arenas",
    _api_refuses(lambda: api.run(n_arenas=0), "^n_arenas"),
  ),
  Case(
    "API",
    "sweep.parse with trials as a string",
    "SweepError naming trials",
    _api_refuses(lambda: sweep_lib.parse({"seed": 0, "trials": "ten"}), "^trials"),
  ),
  Case(
    "UI", "a JSON list", "invalid reply naming the message", _ws(["[1, 2]"], _invalid("message"))
  ),
  Case(
    "UI",
    "NaN as the message",
    "invalid reply naming the message",
    _ws(["NaN"], _invalid("message")),
  ),
  Case(
    "UI",
    "text that is not JSON",
    "invalid reply naming the message",
    _ws(["{type: start"], _invalid("message")),
  ),
  Case(
    "UI",
    "a binary frame",
    "invalid reply naming the message",
    _ws([b"\x00\x01binary"], _invalid("message"), binary=True),
  ),
  Case(
    "UI",
    "start with arenas Infinity",
    "invalid reply naming arenas",
    _ws(['{"type": "start", "values": {}, "arenas": Infinity}'], _invalid("arenas")),
  ),
  Case(
    "UI",
    "start with seed Infinity",
    "invalid reply naming seed",
    _ws(['{"type": "start", "values": {}, "seed": Infinity}'], _invalid("seed")),
  ),
  Case(
    "UI",
    "start with seed -1",
    "invalid reply naming seed",
    _ws(['{"type": "start", "values": {}, "seed": -1}'], _invalid("seed")),
  ),
  Case(
    "UI",
    "start with arenas 10 (above 9)",
    "invalid reply naming arenas",
    _ws(['{"type": "start", "values": {}, "arenas": 10}'], _invalid("arenas")),
  ),
  Case(
    "UI",
    "start with speed 1e300",
    "invalid reply naming speed",
    _ws(['{"type": "start", "values": {}, "speed": 1e300}'], _invalid("speed")),
  ),
  Case(
    "UI",
    "speed 1e300",
    "invalid reply naming speed",
    _ws(['{"type": "speed", "value": 1e300}'], _invalid("speed")),
  ),
  Case(
    "UI",
    "speed NaN",
    "invalid reply naming speed",
    _ws(['{"type": "speed", "value": NaN}'], _invalid("speed")),
  ),
  Case(
    "UI",
    "values that are a list",
    "invalid reply naming values",
    _ws(['{"type": "start", "values": [1, 2]}'], _invalid("values")),
  ),
  Case(
    "UI",
    "a value Infinity inside values",
    "invalid reply naming the field",
    _ws(['{"type": "start", "values": {"timeout_s": Infinity}}'], _invalid("timeout_s")),
  ),
  Case(
    "UI",
    "pause with nothing running",
    "status reply (idle)",
    _ws(['{"type": "pause"}'], lambda r: r == dict(type="status", state="idle", message="")),
  ),
  Case(
    "UI",
    "an unknown message type",
    "status reply: error naming the type",
    _ws(['{"type": "wibble"}'], lambda r: r["state"] == "error" and "wibble" in r["message"]),
  ),
]


@pytest.mark.parametrize("case", OTHER_CASES, ids=[f"{c.entry}: {c.what}" for c in OTHER_CASES])
def test_other_bad_inputs(case, tmp_path, capsys, monkeypatch):
  case.check(tmp_path, capsys, monkeypatch)


# --- class 1: one owner per folder, on real results -------------------------------------------


def test_run_force_replaces_and_the_same_run_may_rewrite(tmp_path, capsys):
  out = tmp_path / "out"
  argv = [
    "run",
    "--arenas",
    "1",
    "--n-robots",
    "2",
    "--timeout-s",
    "1",
    "--backend",
    "mujoco",
    "--out",
    str(out),
  ]
  assert cli.main(argv) == 0
  assert store.holdings(out)["kind"] == "run"
  assert cli.main(argv) == 0  # the same run again: same results, allowed
  rc, err = run_cli(argv[:-2] + ["--seed", "1", "--out", str(out)], capsys)
  assert rc == 2 and "another run" in err
  assert cli.main(argv[:-2] + ["--seed", "1", "--force", "--out", str(out)]) == 0
  assert not list(out.glob(".*.tmp*"))  # atomic writes leave no temporary file


def test_a_rerun_keeps_the_folders_first_claim_and_another_kind_replaces_it(tmp_path):
  """The marker records the first claim of a folder by a kind (and ident) of run: a rerun into
  it (a resumed sweep, a rebuilt report) leaves it byte for byte; a forced claim by another
  kind writes its own."""
  d = tmp_path / "out"
  with store.open_folder(d, "figures", command="first"):
    (d / "report.md").write_text("x")
  before = (d / store.MARKER).read_bytes()
  with store.open_folder(d, "figures", command="second"):
    pass
  assert (d / store.MARKER).read_bytes() == before
  assert store.read_marker(d)["command"] == "first"
  with store.open_folder(d, "render", force=True, command="third"):
    pass
  assert store.read_marker(d)["kind"] == "render" and store.read_marker(d)["command"] == "third"


def test_the_figures_module_names_itself_in_the_marker(tmp_path):
  """`python -m analysis` claims its --out under its own name (sys.argv lacks the module)."""
  from analysis import cli as analysis_cli

  results = Path(__file__).resolve().parents[1] / "analysis" / "results" / "robots_cg" / "data"
  out = tmp_path / "figs"
  assert analysis_cli.main([str(results), "--out", str(out), "--n-boot", "10"]) == 0
  command = store.read_marker(out)["command"]
  assert command == f"python -m analysis {results} --out {out} --n-boot 10"


def test_mjx_swarm_figures_names_itself_in_the_marker(tmp_path, monkeypatch):
  """`mjx-swarm figures` claims its --out with its whole command line, not with the name of its
  subcommand (which argparse keeps in ``args.command``)."""
  from mjx_swarm.cli import app

  results = Path(__file__).resolve().parents[1] / "analysis" / "results" / "robots_cg" / "data"
  out = tmp_path / "figs"
  argv = ["figures", str(results), "--out", str(out), "--n-boot", "10"]
  monkeypatch.setattr(sys, "argv", ["mjx-swarm", *argv])
  assert app.main(argv) == 0
  assert store.read_marker(out)["command"] == "mjx-swarm " + " ".join(argv)


def test_atomic_write_leaves_the_old_file_on_an_error(tmp_path):
  f = store.write_text(tmp_path / "a.json", "old")
  with pytest.raises(RuntimeError), store.atomic(f) as tmp:
    tmp.write_text("half")
    raise RuntimeError("crash while writing")
  assert f.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]


# --- class 3: the UI worker stops ---------------------------------------------------------------


def test_ui_worker_stops_on_reset_at_the_largest_speed(monkeypatch):
  active = []
  real = ui._advance

  def counted(*a):
    active.append(1)
    try:
      return real(*a)
    finally:
      active.pop()

  monkeypatch.setattr(ui, "_advance", counted)
  from starlette import testclient

  with (
    testclient.TestClient(
      ui.make_app(), client=("127.0.0.1", 1), base_url="http://127.0.0.1:8765"
    ) as c,
    c.websocket_connect("/ws", headers={"host": "127.0.0.1:8765"}) as ws,
  ):
    ws.receive_json()
    ws.send_text(
      json.dumps(
        {
          "type": "start",
          "values": {"n_robots": 2, "timeout_s": 1e5},
          "arenas": 1,
          "speed": ui.MAX_SPEED,
        }
      )
    )
    while ws.receive_json().get("state") != "running":
      pass
    t0 = time.perf_counter()
    ws.send_text('{"type": "reset"}')
    while (m := ws.receive_json()).get("state") != "idle":
      pass
    assert m["message"] == "reset" and not active  # no thread is stepping any more
    assert time.perf_counter() - t0 < 2.0
  assert not [t for t in threading.enumerate() if "advance" in t.name]


# --- class 5: Ctrl-C as a finished command exits -----------------------------------------------


def test_sigint_as_a_finished_sweep_exits_is_quiet(tmp_path):
  """A SIGINT that lands as a finished sweep exits (here: inside the interpreter's exit
  handlers, where JAX cleans up) gives the command's status, 0, and no traceback."""
  f = _sweep_file(
    tmp_path,
    'seed = 0\ntrials = 1\nbackend = "mujoco"\ntrajectory_trials = 0\n'
    "[base]\nn_robots = 2\ntimeout_s = 1.0\n",
  )
  script = textwrap.dedent(f"""
      import atexit, os, signal, sys
      sys.path.insert(0, {str(ROOT)!r})
      atexit.register(lambda: os.kill(os.getpid(), signal.SIGINT))  # runs as the process exits
      from mjx_swarm import cli
      sys.argv = ["mjx-swarm", "sweep", {str(f)!r}, "--out", {str(tmp_path / "out")!r},
                  "--quiet"]
      cli.entry()
  """)
  r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600)
  assert "Traceback" not in r.stderr and "KeyboardInterrupt" not in r.stderr, r.stderr
  assert r.returncode == 0 and "wrote" in r.stdout
  assert (tmp_path / "out" / "trials.parquet").is_file()


# --- README table -------------------------------------------------------------------------------

README = ROOT / "README.md"
START, END = "<!-- reliability-table: start -->", "<!-- reliability-table: end -->"


def table() -> str:
  """The README's table of bad-input kinds tested, generated from the cases above."""
  rows = ["| entry point | bad input | outcome |", "|---|---|---|"]
  outcome = {
    "API": "ScenarioError naming the field; nothing simulated",
    "TOML --scenario": "exit 2, one line naming the field; no folder created",
    "TOML sweep [base]": "exit 2, one line naming the field; no folder, no .lock",
    "CLI option": "exit 2, one line naming the field or option; no folder created",
    "UI WebSocket": "validation / invalid reply with the field's error",
  }
  for entry in ENTRY_POINTS:
    for kind in KINDS:
      fields = [f for f, k, _ in CASES if k == kind]
      if not expressible(entry, kind):
        continue
      rows.append(f"| {entry} | {kind} (each of {len(fields)} fields) | {outcome[entry]} |")
  for c in OTHER_CASES:
    rows.append(f"| {c.entry} | {c.what.replace('|', '/')} | {c.outcome} |")
  return "\n".join(rows)


def n_kinds() -> int:
  return len(table().splitlines()) - 2


def test_readme_table_is_generated_from_the_cases():
  text = README.read_text()
  assert START in text and END in text, "README lacks the reliability table markers"
  got = text.split(START, 1)[1].split(END, 1)[0].strip()
  assert got == table(), "README's table is stale: run python tests/test_reliability.py --readme"
  assert n_kinds() >= 60


def write_readme() -> None:
  text = README.read_text()
  head, rest = text.split(START, 1)
  _, tail = rest.split(END, 1)
  README.write_text(f"{head}{START}\n{table()}\n{END}{tail}")


if __name__ == "__main__":
  if "--readme" in sys.argv:
    write_readme()
    print(f"README.md: {n_kinds()} bad-input kinds")
