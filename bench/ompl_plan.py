"""Planning with OMPL on real maps: our steering plugged into OMPL, next to OMPL's native Reeds-Shepp planning.

    .venv/bin/python bench/ompl_plan.py [--pairs 20] [--maps depot,tb3_sandbox,Denver_1_256] [--simplify]

For each map, `--pairs` random start/goal pairs of free poses (fixed seed) for a
0.6 x 0.4 m box.  Each model (Reeds-Shepp and Dubins with a 0.5 m radius, a
diff drive at 0.5 m/s and 1 rad/s, a mecanum omni) plans with RRTConnect (2 s
limit), RRTstar (2 s) and BITstar (2 s) as one experiment of `wheelplan bench`
(run_experiment on the local executor: planner.solve, one run at a time, seed 0): success rate,
median planning time (in the worker: search, shortcutting, certification; the
collision world kept by the planning worker, built in the first plan on each map) and median cost.  The reference is OMPL alone:
its ReedsSheppStateSpace with its own discrete motion validation (states every
1/4 cell along each motion, checked by the same exact pose check, on the map's
collision world built before the timing, as the planning zygote keeps ours) and
its path-length objective, in this process.  Every returned path is then
checked by the exact continuous check; 'colliding' counts the paths that fail it.
With --simplify: our shortcut next to OMPL's PathSimplifier on the same raw
paths (simplify_side_by_side).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

import numpy as np

from wheelplan import maps  # noqa: E402
from wheelplan.maps.collision import CollisionWorld  # noqa: E402
from wheelplan.maps.footprint import Footprint  # noqa: E402
from wheelplan.planner import Problem, Robot  # noqa: E402
from wheelplan.steering import ReedsShepp  # noqa: E402
from wheelplan.steering.path import concatenate  # noqa: E402
from wheelplan.api.documents import path_of  # noqa: E402
from wheelplan.batch import run_experiment  # noqa: E402

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "maps")
MAPS = {
    "depot": ("ros/depot.yaml", {}),
    "tb3_sandbox": ("ros/tb3_sandbox.yaml", {}),
    "Denver_1_256": ("movingai/Denver_1_256.map", {"cell_size": 0.1}),
}
FOOTPRINT = Footprint.box(0.6, 0.4)
ROBOTS = {
    "reeds-shepp": Robot("reeds-shepp", {"turning_radius": 0.5}, FOOTPRINT),
    "dubins": Robot("dubins", {"turning_radius": 0.5}, FOOTPRINT),
    "diff-drive": Robot("diff-drive", {"v_max": 0.5, "omega_max": 1.0}, FOOTPRINT),
    "omni": Robot("omni", {}, FOOTPRINT),
}
PLANNERS = {"RRTConnect": 2.0, "RRTstar": 2.0, "BITstar": 2.0}


def pairs(m, world, n, rng):
    """n start/goal pairs of free poses, apart by a quarter of the free region's smaller side."""
    free_cells = np.argwhere(~m.occupied)
    (r0, c0), (r1, c1) = free_cells.min(axis=0), free_cells.max(axis=0) + 1
    xmin, xmax = m.origin[0] + c0 * m.resolution, m.origin[0] + c1 * m.resolution
    ymin, ymax = m.origin[1] + r0 * m.resolution, m.origin[1] + r1 * m.resolution
    out = []
    while len(out) < n:
        q = np.column_stack([rng.uniform(xmin, xmax, 400), rng.uniform(ymin, ymax, 400), rng.uniform(-math.pi, math.pi, 400)])
        free = q[world.are_free(q)]
        for a, b in zip(free[0::2], free[1::2]):
            if math.dist(a[:2], b[:2]) > 0.25 * min(xmax - xmin, ymax - ymin) and len(out) < n:
                out.append((tuple(a), tuple(b)))
    return out


def problems(name: str, n: int):
    """The map called ``name``, its collision world for FOOTPRINT, and n start/goal pairs (seed 42)."""
    rel, opts = MAPS[name]
    m = maps.load(os.path.join(DATA, rel), **opts)
    world = CollisionWorld(m, FOOTPRINT)
    return m, world, pairs(m, world, n, np.random.default_rng(42))


def rs_space(m):
    """OMPL's ReedsSheppStateSpace (0.5 m radius) bounded by the map."""
    from ompl import base as ob

    space = ob.ReedsSheppStateSpace(0.5)
    b = ob.RealVectorBounds(2)
    b.setLow(0, m.bounds[0]); b.setHigh(0, m.bounds[2]); b.setLow(1, m.bounds[1]); b.setHigh(1, m.bounds[3])
    space.setBounds(b)
    return space


def native_rs(m, exact_world, start, goal, planner, time_limit, seed):
    """OMPL alone: ReedsSheppStateSpace, its discrete motion validator, its path length objective.

    Its pose check is the map's CollisionWorld, built before the timing as ours is (the planning zygote keeps
    it between plans on one map).
    """
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed)
    world = exact_world
    t0 = time.perf_counter()
    space = rs_space(m)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(lambda s: world.is_free((s.getX(), s.getY(), s.getYaw())))
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(0.25 * m.resolution / space.getMaximumExtent())
    s, g = space.allocState(), space.allocState()
    for st, q in ((s, start), (g, goal)):
        st.setX(q[0]); st.setY(q[1]); st.setYaw(q[2])
    ss.setStartAndGoalStates(s, g, 1e-9)
    ss.setPlanner(getattr(og, planner)(si))
    ok = ss.solve(time_limit) and ss.haveExactSolutionPath()
    elapsed = time.perf_counter() - t0
    if not ok:
        return False, elapsed, None, None
    sol = ss.getSolutionPath()
    states = [(sol.getState(i).getX(), sol.getState(i).getY(), sol.getState(i).getYaw()) for i in range(sol.getStateCount())]
    rs = ReedsShepp(0.5)
    path = concatenate([rs.path(a, b) for a, b in zip(states, states[1:])])
    return True, elapsed, path.cost, exact_world.path_free(path)


def simplify_side_by_side(name: str, n: int, limit: float = 1.0) -> None:
    """On the same raw RRTConnect paths (our OMPL search, before any shortcutting) of the Reeds-Shepp car: our
    shortcut on the waypoints only, our shortcut (refined along the legs), and OMPL's PathSimplifier.simplify
    (reduceVertices, shortcutPath, B-spline smoothing, collapsing close vertices, until it converges) in OMPL's
    ReedsSheppStateSpace with our exact motion validator, both with ``limit`` s.  Costs are our exact
    Reeds-Shepp costs through the returned states; every result is checked collision-free exactly."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    import wheelplan.planner.shortcut as SC
    from wheelplan.planner.context import Context
    from wheelplan.planner.ompl_backend import _MotionValidator, _Counters, search
    from wheelplan.planner.problem import Stats
    from wheelplan.planner.termination import Termination

    ou.setLogLevel(ou.LOG_NONE)
    m, world, probs = problems(name, n)
    robot = ROBOTS["reeds-shepp"]
    sf = robot.steering
    rows = []
    for k, (a, b) in enumerate(probs):
        p = Problem(m, robot, a, b, planner="RRTConnect", time_limit=5.0, seed=k + 1)
        found = search(p, Context(sf, world, Stats(), Termination(time.perf_counter() + 5.0)))
        if not found.states:
            continue
        states = found.states
        raw = sum(sf.distance(x, y) for x, y in zip(states, states[1:]))
        out = {"raw": raw}
        for label, rounds in (("vertices", 0), ("refined", SC.ROUNDS)):
            keep, SC.ROUNDS = SC.ROUNDS, rounds
            t0 = time.perf_counter()
            st, legs, _ = SC.shortcut(states, [sf.path(x, y) for x, y in zip(states, states[1:])], sf, world,
                                      time.perf_counter() + limit)
            out[label] = (sum(q.cost for q in legs), time.perf_counter() - t0, all(world.path_free(q) for q in legs))
            SC.ROUNDS = keep
        space = rs_space(m)
        si = ob.SpaceInformation(space)
        si.setStateValidityChecker(lambda s: world.is_free((s.getX(), s.getY(), s.getYaw())))
        si.setMotionValidator(_MotionValidator(si, sf, world, _Counters()))
        si.setup()
        path = og.PathGeometric(si)
        for q in states:
            s = space.allocState()
            s.setX(q[0]); s.setY(q[1]); s.setYaw(q[2])
            path.append(s)
        ou.RNG.setSeed(k + 1)
        t0 = time.perf_counter()
        og.PathSimplifier(si).simplify(path, limit)
        took = time.perf_counter() - t0
        qs = [(path.getState(i).getX(), path.getState(i).getY(), path.getState(i).getYaw()) for i in range(path.getStateCount())]
        legs = [sf.path(x, y) for x, y in zip(qs, qs[1:])]
        out["OMPL"] = (sum(q.cost for q in legs), took, all(world.path_free(q) for q in legs))
        rows.append(out)
    med = lambda xs: statistics.median(xs) if xs else math.nan  # noqa: E731
    for label in ("vertices", "refined", "OMPL"):
        ratio = [r[label][0] / r["OMPL"][0] for r in rows]
        print(f"{name:13s} {label:9s} {len(rows):3d} {med([r['raw'] for r in rows]):9.2f} "
              f"{med([r[label][0] for r in rows]):9.2f} {med([r[label][0] / r['raw'] for r in rows]):8.3f} "
              f"{med(ratio):8.3f} {sum(x <= 1 + 1e-9 for x in ratio):3d}/{len(ratio):<3d} "
              f"{1e3 * med([r[label][1] for r in rows]):8.1f} {sum(not r[label][2] for r in rows):6d}", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--maps", default=",".join(MAPS))
    ap.add_argument("--planners", default=",".join(PLANNERS))
    ap.add_argument("--simplify", action="store_true",
                    help="only our shortcut next to OMPL's PathSimplifier on the same raw RRTConnect paths")
    args = ap.parse_args()
    if not os.path.isdir(DATA):
        sys.exit("bench/ompl_plan.py reads the maps of ../shared/data, which this checkout does not have")
    if args.simplify:
        print(f"{args.pairs} raw RRTConnect paths per map (Reeds-Shepp, r = 0.5 m, 0.6 x 0.4 m box), 1 s each to simplify")
        print(f"{'map':13s} {'shortcut':9s} {'n':>3s} {'raw cost':>9s} {'cost':>9s} {'/raw':>8s} {'/OMPL':>8s} "
              f"{'<=OMPL':>7s} {'ms':>8s} {'colliding':>6s}")
        for name in args.maps.split(","):
            simplify_side_by_side(name, args.pairs)
        return
    print(f"{args.pairs} start/goal pairs per map, 0.6 x 0.4 m box, limits: " + ", ".join(f"{k} {v:g} s" for k, v in PLANNERS.items()))
    hdr = f"{'map':13s} {'robot':17s} {'planner':11s} {'success':>8s} {'median s':>9s} {'median cost':>12s} {'colliding':>10s}"
    print(hdr)
    print("-" * len(hdr))
    for name in args.maps.split(","):
        m, world, probs = problems(name, args.pairs)
        rel, opts = MAPS[name]
        planners = args.planners.split(",")
        # ours: one experiment of wheelplan bench (run_experiment) on the same pairs, one seed
        frame_rows = run_experiment({
            "name": f"ompl-plan-{name}", "runs": 1, "time_limit": max(PLANNERS[p] for p in planners),
            "maps": [{"file": os.path.join(DATA, rel), **opts, "problems": [[list(a), list(b)] for a, b in probs]}],
            "robots": [{"name": rname, "model": robot.model, **{k: v for k, v in robot.params.items() if v is not None},
                        "footprint": {"type": "box", "length": 0.6, "width": 0.4}} for rname, robot in ROBOTS.items()],
            "planners": [{"name": p, "planner": p, "time_limit": PLANNERS[p]} for p in planners]}, keep_paths=True,
            workers=1).to_dict("records")
        for planner in planners:
            for rname in ROBOTS:
                runs = [r for r in frame_rows if r["robot"] == rname and r["planner"] == planner]
                solved = [r for r in runs if r["solved"]]
                times = [r["time"] for r in solved]
                costs = [r["cost"] for r in solved]
                bad = sum(not world.path_free(path_of(r["plan"])) for r in solved)
                med_t = statistics.median(times) if times else math.nan
                med_c = statistics.median(costs) if costs else math.nan
                print(f"{name:13s} {rname:17s} {planner:11s} {len(solved) / len(probs):8.2f} {med_t:9.3f} {med_c:12.2f} "
                      f"{bad:10d}", flush=True)
            limit = PLANNERS[planner]
            ok, times, costs, bad = 0, [], [], 0
            for k, (a, b) in enumerate(probs):
                solved, t, c, free = native_rs(m, world, a, b, planner, limit, k + 1)
                if solved:
                    ok += 1
                    times.append(t)
                    costs.append(c)
                    bad += not free
            med_t = statistics.median(times) if times else math.nan
            med_c = statistics.median(costs) if costs else math.nan
            print(f"{name:13s} {'OMPL-native RS':17s} {planner:11s} {ok / len(probs):8.2f} {med_t:9.3f} {med_c:12.2f} {bad:10d}", flush=True)
    print("median s: planning time of the solved problems (ours: inside the worker, set-up and certification included)")


if __name__ == "__main__":
    main()
