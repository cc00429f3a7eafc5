"""``mjx-swarm bench``: the throughput table of ``mjx_swarm.bench``'s cases, written to
OUT/bench.json and OUT/summary.json as it goes."""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import tomllib
from pathlib import Path

from mjx_swarm import api, bench, config
from mjx_swarm.engines import warp as warp_engine


def _unroll_choices(choice: str) -> list[bool | None]:
  return {"auto": [None], "unrolled": [True], "stock": [False], "both": [False, True]}[choice]


# Host memory of one benchmarked arena: its start state and timing row (a case keeps no trials
# table; MJX arenas live in device memory, and a case too large for it is reported and skipped).
BENCH_ARENA_HOST_BYTES = 4 << 10


def _ints(text: str) -> list[int]:
  return [int(x) for x in text.split(",") if x]


def _solvers(text: str) -> list[tuple[str, int | None]]:
  try:
    return [bench.parse_solver(x) for x in text.split(",")]
  except ValueError as e:  # argparse prints an ArgumentTypeError's own message
    raise argparse.ArgumentTypeError(str(e).removeprefix("--solver: ")) from None


def _names(text: str) -> list[str]:
  names = [x for x in text.split(",") if x]
  bad = [x for x in names if x not in ("mjx", "mjx-warp")]
  if bad or not names:
    raise argparse.ArgumentTypeError(f"{text!r}; allowed: a comma list of mjx-warp, mjx")
  return names


def register(sub) -> None:
  p = sub.add_parser(
    "bench",
    help="throughput of the MJX engines and of the CPU MuJoCo baseline",
    description="Times control steps of the Table I circle scenario from states --warmup-s "
    "simulated seconds into trials, on the MJX engines (mjx-warp, mjx) at each batch size and "
    "on MuJoCo's C engine on every CPU core, in one invocation; prints a row per case and "
    "writes bench.json and summary.json.",
  )
  p.add_argument(
    "--robots",
    type=_ints,
    default=[5, 20, 50, 100],
    metavar="N,M",
    help="robot counts, a comma list (default: 5,20,50,100)",
  )
  p.add_argument(
    "--batch",
    type=_ints,
    default=[256, 1024, 4096, 16384, 65536],
    metavar="B,C",
    help="MJX batch sizes (arenas), a comma list (default: 256,1024,4096,16384,65536)",
  )
  p.add_argument("--steps", type=int, default=20, help="control steps per timed case")
  p.add_argument("--cpu-batch", type=int, default=64, help="arenas of the CPU baseline")
  p.add_argument(
    "--warmup-s",
    type=float,
    default=60.0,
    help="time every case from states this many simulated seconds into trials "
    "(robots pushing), stepped there by the C engine on --cpu-batch arenas; 0: from "
    "the start states",
  )
  p.add_argument(
    "--engines",
    type=_names,
    default=None,
    metavar="E,F",
    help="MJX engines to time, of mjx-warp and mjx (default: both where warp-lang "
    "imports, else mjx)",
  )
  p.add_argument(
    "--mixed",
    action="store_true",
    help="also time each MJX case in the program of a compile group of both controllers (as a "
    "sweep of both runs on the MJX engines), its arenas still running the scenario's "
    "controller: the difference from the one-controller row is the second policy's cost; "
    "the summary keeps to the one-controller rows",
  )
  p.add_argument(
    "--solver",
    type=_solvers,
    default=None,
    metavar="NAME[:N],...",
    help="time every case with each of these constraint solvers (newton or cg, N iterations; "
    "default: the count the physics checks pass with, Newton 8 or CG 30: the scenario's "
    "solver and solver_iterations), from the same warm states; each row records its solver",
  )
  p.add_argument(
    "--kernels",
    action="store_true",
    help="also profile one mjx-warp physics step per robot count and batch: each MuJoCo Warp "
    "kernel's launches and wall time (graphs off, a sync after each kernel, so times include "
    "launches); writes kernels.json",
  )
  p.add_argument("--no-mjx", action="store_true", help="only the CPU baseline")
  p.add_argument("--no-baseline", action="store_true", help="only the MJX engines")
  p.add_argument(
    "--solver-loops",
    choices=("auto", "unrolled", "stock", "both"),
    default="auto",
    help="MJX solver loops: MJX's own (default) or unrolled",
  )
  p.add_argument(
    "--ceilings",
    action="store_true",
    help="also measure the device's matmul FLOP/s and copy bandwidth",
  )
  p.add_argument(
    "--set",
    dest="overrides",
    action="append",
    default=[],
    metavar="NAME=VALUE",
    help="scenario variable for every case (repeatable), e.g. mjx_contacts=400",
  )
  p.add_argument(
    "--table1",
    type=Path,
    default=None,
    metavar="DIR",
    help="a results folder of sweeps/table1.toml: its wall time goes in the summary",
  )
  p.add_argument("--out", type=Path, default=Path("runs/bench"))
  p.set_defaults(func=cmd_bench)


def _overrides(items: list[str]) -> dict:
  out = {}
  for item in items:
    name, sep, value = item.partition("=")
    if not sep:
      raise config.ScenarioError(f"--set: expected NAME=VALUE, got {item!r}")
    try:
      out[name] = tomllib.loads(f"v = {value}")["v"] if value else value
    except tomllib.TOMLDecodeError:
      raise config.ScenarioError(
        f"--set {name}: {value!r} is not a TOML value (a number, true/false or a quoted string)"
      ) from None
  return out


def cmd_bench(args) -> int:
  from mjx_swarm import store

  kw = _overrides(args.overrides)
  config.make(**kw)  # bad names or values fail here, before any compile
  for n in args.robots:
    config.make(**{**kw, "n_robots": n})
  for b in [*args.batch, args.cpu_batch]:
    config.check_count("--batch/--cpu-batch", b, bytes_each=BENCH_ARENA_HOST_BYTES, what="arenas")
  config.check_count("--steps", args.steps, bytes_each=1, what="control steps")
  store.check_writable(args.out)
  with store.open_folder(args.out, "bench"):
    return _bench(args, kw)


def _save(path: Path, key: str, items: list) -> None:
  """Writes ``items`` so far under ``key``, with the run's provenance (after every case)."""
  from mjx_swarm import store

  store.write_text(
    path, json.dumps({key: items, "provenance": api.provenance()}, indent=2, default=str)
  )


def _profile(args, kw: dict, warms: dict) -> None:
  """``--kernels``: one mjx-warp step per robot count, batch and solver (from the bench's warm
  states), its kernels largest first."""

  if not warp_engine.available():
    raise config.ScenarioError("--kernels: profiles mjx-warp, which needs warp-lang")
  cases = []
  for n, b, solver in itertools.product(args.robots, args.batch, args.solver or [None]):
    case_kw = kw if solver is None else {**kw, "solver": solver}
    c = bench.kernel_profile(n, b, warms[n], **case_kw)
    cases.append(c)
    print(
      f"kernels, {n} robots, {b} arenas (nv {c['nv']}, {c['solver']}): {c['launches']} "
      f"launches, {1e3 * c['kernels_s']:.2f} ms of {1e3 * c['step_s']:.2f} ms (graphs off, "
      "synced)",
      flush=True,
    )
    for r in c["kernels"][:8]:
      print(
        f"  {100 * r['share']:5.1f} %  {1e3 * r['seconds']:8.3f} ms  x{r['launches']:<3} "
        f"{r['kernel']}  dim {r['dim']}",
        flush=True,
      )
    _save(args.out / "kernels.json", "cases", cases)


def _bench(args, kw: dict) -> int:
  from mjx_swarm import store

  rows = []
  width = 16 + (10 if args.solver else 0) + (6 if args.mixed else 0)
  hdr = (
    f"{'backend':<{width}}{'robots':>7}{'batch':>8}{'arena-steps/s':>15}{'robot-steps/s':>15}"
    f"{'ms/step':>9}{'sim-s/s':>10}{'compile s':>10}{'peak MiB':>10}"
  )
  print(hdr, flush=True)

  def show(r):
    rows.append(r)
    mib = "" if r["peak_bytes"] is None else f"{r['peak_bytes'] / 2**20:.0f}"
    label = r["backend"] + (" mixed" if "+" in r["program"] else "")
    if args.solver:  # which solver each row ran
      label += f" {r['solver']}"
    print(
      f"{label:<{width}}{r['n_robots']:>7}{r['batch']:>8}{r['arena_steps_per_s']:>15.4g}"
      f"{r['robot_steps_per_s']:>15.4g}{r['ms_per_physics_step']:>9.3g}"
      f"{r['sim_s_per_wall_s']:>10.4g}"
      f"{r['compile_s']:>10.1f}{mib:>10}",
      flush=True,
    )
    _save(args.out / "bench.json", "rows", rows)

  engines = args.engines or (["mjx-warp", "mjx"] if warp_engine.available() else ["mjx"])
  if "mjx-warp" in engines and not warp_engine.available():
    raise config.ScenarioError("--engines: mjx-warp needs warp-lang: pip install -e '.[warp]'")
  tried, failed = {}, {}
  ceil = None
  if args.ceilings:
    ceil = bench.ceilings()
    print(
      f"ceilings on {ceil['device']}: {ceil['matmul_f32_flop_per_s'] / 1e12:.1f} TFLOP/s "
      f"float32 matmul, {ceil['copy_bytes_per_s'] / 1e9:.0f} GB/s copy",
      flush=True,
    )
    store.write_text(args.out / "ceilings.json", json.dumps(ceil, indent=2))
  warms = {}
  for n in args.robots:
    warm = warms[n] = bench.warm_states(n, args.cpu_batch, args.warmup_s, **kw)
    if warm is not None:
      print(
        f"warm states, {n} robots: {args.warmup_s:g} s into {args.cpu_batch} trials, "
        f"{warm['contacts']:.1f} contacts per arena, {warm['done']} finished",
        flush=True,
      )
    warm_mixed = None
    if args.mixed and not args.no_mjx:
      warm_mixed = bench.warm_states(n, args.cpu_batch, args.warmup_s, mixed=True, **kw)
    for solver in args.solver or [None]:  # every solver from the same warm states
      kws = kw if solver is None else {**kw, "solver": solver}
      if not args.no_baseline:
        show(bench.bench_mujoco(n, args.cpu_batch, args.steps, physics_only=True, warm=warm, **kws))
        show(bench.bench_mujoco(n, args.cpu_batch, args.steps, warm=warm, **kws))
      if not args.no_mjx:
        for engine in engines:
          for b in args.batch:
            for unroll in _unroll_choices(args.solver_loops) if engine == "mjx" else [False]:
              for mixed in (False, True) if args.mixed else (False,):
                tried[engine] = tried.get(engine, 0) + 1
                try:
                  show(
                    bench.bench_mjx(
                      n,
                      b,
                      args.steps,
                      unroll=unroll,
                      warm=warm_mixed if mixed else warm,
                      backend=engine,
                      mixed=mixed,
                      **kws,
                    )
                  )
                except Exception as e:  # out of memory at the largest batches: report and go on
                  failed[engine] = failed.get(engine, 0) + 1
                  print(
                    f"{engine}{' mixed' if mixed else ''} robots={n} batch={b}: "
                    f"{type(e).__name__}: {str(e)[:200]}",
                    flush=True,
                  )
  if args.kernels and not args.no_mjx:
    _profile(args, kw, warms)
  wall = None
  if args.table1 is not None:
    wall = json.loads((args.table1 / "provenance.json").read_text()).get("wall_s")
  summary = bench.summarize(rows, ceil, wall)
  store.write_text(args.out / "summary.json", json.dumps(summary, indent=2, default=str))
  if summary["floor"]:
    f = summary["floor"]
    print(
      f"floor (20 robots): {f['flop_per_arena_step'] / 1e6:.2f} MFLOP and "
      f"{f['bytes_per_arena_step']:.0f} B per arena-step -> "
      f"{f['floor_s_per_arena_step']:.3g} s "
      f"({f['bound']}); measured {f['measured_s_per_arena_step']:.3g} s = "
      f"{summary['floor_ratio']:.1f} x the floor",
      flush=True,
    )
  if summary["ratio_vs_cpu"]:
    print(
      f"best MJX engine ({summary['backend']}) / CPU baseline at 20 robots: "
      f"{summary['ratio_vs_cpu']:.2f} x",
      flush=True,
    )
  dead = [e for e in tried if failed.get(e, 0) == tried[e]]
  if dead:  # an engine that ran no case at all is an error, not a row left out
    print(
      f"mjx-swarm bench: {', '.join(dead)} ran none of its {sum(tried[e] for e in dead)} "
      "case(s); the errors are above",
      file=sys.stderr,
    )
    return 1
  return 0
