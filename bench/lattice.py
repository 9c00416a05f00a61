"""The anytime lattice planner next to OMPL on real maps and a generated 4-million-cell warehouse, in one run.

    .venv/bin/python bench/lattice.py [--pairs 20] [--maps tb3_sandbox,depot,Denver_1_256,maze512,warehouse]
                                      [--limit 5] [--bit-limit 10] [--short-limit 0.5]
                                      [--robots reeds-shepp,diff-drive]

For each map (each in a process of its own, so that its peak memory is its
own), `--pairs` start/goal pairs of free poses (bench/ompl_plan.py's, seed 42)
for a 0.6 x 0.4 m box, a Reeds-Shepp car (0.5 m radius) and a diff drive
(0.5 m/s, 1 rad/s).  The planners: the lattice planner (anytime, the default;
and with a fixed weight of 1.5) run in this process by planner.pipeline.plan,
as a warm worker runs them (its compiled kernels loaded first, planner.warm_up), the map's collision world
built inside the first plan's time (as a worker does for a new map); OMPL's RRTConnect with our
shortcutting and BITstar with `--bit-limit` s through planner.solve.  The anytime lattice with
`--short-limit` s also goes through planner.solve, as a caller's plan does, timed by the caller's whole wait
(stats.wall_time): the planning workers build the map's collision world in the first plan's time (the zygote
they fork from started before, on a map of its own).  Printed per map and robot:
problems solved, median planning time of the first plan (the lattice's first
improvement) and of the whole plan, the largest overrun of the time limit,
the lattice's cost over BITstar's on the problems both solved whose direct
steering path is not free (every planner returns that one where it is; median,
and how many at or below 1), and the map process's peak resident memory.  Every
returned path is checked by the exact continuous check ('colliding').
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import time

import numpy as np

from wheelplan import maps  # noqa: E402
from wheelplan.maps.collision import CollisionWorld  # noqa: E402
from wheelplan.maps.footprint import Footprint  # noqa: E402
from wheelplan.planner import Problem, Robot, solve  # noqa: E402
from wheelplan.planner.pipeline import plan  # noqa: E402
from wheelplan.planner.warm_up import warm_up  # noqa: E402

sys.path.insert(1, os.path.dirname(__file__))
from ompl_plan import DATA, pairs  # noqa: E402

FOOTPRINT = Footprint.box(0.6, 0.4)
ROBOTS = {
    "reeds-shepp": Robot("reeds-shepp", {"turning_radius": 0.5}, FOOTPRINT),
    "diff-drive": Robot("diff-drive", {"v_max": 0.5, "omega_max": 1.0}, FOOTPRINT),
}
MAPS = {
    "tb3_sandbox": ("ros/tb3_sandbox.yaml", {}),
    "depot": ("ros/depot.yaml", {}),
    "Denver_1_256": ("movingai/Denver_1_256.map", {"cell_size": 0.1}),
    "maze512": ("movingai/maze512-32-9.map", {"cell_size": 0.25}),
    "warehouse": (None, {}),  # generated: warehouse()
}


def warehouse(n: int = 2000, res: float = 0.05) -> maps.Map:
    """A generated n x n-cell warehouse (4 million cells at 0.05 m: 100 x 100 m): outer walls, rows of racks
    1.2 m deep and 18 m long with 2.4 m aisles, cross aisles 4 m wide between blocks, and a few pallets."""
    occ = np.zeros((n, n), dtype=bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    c = lambda m: int(round(m / res))  # noqa: E731
    y = 4.0
    while y + 1.2 < n * res - 4.0:
        x = 4.0
        while x + 18.0 < n * res - 4.0:
            occ[c(y):c(y + 1.2), c(x):c(x + 18.0)] = True
            x += 22.0
        y += 3.6
    rng = np.random.default_rng(7)
    for _ in range(60):  # pallets left in the cross aisles
        px, py = rng.uniform(4, n * res - 4), rng.uniform(4, n * res - 4)
        occ[c(py):c(py + 0.8), c(px):c(px + 1.2)] = True
    return maps.Map.from_grid(occ, res)


def load(name: str) -> maps.Map:
    rel, opts = MAPS[name]
    return warehouse() if rel is None else maps.load(os.path.join(DATA, rel), **opts)


def lattice_runs(m, robot, problems, limit, **options):
    """The lattice in this process, as a warm worker plans: the first plan builds the map's collision world."""
    out, world = [], None
    for k, (a, b) in enumerate(problems):
        t0 = time.perf_counter()
        setup = 0.0
        if world is None:
            world = CollisionWorld(m, robot.footprint)
            setup = time.perf_counter() - t0
        r = plan(Problem(m, robot, a, b, planner="lattice", time_limit=limit, seed=k + 1, **options), world,
                 setup_time=setup)
        out.append(row(r, world, limit))
    return out


def solve_runs(m, world, robot, problems, planner, limit, wall: bool = False):
    """Through planner.solve, in the planning workers; ``wall``: the time is the caller's whole wait."""
    return [row(solve(Problem(m, robot, a, b, planner=planner, time_limit=limit, seed=k + 1)), world, limit, wall)
            for k, (a, b) in enumerate(problems)]


def row(r, world, limit, wall: bool = False) -> dict:
    ok = r.status == "exact"
    took = r.stats.wall_time if wall else r.stats.planning_time
    first = r.stats.improvements[0]["time"] if r.stats.improvements else took
    return {"ok": ok, "time": took, "first": first, "over": took - limit,
            "cost": r.cost if ok else math.nan, "colliding": ok and not world.path_free(r.path),
            "bound": r.stats.suboptimality_bound}


def one_map(name: str, args) -> None:
    warm_up()  # as a warm worker's zygote does: no plan here loads a compiled kernel in its time
    t0 = time.perf_counter()
    m = load(name)
    world = CollisionWorld(m, FOOTPRINT)
    problems = pairs(m, world, args.pairs, np.random.default_rng(42))
    made = time.perf_counter() - t0
    # the planning workers' zygote started (once a process, not a plan's time), on a map of its own
    solve(Problem(maps.Map.from_grid(np.zeros((20, 20), dtype=bool), 0.1), ROBOTS["reeds-shepp"], (0.5, 0.5, 0.0),
                  (1.5, 1.5, 0.0), planner="lattice", time_limit=5.0))
    dump = {}
    for rname in args.robots.split(","):
        robot = ROBOTS[rname]
        # a problem whose direct steering path is free needs no search: every planner returns that path
        direct = [world.path_free(robot.steering.path(a, b)) for a, b in problems]
        rows = {}
        if args.short_limit > 0:  # the limit as a caller of solve() sees it, first: the workers build the map's
            # world in the first plan's time; then the polish, not the search, fills the limit
            rows[f"lattice {args.short_limit:g} s"] = solve_runs(m, world, robot, problems, "lattice", args.short_limit,
                                                                  wall=True)
        rows.update({"lattice": lattice_runs(m, robot, problems, args.limit),
                     "lattice w=1.5": lattice_runs(m, robot, problems, args.limit, heuristic_weight=1.5),
                     "RRTConnect+sc": solve_runs(m, world, robot, problems, "RRTConnect", args.limit)})
        if args.bit_limit > 0:
            rows["BITstar"] = solve_runs(m, world, robot, problems, "BITstar", args.bit_limit)
        bit = [r["cost"] for r in rows.get("BITstar", [{"cost": math.nan}] * len(problems))]
        dump[rname] = {"direct": direct, **rows}
        for planner, res in rows.items():
            ok = [r for r in res if r["ok"]]
            ratios = [r["cost"] / b for r, b, d in zip(res, bit, direct) if r["ok"] and b == b and not d]
            mine = planner != "BITstar" and ratios
            bounds = [r["bound"] for r in ok if r["bound"] is not None]
            print(f"{name:13s} {rname:12s} {planner:14s} {len(ok):3d}/{len(res):<3d} "
                  f"{1e3 * statistics.median(r['first'] for r in res):9.1f} "
                  f"{1e3 * statistics.median(r['time'] for r in res):9.1f} "
                  f"{1e3 * max(r['over'] for r in res):+9.1f} "
                  + (f"{statistics.median(ratios):8.3f} {sum(x <= 1.0 + 1e-9 for x in ratios):3d}/{len(ratios):<3d}"
                     if mine else f"{'':8s} {'':7s}")
                  + (f" {statistics.median(bounds):7.3f}" if bounds else f" {'':7s}")
                  + f" {sum(r['colliding'] for r in res):5d}", flush=True)
    if args.json:
        with open(f"{args.json}.{name}.json", "w") as f:
            json.dump(dump, f)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{name:13s} {m.occupied.shape[1]} x {m.occupied.shape[0]} cells at {m.resolution:g} m; map, world and "
          f"problems made in {made:.1f} s; peak RSS of the lattice's process {peak:.0f} MiB; direct path free on "
          + ", ".join(f"{sum(d['direct'])} ({r})" for r, d in dump.items()), flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--maps", default=",".join(MAPS))
    ap.add_argument("--robots", default=",".join(ROBOTS))
    ap.add_argument("--limit", type=float, default=5.0)
    ap.add_argument("--bit-limit", type=float, default=10.0, help="0: no BITstar")
    ap.add_argument("--short-limit", type=float, default=0.5, help="the anytime lattice again with this limit (0: not)")
    ap.add_argument("--json", help="also write each map's rows to JSON.MAP.json")
    ap.add_argument("--one", help=argparse.SUPPRESS)  # a map's own process
    args = ap.parse_args()
    if args.one:
        return one_map(args.one, args)
    if not os.path.isdir(DATA):
        sys.exit("bench/lattice.py reads the maps of ../shared/data, which this checkout does not have")
    print(f"{args.pairs} start/goal pairs per map, 0.6 x 0.4 m box; lattice and RRTConnect limits {args.limit:g} s, "
          f"BITstar {args.bit_limit:g} s")
    hdr = (f"{'map':13s} {'robot':12s} {'planner':14s} {'solved':7s} {'first ms':>9s} {'median ms':>9s} "
           f"{'max over':>9s} {'/BIT* med':>8s} {'<=BIT*':>7s} {'bound':>7s} {'coll.':>5s}")
    print(hdr)
    print("-" * len(hdr), flush=True)
    for name in args.maps.split(","):
        subprocess.run([sys.executable, __file__, "--one", name, *sys.argv[1:]], check=True)


if __name__ == "__main__":
    main()
