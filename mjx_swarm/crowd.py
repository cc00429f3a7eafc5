"""Who moves the object which way: the contact impulse on the object by the behaviour of each
robot touching it, and the impulse on those robots by the robots pressing on them.

`python -m mjx_swarm.crowd --robots 20,100 --arenas 8 --seconds 60 --variant "" --variant
chen_approach_avoid=true --out DIR` runs arenas of the Table I circle scenario (any variable can
be set per variant) on MuJoCo's C engine and, at every control step, reads each contact of the
object with a robot (`mj_contactForce`) and attributes its force to the behaviour that robot is
in. A contact between a robot touching the object and one that is not goes to the behaviour of
the second: that is how a robot that never touches the object still drives it, through the one
in front.
Forces are sampled at the end of each control period and multiplied by it, so an impulse is an
estimate at the control rate. Writes `crowd.csv` (one row per variant and behaviour, means per
arena) and prints it as a table.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mujoco
import numpy as np
import pandas as pd

from mjx_swarm import config, rollout
from mjx_swarm.columns import BEHAVIOURS

X_TOWARDS_GOAL = 0  # the goal lies along +x from the object's start (Scenario.goal_pos)


def contact_forces_on(
  m: mujoco.MjModel, d: mujoco.MjData, body: int
) -> list[tuple[int, np.ndarray]]:
  """Every contact force on ``body``: (the other body, the force on ``body`` in world axes, N).

  MuJoCo's contact frame has its normal (first row) from geom1 to geom2, and `mj_contactForce`
  gives the force geom1 exerts on geom2 in that frame."""
  out, f6 = [], np.zeros(6)
  for c in range(d.ncon):
    con = d.contact[c]
    b1, b2 = m.geom_bodyid[con.geom1], m.geom_bodyid[con.geom2]
    if body not in (b1, b2) or b1 == b2:
      continue
    mujoco.mj_contactForce(m, d, c, f6)
    f = con.frame.reshape(3, 3).T @ f6[:3]
    out.append((int(b1), f) if b2 == body else (int(b2), -f))
  return out


def impulses(s: config.Scenario, n_arenas: int, seconds: float, seed: int = 0) -> dict:
  """Runs ``n_arenas`` trials of ``s`` for ``seconds`` (or until all end) and sums, per arena,
  the x-impulse (towards the goal) on the object by the behaviour of the robot touching it.

  Returns:
    dict with ``share`` (5,), the fraction of robot time in each behaviour; ``touching_s``
    (5,), robot-seconds in contact with the object per arena; ``object_ns`` (5,), the
    x-impulse on the object per arena [N s]; ``relayed_ns`` (5,), the x-impulse on robots that
    touch the object by the other robots, by the pushing robot's behaviour, per arena [N s];
    ``object_x`` (n_arenas,), the object's x at the end [m]; ``seconds``, the time simulated.
  """
  prep = rollout.prepare([s] * n_arenas, [rollout.trial_seed(seed, 0, t) for t in range(n_arenas)])
  st = rollout.MujocoStepper(prep)
  m, n = prep.models[0], s.n_robots
  obj = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")
  robot = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"robot{i}"): i for i in range(n)}
  k = len(BEHAVIOURS)
  share, touching, on_obj, relayed = (np.zeros(k) for _ in range(4))
  dt = s.control_dt_s
  d = mujoco.MjData(m)
  steps = 0
  for _ in range(int(round(seconds / dt))):
    if st.advance():
      break
    steps += 1
    behaviour = np.asarray(st.carry.cs.behaviour)[:, :n]
    done = st.done
    for a in np.flatnonzero(~done):
      b = behaviour[a]
      share += np.bincount(b, minlength=k)
      st.batch.get_data(int(a), d)
      d.ctrl[:] = st.ctrl[a]
      mujoco.mj_forward(m, d)
      front = set()
      for other, f in contact_forces_on(m, d, obj):
        if other in robot:
          touching[b[robot[other]]] += dt
          on_obj[b[robot[other]]] += f[X_TOWARDS_GOAL] * dt
          front.add(other)
      for r in front:
        for other, f in contact_forces_on(m, d, r):
          if other in robot and other not in front:
            relayed[b[robot[other]]] += f[X_TOWARDS_GOAL] * dt
  x = np.array(st.qpos[:, 3 * n])  # the object's x (qpos layout: engines.step.split_qpos)
  return dict(
    share=share / max(share.sum(), 1),
    touching_s=touching / n_arenas,
    object_ns=on_obj / n_arenas,
    relayed_ns=relayed / n_arenas,
    object_x=x,
    seconds=steps * dt,
  )


def variant_values(text: str) -> dict:
  """``"a=1 b=true"`` -> {"a": 1.0, "b": True}, typed as the Scenario's fields ("" -> {})."""
  base, out = config.make(), {}
  for item in text.split():
    name, sep, value = item.partition("=")
    if not sep or not hasattr(base, name):
      raise SystemExit(f"--variant: {item!r} is not NAME=VALUE with NAME a scenario variable")
    if name in ("n_robots", "controller"):
      raise SystemExit(f"--variant: {name} is set by --{name.replace('n_', '')}, not a variant")
    old = getattr(base, name)
    out[name] = value == "true" if isinstance(old, bool) else type(old)(value)
  return out


def table(
  counts: list[int], n_arenas: int, seconds: float, variants: list[str], **base
) -> pd.DataFrame:
  """``crowd.csv``: a row per robot count, variant and behaviour (``impulses`` per arena)."""
  rows = []
  for n_robots, v in ((n, v) for n in counts for v in variants):
    s = config.make(n_robots=n_robots, **{**base, **variant_values(v)})
    r = impulses(s, n_arenas, seconds)
    for i, name in enumerate(BEHAVIOURS):
      rows.append(
        {
          "variant": v or "defaults",
          "n_robots": n_robots,
          "arenas": n_arenas,
          "seconds": r["seconds"],
          "behaviour": name,
          "time_share": r["share"][i],
          "touching_s": r["touching_s"][i],
          "object_impulse_x_ns": r["object_ns"][i],
          "relayed_impulse_x_ns": r["relayed_ns"][i],
          "object_x_end_m": float(np.mean(r["object_x"])),
        }
      )
  return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> int:
  ap = argparse.ArgumentParser(
    prog="python -m mjx_swarm.crowd", description=__doc__.split("\n\n")[0]
  )
  ap.add_argument("--robots", default="100", help="robot counts, a comma list")
  ap.add_argument("--arenas", type=int, default=8)
  ap.add_argument("--seconds", type=float, default=60.0)
  ap.add_argument("--controller", default="chen2015")
  ap.add_argument(
    "--variant", action="append", help='scenario variables, "a=1 b=true" ("": defaults)'
  )
  ap.add_argument("--out", type=Path)
  a = ap.parse_args(argv)
  counts = [int(n) for n in a.robots.split(",")]
  t = table(counts, a.arenas, a.seconds, a.variant or [""], controller=a.controller)
  if a.out:
    a.out.mkdir(parents=True, exist_ok=True)
    t.to_csv(a.out / "crowd.csv", index=False)
  print(t.to_string(index=False, float_format=lambda x: f"{x:.3f}"))
  return 0


if __name__ == "__main__":
  sys.exit(main())
