"""The tracking controllers on held-out plans of real maps, with wheel noise and slip, beside open-loop replay.

    .venv/bin/python bench/execution.py [--pairs 25] [--maps depot,tb3_sandbox] [--rate 50]

For each map, `--pairs` start/goal pairs of free poses (bench/ompl_plan.py's
pairs, seed 7: not the pairs the other benchmarks plan) for a 0.6 x 0.4 m box
as a Reeds-Shepp car (0.5 m radius), a diff drive (0.5 m/s, 1 rad/s) and a
mecanum omni robot, planned by the lattice planner (1 s).  Each exact plan is
time-scaled (10 % margin, 1 m/s^2 and 2 rad/s^2) and simulated at `--rate` Hz
from a start 5 cm, 5 cm, 0.05 rad off, with 2 % wheel-speed noise and 1 % slip
(seed = the plan's number): the nonlinear law (13.31) and the reference-point
law (13.29, P 0.3 m ahead) for the car and the diff drive, the feedforward +
PI law (13.11) for the omni robot; the reference is the same run with every
gain 0 (the feedforward alone: the nominal commands replayed open loop).
The plans are made twice: for the box itself, and for the box padded by
`--pad` on every side (the simulation still checks the true motion with
the box itself), to show what a margin of clearance buys.
Printed per robot and law: median and p95 over the plans of the largest and
of the final position error (true against desired, m) and of the final
odometry drift (m), how many true motions collided on the map (the exact
continuous check of the swept footprint), and the simulation speed (simulated
s per wall s).
"""

from __future__ import annotations

import argparse
import os
from itertools import product
import statistics
import sys
import time

import numpy as np

from wheelplan import maps
from wheelplan.execution import Noise, TimeScaling, controller, simulate, time_scale
from wheelplan.maps.collision import CollisionWorld
from wheelplan.maps.footprint import Footprint
from wheelplan.planner import Outcome, Problem, Robot
from wheelplan.planner.pipeline import plan

sys.path.insert(1, os.path.dirname(__file__))
from ompl_plan import DATA, MAPS, pairs  # noqa: E402

FOOTPRINT = Footprint.box(0.6, 0.4)
ROBOTS = {  # model, parameters, the laws and their gains
    "reeds-shepp": ({"turning_radius": 0.5}, {"nonlinear": (1, 1, 1), "reference-point": (1,)}),
    "diff-drive": ({"v_max": 0.5, "omega_max": 1.0}, {"nonlinear": (1, 1, 1), "reference-point": (1,)}),
    "omni": ({}, {"feedforward-pi": (1, 0.1)}),
}
SCALING = TimeScaling(margin=0.1, accel=1.0, alpha=2.0)
NOISE = Noise(wheel=0.02, slip=0.01)
OFFSET = (0.05, 0.05, 0.05)


def q(values, p):
    return float(np.quantile(values, p)) if values else float("nan")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=25)
    ap.add_argument("--maps", default="depot,tb3_sandbox")
    ap.add_argument("--rate", type=float, default=50.0)
    ap.add_argument("--pad", type=float, default=0.05, help="also plan with the box this much larger on every side (m)")
    args = ap.parse_args()
    footprints = {"exact": FOOTPRINT}
    if args.pad > 0:
        footprints[f"padded {args.pad * 100:g} cm"] = Footprint.box(0.6 + 2 * args.pad, 0.4 + 2 * args.pad)
    rows: dict[tuple[str, str, str], list[dict]] = {}
    for name in args.maps.split(","):
        planned = {}
        rel, opts = MAPS[name]
        m = maps.load(os.path.join(DATA, rel), **opts)
        world = CollisionWorld(m, FOOTPRINT)
        problems = pairs(m, world, args.pairs, np.random.default_rng(7))
        for (rname, (params, laws)), (fname, fp) in product(ROBOTS.items(), footprints.items()):
            robot = Robot(rname, params, fp)
            for k, (start, goal) in enumerate(problems):
                r = plan(Problem(m, robot, start, goal, planner="lattice", time_limit=1.0))
                planned[rname, fname] = planned.get((rname, fname), 0) + (r.status == Outcome.EXACT)
                if r.status != Outcome.EXACT:
                    continue
                traj = time_scale(r.path, robot.steering, SCALING)
                for law, gains in laws.items():
                    for label, g in ((f"{fname}, closed loop", gains),
                                     (f"{fname}, open loop (ref.)", tuple(0 for _ in gains))):
                        ctrl = controller(law, traj, g)
                        t0 = time.perf_counter()
                        sim = simulate(ctrl, args.rate, OFFSET, NOISE, seed=k, world=world)
                        wall = time.perf_counter() - t0
                        e, d = sim.tracking_error(), sim.odometry_drift()
                        rows.setdefault((rname, law, label), []).append(
                            {"max": e["position"]["max"], "final": e["position"]["final"], "drift": d["final"],
                             "collided": not sim.collision_free, "speed": traj.duration / wall})
        print(f"{name}: exact plans {', '.join(f'{a} {b} {v}' for (a, b), v in planned.items())} of {args.pairs}",
              file=sys.stderr)
    print(f"{'robot':12s} {'law':16s} {'plans, run':32s} {'plans':>5s}  {'max error m: med (p95)':>23s}  "
          f"{'final error m: med (p95)':>25s}  {'drift m: med (p95)':>19s}  {'collided':>8s}  {'sim s / wall s':>14s}")
    for (rname, law, label), rs in rows.items():
        mx, fi, dr = [r["max"] for r in rs], [r["final"] for r in rs], [r["drift"] for r in rs]
        print(f"{rname:12s} {law:16s} {label:32s} {len(rs):5d}  {statistics.median(mx):10.4f} ({q(mx, 0.95):8.4f})  "
              f"{statistics.median(fi):12.4f} ({q(fi, 0.95):8.4f})  {statistics.median(dr):7.4f} ({q(dr, 0.95):7.4f})  "
              f"{sum(r['collided'] for r in rs):8d}  {statistics.median([r['speed'] for r in rs]):14.0f}")


if __name__ == "__main__":
    main()
