"""The state-lattice planner next to OMPL on real maps, in one process and one run.

    .venv/bin/python bench/lattice.py [--pairs 20] [--maps tb3_sandbox,depot,Denver_1_256] [--bit-limit 10]

For each map, `--pairs` start/goal pairs of free poses (bench/ompl_plan.py's,
seed 42) for a 0.6 x 0.4 m box, a Reeds-Shepp car (0.5 m radius) and a diff
drive (0.5 m/s, 1 rad/s).  Every planner runs through planner.solve (a worker
process each, planning time measured inside it): the lattice planner (A*,
optimal over the lattice; and weighted A*, w = 1.05 and 1.1), OMPL RRTConnect with our
shortcutting, and OMPL BITstar with a `--bit-limit` s budget.  Printed per
map and robot: success rate, median and 95th-percentile planning time, median
cost, and the lattice's cost over BITstar's on the problems both solved
(median, worst, and how many within 5%).  Every returned path is checked by
the exact continuous collision check ('colliding').
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys

import numpy as np

from wheelplan.maps.footprint import Footprint  # noqa: E402
from wheelplan.planner import Problem, Robot, solve  # noqa: E402

sys.path.insert(1, os.path.dirname(__file__))
from ompl_plan import DATA, problems  # noqa: E402

FOOTPRINT = Footprint.box(0.6, 0.4)
ROBOTS = {
    "reeds-shepp": Robot("reeds-shepp", {"turning_radius": 0.5}, FOOTPRINT),
    "diff-drive": Robot("diff-drive", {"v_max": 0.5, "omega_max": 1.0}, FOOTPRINT),
}


def run(m, world, robot, pairs, planner, limit, **options):
    out = []
    for k, (a, b) in enumerate(pairs):
        r = solve(Problem(m, robot, a, b, planner=planner, time_limit=limit, seed=k + 1, **options))
        ok = r.status == "exact"
        out.append((ok, r.stats.planning_time, r.cost if ok else math.nan, ok and not world.path_free(r.path)))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--maps", default="tb3_sandbox,depot,Denver_1_256")
    ap.add_argument("--bit-limit", type=float, default=10.0)
    args = ap.parse_args()
    if not os.path.isdir(DATA):
        sys.exit("bench/lattice.py reads the maps of ../shared/data, which this checkout does not have")
    print(f"{args.pairs} start/goal pairs per map, 0.6 x 0.4 m box; lattice and RRTConnect limits 10 s, "
          f"BITstar {args.bit_limit:g} s")
    hdr = (f"{'map':13s} {'robot':12s} {'planner':16s} {'success':>8s} {'median ms':>10s} {'p95 ms':>8s} "
           f"{'median cost':>12s} {'cost/BIT* med':>14s} {'worst':>6s} {'<=5%':>6s} {'colliding':>10s}")
    print(hdr)
    print("-" * len(hdr))
    for name in args.maps.split(","):
        m, world, pairs = problems(name, args.pairs)
        for rname, robot in ROBOTS.items():
            rows = {
                "BITstar": run(m, world, robot, pairs, "BITstar", args.bit_limit),
                "lattice": run(m, world, robot, pairs, "lattice", 10.0),
                "lattice w=1.05": run(m, world, robot, pairs, "lattice", 10.0, heuristic_weight=1.05),
                "lattice w=1.1": run(m, world, robot, pairs, "lattice", 10.0, heuristic_weight=1.1),
                "RRTConnect+sc": run(m, world, robot, pairs, "RRTConnect", 10.0),
            }
            bit = [c for _, _, c, _ in rows["BITstar"]]
            for planner, res in rows.items():
                ok = [r for r in res if r[0]]
                times = [r[1] for r in res]
                costs = [r[2] for r in ok]
                ratios = [r[2] / b for r, b in zip(res, bit) if r[0] and b == b]
                med_r = f"{statistics.median(ratios):14.3f}" if ratios and planner != "BITstar" else f"{'':14s}"
                worst = f"{max(ratios):6.3f}" if ratios and planner != "BITstar" else f"{'':6s}"
                within = f"{sum(x <= 1.05 for x in ratios):3d}/{len(ratios):<2d}" if ratios and planner != "BITstar" else f"{'':6s}"
                print(f"{name:13s} {rname:12s} {planner:16s} {len(ok) / len(res):8.2f} "
                      f"{1e3 * statistics.median(times):10.1f} {1e3 * np.percentile(times, 95):8.1f} "
                      f"{statistics.median(costs) if costs else math.nan:12.2f} {med_r} {worst} {within} "
                      f"{sum(r[3] for r in res):10d}", flush=True)


if __name__ == "__main__":
    main()
