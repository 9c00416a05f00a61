"""The subdivision planner (grid reference, recursive subdivision, shortcut) against OMPL BITstar with 10 s.

    .venv/bin/python bench/subdivision.py [--pairs 20] [--maps depot,Denver_1_256]

For each map, `--pairs` random start/goal pairs of free poses (fixed seed) for a
0.6 x 0.4 m box, a Reeds-Shepp car (0.5 m radius) and a diff drive (0.5 m/s,
1 rad/s).  Subdivision: success where a reference path exists, median and 95th
percentile of the total time (reference + subdivision + shortcut +
certification, in the worker), and its cost over BITstar's on the problems
both solved (median ratio).  Every returned path is checked by the exact
continuous check.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys

import numpy as np

from wheelplan.planner import Problem, Robot, solve  # noqa: E402

from ompl_plan import DATA, FOOTPRINT, problems  # noqa: E402

ROBOTS = {"reeds-shepp": Robot("reeds-shepp", {"turning_radius": 0.5}, FOOTPRINT),
          "diff-drive": Robot("diff-drive", {"v_max": 0.5, "omega_max": 1.0}, FOOTPRINT)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--maps", default="depot,Denver_1_256")
    ap.add_argument("--bitstar", type=float, default=10.0, help="BITstar's time limit (s)")
    args = ap.parse_args()
    if not os.path.isdir(DATA):
        sys.exit("bench/subdivision.py reads the maps of ../shared/data, which this checkout does not have")
    print(f"{args.pairs} pairs per map, 0.6 x 0.4 m box; subdivision (2 s limit) vs BITstar ({args.bitstar:g} s)")
    hdr = (f"{'map':13s} {'robot':12s} {'ref exists':>10s} {'success':>8s} {'median ms':>10s} {'p95 ms':>8s} "
           f"{'BIT* ok':>8s} {'cost/BIT* med':>14s} {'worst':>7s} {'colliding':>10s}")
    print(hdr)
    print("-" * len(hdr))
    for name in args.maps.split(","):
        m, world, probs = problems(name, args.pairs)
        for rname, robot in ROBOTS.items():
            refs = ok = bit_ok = bad = 0
            times, ratios = [], []
            for k, (a, b) in enumerate(probs):
                r = solve(Problem(m, robot, a, b, planner="subdivision", time_limit=2.0, seed=k + 1))
                refs += not r.reason.startswith("no reference path")
                bit = solve(Problem(m, robot, a, b, planner="BITstar", time_limit=args.bitstar, seed=k + 1))
                bit_ok += bit.status == "exact"
                if r.status == "exact":
                    ok += 1
                    times.append(r.stats.planning_time * 1e3)
                    bad += not world.path_free(r.path)
                    if bit.status == "exact":
                        ratios.append(r.cost / bit.cost)
            med = statistics.median(times) if times else math.nan
            p95 = float(np.percentile(times, 95)) if times else math.nan
            rmed = statistics.median(ratios) if ratios else math.nan
            worst = max(ratios) if ratios else math.nan
            print(f"{name:13s} {rname:12s} {refs:10d} {ok:8d} {med:10.1f} {p95:8.1f} {bit_ok:8d} {rmed:14.3f} {worst:7.3f} {bad:10d}",
                  flush=True)
    print("success counts solved problems; cost/BIT*: subdivision's cost over BITstar's on the problems both solved")


if __name__ == "__main__":
    main()
