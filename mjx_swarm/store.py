"""One owner per results folder: every command that writes results (``run``, ``sweep``,
``figures``, ``render``, ``bench``) opens its ``--out`` folder here, before any work.

``open_folder(path, kind, ident)`` (a context manager):
1. checks that the folder can be created and written: a regular file where a folder should be,
   or a folder without write permission, fails at once with an ``OutputError`` naming it;
2. takes an exclusive lock (``.lock``, ``fcntl.flock``): a second writer, of any kind, is refused
   while the first runs. The operating system drops the lock when the process ends, however it
   ends (Ctrl-C, kill -9);
3. refuses a folder that holds another kind of result, or another run's results (a different
   ``ident``), unless ``force``, and names what is there;
4. records what it holds in ``.mjx-swarm.json`` (kind, ident, command).

Every file is written with ``atomic(path)``: to a temporary file in the same folder, then
``os.replace``, so a reader (or a crash) never sees half a file.

This module uses only the standard library: ``analysis`` (no jax) uses it too.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
import sys
from collections.abc import Iterator
from pathlib import Path

KINDS = ("run", "sweep", "figures", "render", "bench")
MARKER = ".mjx-swarm.json"
LOCK = ".lock"
# Files that say what a folder holds when it has no marker (results written before markers).
SIGNS = (
  ("sweep", ("parts/sweep.json",)),
  ("run", ("trials.parquet", "trials.csv")),
  ("bench", ("bench.json", "summary.json", "ceilings.json")),
  ("figures", ("report.md",)),
  ("render", ("render_*.mp4", "render_*.gif")),
)


class OutputError(ValueError):
  """A results folder cannot be used: not creatable or writable, in use, or holding other
  results. The message starts with the option (``--out``) and names the folder."""


def _first_existing(path: Path) -> Path:
  p = path
  while not p.exists() and p != p.parent:
    if p.is_symlink():  # a dangling link: nothing can be created through it
      break
    p = p.parent
  return p


def check_writable(path: str | Path, option: str = "--out") -> Path:
  """Raises ``OutputError`` unless ``path`` is, or can be created as, a writable folder.

  Creates nothing: call it before any work, then ``open_folder`` to create and claim it.
  """
  path = Path(path)
  base = _first_existing(path)
  if base.exists() and not base.is_dir():
    what = "is a file" if base.is_file() else "is not a folder"
    where = "" if base == path else f": {base}, on its path,"
    raise OutputError(f"{option}: cannot use {path} as a results folder{where} {what}")
  if not base.exists():
    raise OutputError(f"{option}: cannot create {path}: {base} is a broken link")
  if not os.access(base, os.W_OK | os.X_OK):
    raise OutputError(f"{option}: cannot write in {base} (permission denied)")
  return path


def read_marker(path: Path) -> dict | None:
  try:
    data = json.loads((path / MARKER).read_text())
  except (OSError, ValueError):
    return None
  return data if isinstance(data, dict) else None


def holdings(path: str | Path) -> dict | None:
  """What results ``path`` holds: {kind, ident, files} or None if it holds none of ours.

  The marker says so where there is one; otherwise the files do (``SIGNS``). A folder whose
  only files are the marker, the lock and temporary files holds nothing.
  """
  path = Path(path)
  if not path.is_dir():
    return None
  found = []
  for kind, patterns in SIGNS:
    files = sorted({str(f.relative_to(path)) for pat in patterns for f in path.glob(pat)})
    if files:
      found.append((kind, files))
  if not found:
    return None
  marker = read_marker(path)
  if marker and marker.get("kind") in KINDS:
    files = next((f for k, f in found if k == marker["kind"]), found[0][1])
    return dict(
      kind=marker["kind"], ident=marker.get("ident"), files=files, command=marker.get("command")
    )
  kind, files = found[0]
  if kind == "run":  # a sweep also writes trials.parquet: its provenance names the sweep
    try:
      prov = json.loads((path / "provenance.json").read_text())
    except (OSError, ValueError):
      prov = {}
    if isinstance(prov, dict) and "sweep_hash" in prov:
      kind = "sweep"
  return dict(kind=kind, ident=None, files=files, command=None)


def _describe(h: dict) -> str:
  what = f"the results of a {h['kind']!r}"
  if h.get("command"):
    what += f" ({h['command']})"
  shown = ", ".join(h["files"][:3]) + (", ..." if len(h["files"]) > 3 else "")
  return f"{what}: {shown}"


def check_owner(
  path: Path, kind: str, ident: str | None, force: bool, option: str = "--out"
) -> None:
  """Raises ``OutputError`` if ``path`` holds results of another kind, or (``ident`` given)
  of another run of this kind, unless ``force``."""
  h = holdings(path)
  if h is None or force:
    return
  if h["kind"] != kind:
    raise OutputError(
      f"{option}: {path} holds {_describe(h)}; a {kind!r} would replace them. "
      "Choose another folder, or pass --force to write there anyway"
    )
  if ident is not None and h["ident"] != ident:
    other = "another" if h["ident"] is not None else "an unidentified"
    raise OutputError(
      f"{option}: {path} holds {_describe(h)} of {other} {kind} (not this "
      "one); choose another folder, or pass --force to replace them"
    )


@contextlib.contextmanager
def open_folder(
  path: str | Path,
  kind: str,
  ident: str | None = None,
  *,
  force: bool = False,
  option: str = "--out",
  command: str | None = None,
) -> Iterator[Path]:
  """Creates ``path``, locks it and claims it for a ``kind`` result; yields the path.

  Raises:
    OutputError: before anything is written, if the folder cannot be created or written, if
      another process holds it, or if it holds other results (see ``check_owner``).
  """
  import fcntl

  assert kind in KINDS, kind
  path = check_writable(path, option)
  try:
    path.mkdir(parents=True, exist_ok=True)
  except OSError as e:
    raise OutputError(f"{option}: cannot create {path} ({e.strerror})") from None
  try:
    f = open(path / LOCK, "a+")  # noqa: SIM115 (held until the block ends)
  except OSError as e:
    raise OutputError(f"{option}: cannot write in {path} ({e.strerror})") from None
  with f:
    try:
      fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
      f.seek(0)
      holder = f.read().split(" ")[0].strip()
      holder = holder if holder in KINDS else "sweep, run or other mjx-swarm command"
      raise OutputError(
        f"{option}: {path} is in use by another running {holder} (it holds "
        f"{path / LOCK}); wait for it to finish or choose another folder"
      ) from None
    f.seek(0)
    f.truncate()
    f.write(f"{kind} pid {os.getpid()}\n")  # who holds it, for the refusal of a second one
    f.flush()
    try:
      check_owner(path, kind, ident, force, option)
      held = read_marker(path) or {}
      if (held.get("kind"), held.get("ident")) != (kind, ident):
        # a folder this kind of run (this ident) has claimed keeps its first claim, so a rerun
        # into it (a resumed sweep, a rebuilt report) leaves the marker as it was
        marker = dict(
          kind=kind,
          ident=ident,
          command=command or " ".join(["mjx-swarm", *sys.argv[1:]][:12]),
          claimed=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        )
        write_text(path / MARKER, json.dumps(marker, indent=1))
      yield path
    finally:
      fcntl.flock(f, fcntl.LOCK_UN)


@contextlib.contextmanager
def atomic(path: str | Path) -> Iterator[Path]:
  """Yields a temporary path beside ``path`` (same suffix, so writers that infer the format from
  it work); on success it replaces ``path`` in one step, on an error it is removed."""
  path = Path(path)
  tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
  try:
    yield tmp
    os.replace(tmp, path)
  finally:
    with contextlib.suppress(FileNotFoundError):
      tmp.unlink()


def write_text(path: str | Path, text: str) -> Path:
  with atomic(path) as tmp:
    tmp.write_text(text, encoding="utf-8")
  return Path(path)


def write_bytes(path: str | Path, data: bytes) -> Path:
  with atomic(path) as tmp:
    tmp.write_bytes(data)
  return Path(path)
