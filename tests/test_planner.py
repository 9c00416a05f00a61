"""Planning among obstacles end to end, each plan checked here independently of the planner's own checks."""

import dataclasses
import math
import os
import time

import numpy as np
import pytest
import shapely

from wheelplan import maps
from wheelplan.maps.footprint import Footprint
from wheelplan.planner import PlannerError, Problem, Robot, solve

ROOT = os.path.join(os.path.dirname(__file__), "..")
SHARED = os.path.join(ROOT, "..", "shared", "data", "maps")
needs_shared = pytest.mark.skipif(not os.path.isdir(SHARED), reason="../shared/data is not in this clone (developers' workspace only)")
LOT = os.path.join(ROOT, "examples", "parking_lot.yaml")


def box_corners(length, width, rear):
    return np.array([(-rear, -width / 2), (length - rear, -width / 2), (length - rear, width / 2), (-rear, width / 2)])


def check_plan(m, corners, result, problem, step=0.05):
    """The plan's sampled poses: collision-free by shapely, ends met, motion the model can make."""
    assert result.status == "exact", result.reason
    check_poses(m, corners, result.path.sample(step), problem, step)


def check_poses(m, corners, q, problem, step):
    """Poses (N, 3) sampled every ``step``: collision-free by shapely, ends met, motion the model can make."""
    q = np.asarray(q, dtype=float)
    # collision-free: footprint corners by hand against the occupied cells and the bounds
    r, c = np.nonzero(m.occupied)
    cells = shapely.STRtree(shapely.box(m.origin[0] + c * m.resolution, m.origin[1] + r * m.resolution,
                                        m.origin[0] + (c + 1) * m.resolution, m.origin[1] + (r + 1) * m.resolution))
    cs, sn = np.cos(q[:, 2])[:, None], np.sin(q[:, 2])[:, None]
    x = q[:, :1] + cs * corners[:, 0] - sn * corners[:, 1]
    y = q[:, 1:2] + sn * corners[:, 0] + cs * corners[:, 1]
    polys = shapely.polygons(np.stack([x, y], -1))
    assert len(cells.query(polys, predicate="intersects")[0]) == 0
    xmin, ymin, xmax, ymax = m.bounds
    assert x.min() >= xmin and x.max() <= xmax and y.min() >= ymin and y.max() <= ymax
    # ends
    assert np.hypot(*(q[0, :2] - problem.start[:2])) < 1e-9
    end_err = np.hypot(*(q[-1, :2] - np.array(problem.goal[:2])))
    dth = abs((q[-1, 2] - problem.goal[2] + math.pi) % (2 * math.pi) - math.pi)
    assert end_err <= problem.goal_tolerance[0] + 1e-6 and dth <= problem.goal_tolerance[1] + 1e-6
    # kinematics between consecutive samples
    d = np.diff(q[:, :2], axis=0)
    dist = np.hypot(d[:, 0], d[:, 1])
    turn = np.abs((np.diff(q[:, 2]) + math.pi) % (2 * math.pi) - math.pi)
    model = problem.robot.model
    if model != "omni":
        heading = np.column_stack([np.cos(q[:-1, 2]), np.sin(q[:-1, 2])])
        sideways = np.abs(heading[:, 0] * d[:, 1] - heading[:, 1] * d[:, 0])
        r_min = problem.robot.params.get("turning_radius", 1.0)
        assert np.all(sideways <= 0.5 * step * step / r_min + 1e-9)  # the chord of an arc, never a slide
    if model in ("dubins", "reeds-shepp"):
        r_min = problem.robot.params["turning_radius"]
        moving = dist > 1e-9
        # a chord of length c on an arc of radius r turns by 2 asin(c / 2r) <= c / r (1 + c^2 / (24 r^2)) + slack
        assert np.all(turn[moving] <= 2 * np.arcsin(np.minimum(1, dist[moving] / (2 * r_min))) + 1e-9)
        assert np.all(turn[~moving] < 1e-9)  # a car never turns in place
    if model == "dubins":
        fwd = heading[:, 0] * d[:, 0] + heading[:, 1] * d[:, 1]
        assert np.all(fwd >= -1e-9)  # never backwards
    if model == "diff-drive":
        assert np.all((turn < 1e-9) | (dist < 1e-9))  # straights or spins, never both at once


def lot():
    return maps.load(LOT)


def test_every_model_in_the_shipped_parking_lot():
    m = lot()
    fp, corners = Footprint.box(1.0, 0.6, rear=0.3), box_corners(1.0, 0.6, 0.3)
    for model, params in [("reeds-shepp", {"turning_radius": 1.0}), ("dubins", {"turning_radius": 1.0}),
                          ("diff-drive", {"v_max": 0.5, "omega_max": 1.0}), ("omni", {})]:
        # nose first into the free bay: a forward-only car can do it too
        p = Problem(m, Robot(model, params, fp), (1.8, 8.0, 0.0), (15.85, 2.5, -math.pi / 2), time_limit=2.0, seed=3)
        check_plan(m, corners, solve(p), p)


def test_the_shortcut_is_never_costlier_joins_only_free_paths_and_is_a_fixed_point():
    from wheelplan.maps.collision import CollisionWorld
    from wheelplan.planner.grid_route import reference_path
    from wheelplan.planner.shortcut import shortcut
    from wheelplan.steering import ReedsShepp

    m = lot()
    fp = Footprint.box(1.0, 0.6, rear=0.3)
    sf = ReedsShepp(1.0)
    corners = reference_path(m, (1.8, 8.0), (15.85, 2.5), 0.7)
    # a jagged route: poses about every metre along the grid route's straights, each heading along its own
    xy = np.concatenate([np.linspace(a, b, max(2, int(np.hypot(*(b - a))) + 1))[:-1]
                         for a, b in zip(corners, corners[1:])] + [corners[-1:]])
    heading = np.arctan2(np.diff(xy[:, 1]), np.diff(xy[:, 0]))
    states = [(float(x), float(y), float(t)) for (x, y), t in zip(xy, np.append(heading, -math.pi / 2))]
    legs = [sf.path(a, b) for a, b in zip(states, states[1:])]
    out, out_legs, checks = shortcut(states, legs, sf, CollisionWorld(m, fp))
    assert out[0] == states[0] and out[-1] == states[-1]
    cost = sum(p.cost for p in out_legs)
    assert cost <= sum(p.cost for p in legs) + 1e-9
    fresh = CollisionWorld(m, fp)  # no memory of what the shortcut's world passed
    joins = [p for p in out_legs if not any(p is q for q in legs)]
    assert joins and checks >= len(joins)
    assert all(fresh.first_collision(p) is None for p in joins)
    for a, b in zip(out_legs, out_legs[1:]):  # the legs chain
        assert np.allclose(a.end, b.start, atol=1e-9)
    # the pass over the waypoints alone is a fixed point: one pass is all it takes
    from wheelplan.maps.refusal import SampledRefusal
    from wheelplan.planner.shortcut import _farthest_joins

    world = CollisionWorld(m, fp)
    once, once_legs, _ = _farthest_joins(states, legs, sf, world, SampledRefusal(sf, world), math.inf)
    assert len(once) < len(states)
    assert _farthest_joins(once, once_legs, sf, world, SampledRefusal(sf, world), math.inf)[0] == once
    # and the whole shortcut, refined along the legs, does at least as well as that pass
    assert cost <= sum(p.cost for p in once_legs) + 1e-9
    again, again_legs, _ = shortcut(out, out_legs, sf, CollisionWorld(m, fp))
    assert sum(p.cost for p in again_legs) <= cost + 1e-9
    # past its deadline it hands the path back as it is, without the pass's O(n^2) distances (on a maze's
    # 775-pose lattice plan they took 0.25 s past a 0.5 s limit)
    looked = []
    sf.distance_many = lambda a, b: looked.append(len(b)) or ReedsShepp.distance_many(sf, a, b)
    late, late_legs, late_checks = shortcut(states, legs, sf, CollisionWorld(m, fp), deadline=0.0)
    assert (late, late_legs, late_checks, looked) == (states, legs, 0, [])


def test_no_collection_inside_a_plan_and_its_figures_are_its_path_s(monkeypatch):
    """A full garbage collection walks every object the process holds (60 - 100 ms with a large map's world): none
    runs inside a plan, the caller's setting is back after it; and the answer's figures are those of the path it
    returns, whether the polish changed the path (the anytime lattice's via poses) or not (RRTConnect's shortcut
    within its limit)."""
    import gc

    from wheelplan.maps.collision import CollisionWorld
    from wheelplan.planner import pipeline
    from wheelplan.planner.metrics import clearance_profile, path_metrics

    collecting = []
    real = pipeline.search_of

    def search_of(name):
        def search(problem, ctx):
            collecting.append(gc.isenabled())
            return real(name)(problem, ctx)
        return search

    monkeypatch.setattr(pipeline, "search_of", search_of)
    m = lot()
    robot = Robot("reeds-shepp", {"turning_radius": 1.0}, Footprint.box(1.0, 0.6, rear=0.3))
    world = CollisionWorld(m, robot.footprint)
    start, goal = (1.8, 8.0, 0.0), (15.85, 2.5, -math.pi / 2)
    assert gc.isenabled()
    for planner, limit in (("lattice", 1.0), ("rrtconnect", 2.0)):
        r = pipeline.plan(Problem(m, robot, start, goal, planner=planner, time_limit=limit, seed=3), world)
        assert r.status == "exact", r.reason
        assert collecting[-1] is False and gc.isenabled()
        np.testing.assert_array_equal(r.clearance, clearance_profile(r.path, world))
        assert r.metrics == path_metrics(r.path, world, r.clearance)
    gc.disable()
    try:
        pipeline.plan(Problem(m, robot, start, goal, planner="lattice", heuristic_weight=2.0, time_limit=1.0), world)
        assert not gc.isenabled()  # a caller who turned it off has it off
    finally:
        gc.enable()


def test_the_collector_is_held_while_any_plan_runs_and_back_after_the_last():
    import gc
    import threading

    from wheelplan.planner.collector import collector_held

    first_in, second_in, first_out = threading.Event(), threading.Event(), threading.Event()
    seen = {}

    def first():
        with collector_held():
            first_in.set()
            second_in.wait(10)
        seen["after first"] = gc.isenabled()  # the second still holds it
        first_out.set()

    t = threading.Thread(target=first)
    t.start()
    first_in.wait(10)
    with collector_held():
        second_in.set()
        first_out.wait(10)
        seen["inside second"] = gc.isenabled()
    t.join(10)
    assert seen == {"after first": False, "inside second": False} and gc.isenabled()


def test_plans_that_overlap_without_a_break_still_collect(monkeypatch):
    import gc

    from wheelplan.planner import collector

    monkeypatch.setattr(collector, "HOLD_MAX", 0.0)
    full = []
    callback = lambda phase, info: full.append(info["generation"]) if phase == "start" else None  # noqa: E731
    gc.callbacks.append(callback)
    try:
        with collector.collector_held():
            with collector.collector_held():
                pass
            assert full == [2] and not gc.isenabled()  # the inner plan's end collected; the outer still holds it
    finally:
        gc.callbacks.remove(callback)
    assert gc.isenabled()


def test_via_poses_bring_a_detour_to_the_free_space_optimum():
    """In free space the optimum is the steering function's own path: a detour through two far-off poses comes
    back to its cost (the closed forms of Reeds and Shepp's and Balkcom and Mason's, not the sampler's)."""
    from wheelplan.maps.collision import CollisionWorld
    from wheelplan.planner.via_poses import via_poses
    from wheelplan.steering import DiffDrive, ReedsShepp

    world = CollisionWorld(maps.Map.from_grid(np.zeros((150, 200), dtype=bool), 0.1), Footprint.box(0.6, 0.4))
    states = [(3.0, 3.0, 0.0), (9.0, 11.0, 2.0), (13.0, 4.0, -1.0), (17.0, 5.0, 0.5)]
    for sf in (ReedsShepp(1.0), DiffDrive(0.5, 1.0)):
        legs = [sf.path(a, b) for a, b in zip(states, states[1:])]
        # a tenth of a plan's rounds: what is asserted holds for any number of them
        out, out_legs = via_poses(states, legs, sf, world, np.random.default_rng(1), stall=1000)
        assert out[0] == states[0] and out[-1] == states[-1]
        assert sum(p.cost for p in out_legs) == pytest.approx(sf.distance(states[0], states[-1]), rel=1e-6)
        # the same seed, the same path
        again, _ = via_poses(states, legs, sf, world, np.random.default_rng(1), stall=1000)
        assert again == out


def test_via_poses_sample_nothing_along_a_path_that_is_already_its_ends_optimum():
    """Each piece of an optimal path is the optimum between its ends, and no two legs through a third pose cost
    less than that: the rounds there sample no pose, and the path comes back as it was given."""
    from wheelplan.maps.collision import CollisionWorld
    from wheelplan.planner.via_poses import via_poses
    from wheelplan.steering import DiffDrive, ReedsShepp

    world = CollisionWorld(maps.Map.from_grid(np.zeros((150, 200), dtype=bool), 0.1), Footprint.box(0.6, 0.4))
    for sf in (ReedsShepp(1.0), DiffDrive(0.5, 1.0)):
        whole = sf.path((3.0, 3.0, 0.0), (15.0, 11.0, 2.5))
        q = whole.sample(0.5)
        states = [tuple(float(v) for v in p) for p in q]
        legs = [sf.path(a, b) for a, b in zip(states, states[1:])]
        assert sum(p.cost for p in legs) == pytest.approx(whole.cost, rel=1e-9)
        looked = []
        cls = type(sf)
        sf.distance_many = lambda a, b: looked.append(len(b)) or cls.distance_many(sf, a, b)
        out, out_legs = via_poses(states, legs, sf, world, np.random.default_rng(3), stall=1000)
        assert (out, out_legs, looked) == (states, legs, [])


def test_via_poses_bend_the_obstacle_free_optimum_round_an_obstacle_on_it():
    """Backing straight is the diff drive's optimum here, but a block lies across that line, nearer its lower
    edge. Given the way round above the block, driven forward, the via poses come to the cheapest path
    through one pose, found by brute force over a grid of poses: it backs and passes below the block,
    more than a metre from every pose of the given path."""
    from wheelplan.maps.collision import CollisionWorld
    from wheelplan.planner.via_poses import via_poses
    from wheelplan.steering import DiffDrive

    occ = np.zeros((100, 200), dtype=bool)
    occ[48:56, 95:105] = True  # x 9.5 - 10.5 m, y 4.8 - 5.6 m: the line y = 5 m passes through its lower part
    world = CollisionWorld(maps.Map.from_grid(occ, 0.1), Footprint.box(0.6, 0.4))
    sf = DiffDrive(0.5, 1.0)
    start, goal = (17.0, 5.0, 0.0), (3.0, 5.0, 0.0)
    assert not world.path_free(sf.path(start, goal))
    states = [start, (10.0, 7.0, math.pi), goal]
    legs = [sf.path(a, b) for a, b in zip(states, states[1:])]
    assert all(world.path_free(p) for p in legs)
    # the reference: every pose on a 5 cm x 2 cm x 0.02 rad grid about the block, the cheapest two legs
    # through one of them that the exact check passes
    X, Y, T = np.meshgrid(np.arange(7.0, 13.0, 0.05), np.arange(3.0, 7.5, 0.02), np.arange(-0.4, 0.41, 0.02),
                          indexing="ij")
    grid = np.stack([X.ravel(), Y.ravel(), T.ravel()], axis=1)
    through = sf.distance_many(np.asarray(start), grid) + sf.distance_many(grid, np.asarray(goal))
    best = next(through[k] for k in np.argsort(through)
                if world.path_free(sf.path(start, tuple(grid[k]))) and world.path_free(sf.path(tuple(grid[k]), goal)))
    assert best < 0.81 * sum(p.cost for p in legs)
    for seed in range(3):
        out, out_legs = via_poses(states, legs, sf, world, np.random.default_rng(seed), stall=1000)
        assert out[0] == start and out[-1] == goal
        assert all(world.path_free(p) for p in out_legs)
        assert sum(p.cost for p in out_legs) <= best * (1 + 1e-3)


def test_via_poses_among_obstacles_are_never_costlier_and_collide_nowhere():
    from wheelplan.maps.collision import CollisionWorld
    from wheelplan.planner.grid_route import reference_path
    from wheelplan.planner.shortcut import shortcut
    from wheelplan.planner.via_poses import via_poses
    from wheelplan.steering import DiffDrive, ReedsShepp
    from wheelplan.steering.path import concatenate

    m = lot()
    fp, corners = Footprint.box(1.0, 0.6, rear=0.3), box_corners(1.0, 0.6, 0.3)
    start, goal = (1.8, 8.0, 0.0), (15.85, 2.5, -math.pi / 2)
    xy = reference_path(m, start, goal, 0.7)  # the grid route's corners, each heading along the next straight
    heading = np.arctan2(np.diff(xy[:, 1]), np.diff(xy[:, 0]))
    states = [start] + [(float(x), float(y), float(t)) for (x, y), t in zip(xy[1:-1], heading[1:])] + [goal]
    for model, sf in (("reeds-shepp", ReedsShepp(1.0)), ("diff-drive", DiffDrive(0.5, 1.0))):
        world = CollisionWorld(m, fp)
        legs = [sf.path(a, b) for a, b in zip(states, states[1:])]
        assert all(world.path_free(p) for p in legs)
        out, out_legs = via_poses(states, legs, sf, world, np.random.default_rng(2), stall=1000)
        assert out[0] == states[0] and out[-1] == states[-1]
        cost = sum(p.cost for p in out_legs)
        assert cost < 0.98 * sum(p.cost for p in legs)  # the grid route's corners turned about closer
        for a, b in zip(out_legs, out_legs[1:]):
            assert np.allclose(a.end, b.start, atol=1e-9)
        problem = Problem(m, Robot(model, {"turning_radius": 1.0} if model == "reeds-shepp" else
                                   {"v_max": 0.5, "omega_max": 1.0}, fp), start, goal)
        check_poses(m, corners, concatenate(out_legs).sample(0.02), problem, 0.02)
        # after the shortcut, never costlier than it
        cut, cut_legs, _ = shortcut(states, legs, sf, world)
        _, again = via_poses(cut, cut_legs, sf, world, np.random.default_rng(2), stall=1000)
        assert sum(p.cost for p in again) <= sum(p.cost for p in cut_legs)
        # past its deadline it hands the path back as it is, and computes no distance
        looked = []
        cls = type(sf)
        sf.distance_many = lambda a, b: looked.append(len(b)) or cls.distance_many(sf, a, b)
        late, late_legs = via_poses(states, legs, sf, world, np.random.default_rng(2), deadline=0.0)
        assert (late, late_legs, looked) == (states, legs, [])


@needs_shared
@pytest.mark.parametrize("mapfile,start,goal", [
    ("ros/depot.yaml", (2.0, 2.0, 0.0), (28.0, 13.0, 1.57)),
    ("ros/tb3_sandbox.yaml", (-1.5, -0.5, 0.0), (1.5, 0.5, 1.57)),
])
@pytest.mark.parametrize("model,params", [
    ("reeds-shepp", {"turning_radius": 0.5}), ("dubins", {"turning_radius": 0.4}),
    ("diff-drive", {"v_max": 0.4, "omega_max": 1.2}), ("omni", {"wheels": "three-omniwheel", "half_length": 0.2}),
])
def test_every_model_on_real_maps(mapfile, start, goal, model, params):
    m = maps.load(os.path.join(SHARED, mapfile))
    fp, corners = Footprint.box(0.4, 0.3), box_corners(0.4, 0.3, 0.2)
    p = Problem(m, Robot(model, params, fp), start, goal, time_limit=3.0, seed=1)
    check_plan(m, corners, solve(p), p)


@pytest.mark.parametrize("name", ["RRTConnect", "rrt", "RRTSTAR", "informedrrtstar", "BITstar", "AORRTC",
                                  "PRMstar", "FMT", "BFMT", "KPIECE1"])
def test_every_planner_gives_a_checked_result(name):
    m = lot()
    p = Problem(m, Robot("reeds-shepp", {"turning_radius": 1.5}, Footprint.box(1.0, 0.6)), (2.0, 8.0, 0.0),
                (21.0, 6.5, 0.0), planner=name, time_limit=2.0, seed=2)
    r = solve(p)
    assert r.planner == p.planner
    # an easy problem: every planner finds a path (in well under 0.2 s of search, but for the optimizing ones, which
    # use their whole limit), and it is exact and collision-free
    check_plan(m, box_corners(1.0, 0.6, 0.5), r, p)


def test_planner_names():
    m = lot()
    robot = Robot("diff-drive")
    assert Problem(m, robot, (2, 8, 0), (5, 8, 0), planner="rrtconnect").planner == "RRTConnect"
    with pytest.raises(PlannerError, match="valid planners: RRTConnect, RRT, RRTstar"):
        Problem(m, robot, (2, 8, 0), (5, 8, 0), planner="astar-deluxe")


def test_invalid_start_and_goal():
    m = lot()
    robot = Robot("reeds-shepp", {"turning_radius": 1.0}, Footprint.box(1.0, 0.6))
    r = solve(Problem(m, robot, (12.0, 8.0, 0.0), (5.0, 8.0, 0.0)))  # on the island
    assert r.status == "invalid_start" and "start" in r.reason
    r = solve(Problem(m, robot, (5.0, 8.0, 0.0), (30.0, 8.0, 0.0)))  # off the map
    assert r.status == "goal_outside_map" and "outside" in r.reason


@pytest.mark.parametrize("planner", ["RRTConnect", "lattice"])
def test_walled_in_goal_is_not_exact(planner):
    occ = np.zeros((100, 100), dtype=bool)
    occ[40:60, 40] = occ[40:60, 59] = occ[40, 40:60] = occ[59, 40:60] = True  # a closed pen
    m = maps.Map.from_grid(occ, 0.1)
    p = Problem(m, Robot("diff-drive", {}, Footprint.circle(0.2)), (1.0, 1.0, 0.0), (5.0, 5.0, 0.0), time_limit=1.0,
                planner=planner)
    r = solve(p)
    if planner == "lattice":  # the grid bound proves it at once
        assert r.status == "no_valid_path" and "cannot be reached" in r.reason and r.stats.planning_time < 1.0
        return
    assert r.status in ("timeout", "approximate") and r.reason
    if r.status == "approximate":
        assert r.path is not None and np.hypot(r.path.end[0] - 5.0, r.path.end[1] - 5.0) > 0.5


def test_same_seed_same_path():
    m = lot()
    robot = Robot("reeds-shepp", {"turning_radius": 1.5}, Footprint.box(1.0, 0.6))
    paths = [solve(Problem(m, robot, (2.0, 8.0, 0.0), (21.0, 6.5, 0.0), seed=s, time_limit=1.0, planner="RRTConnect")).path
             for s in (7, 7, 8)]
    a, b, c = (p.sample(0.1) for p in paths)
    assert np.array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_worker_crash_and_hang_are_survived():
    m = lot()
    p = Problem(m, Robot("diff-drive", {}, Footprint.circle(0.3)), (2.0, 8.0, 0.0), (21.0, 6.5, 0.0), time_limit=0.5)
    r = solve(p, _fault="segfault")
    assert r.status == "crashed" and "SIGSEGV" in r.reason
    r = solve(p, _fault="hang")
    assert r.status == "timeout" and "stopped" in r.reason
    assert solve(p).status == "exact"  # and the caller plans on


def _zygote_job(problem, sent: float | None = None):
    """(the pid that answered, the Result) for one job sent by the zygote's socket protocol (``sent``: the
    time.perf_counter() second its plan's time counts from; now by default)."""
    import pickle
    import socket
    import struct

    from wheelplan.planner import pool_client

    z = pool_client._ready_zygote()
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as conn:
        conn.connect(z["path"])
        job = pickle.dumps((problem, None, time.perf_counter() if sent is None else sent))
        conn.sendall(struct.pack("<Q", len(job)) + job)
        data = b""
        while True:
            b = conn.recv(1 << 16)
            if not b:
                break
            data += b
    pid, data = struct.unpack("<Q", data[:8])[0], data[8:]
    while data[:1] in (pool_client.NEW_PID, pool_client.BUILT):  # the world built; an OMPL plan's own fork
        if data[:1] == pool_client.BUILT:
            data = data[1:]
        else:
            pid, data = struct.unpack("<Q", data[1:9])[0], data[9:]
    return pid, pickle.loads(data)


def test_lattice_jobs_go_to_a_warm_worker_and_plan_as_in_process():
    from wheelplan.planner.pipeline import plan

    m = lot()
    robot = Robot("reeds-shepp", {"turning_radius": 1.5}, Footprint.box(1.0, 0.6))
    # a limit the anytime plan's via poses end well within (about 3 s here): the worker's plan is the same plan
    probs = [Problem(m, robot, (2.0, 8.0, 0.0), goal, planner="lattice", time_limit=30.0, headings=8,
                     heuristic_weight=w) for goal, w in (((21.0, 6.5, 0.0), 1.0), ((15.0, 2.0, 1.5), 1.1),
                                                         ((21.0, 6.5, 0.0), 1.1))]
    answers = [_zygote_job(p) for p in probs]
    # one warm process plans them one after another (a fork per job would answer with a new pid each)
    assert len({pid for pid, _ in answers}) == 1
    for p, (_, r) in zip(probs, answers):
        own = plan(p)
        assert r.status == own.status == "exact" and np.array_equal(r.path.sample(0.05), own.path.sample(0.05))
    # OMPL's planners still get a process each (its seed takes effect only before its first random number)
    rrt = [_zygote_job(Problem(m, robot, (2.0, 8.0, 0.0), (21.0, 6.5, 0.0), seed=3, time_limit=2.0, planner="RRTConnect"))[0]
           for _ in range(2)]
    assert rrt[0] != rrt[1] and answers[0][0] not in rrt


def test_a_job_s_time_counts_from_its_sending_not_from_its_worker_s_start():
    """The hand-over of a large map to a worker is the plan's time: a job sent (by its client's clock) longer
    ago than its limit has none left when the worker starts it."""
    m = lot()
    robot = Robot("reeds-shepp", {"turning_radius": 1.5}, Footprint.box(1.0, 0.6))
    p = Problem(m, robot, (2.0, 8.0, 0.0), (21.0, 6.5, 0.0), planner="lattice", time_limit=1.0, headings=8,
                heuristic_weight=1.5)
    _, late = _zygote_job(p, sent=time.perf_counter() - 3.0)
    assert late.status == "timeout" and late.path is None and late.stats.planning_time >= 3.0
    _, now = _zygote_job(p)
    assert now.status == "exact" and now.stats.expansions > 0


def test_a_warm_worker_s_crash_and_hang_are_survived_and_jobs_at_once_all_planned():
    from concurrent.futures import ThreadPoolExecutor

    from wheelplan.planner.pool_server import MAX_WORKERS

    m = lot()
    robot = Robot("diff-drive", {}, Footprint.circle(0.3))
    p = Problem(m, robot, (2.0, 8.0, 0.0), (21.0, 6.5, 0.0), planner="lattice", time_limit=0.5, headings=8)
    r = solve(p, _fault="segfault")
    assert r.status == "crashed" and "SIGSEGV" in r.reason
    r = solve(p, _fault="hang")
    assert r.status == "timeout" and "stopped" in r.reason
    # a fixed weight: the same plan however busy the cores (the anytime plan's via poses take about 3 s here,
    # which five plans at once on two cores could stretch to the limit)
    p = Problem(m, robot, (2.0, 8.0, 0.0), (21.0, 6.5, 0.0), planner="lattice", time_limit=10.0, headings=8,
                heuristic_weight=1.5)
    first = solve(p)
    assert first.status == "exact"
    # more jobs at once than warm workers: those that find every worker busy get a fork of their own
    with ThreadPoolExecutor(MAX_WORKERS + 3) as ex:
        results = list(ex.map(solve, [p] * (MAX_WORKERS + 3)))
    assert all(r.status == "exact" and np.array_equal(r.path.sample(0.05), first.path.sample(0.05)) for r in results)


def test_a_world_being_built_holds_up_no_other_plan_and_is_stopped_by_its_limit():
    from concurrent.futures import ThreadPoolExecutor

    m = lot()
    start, goal = (2.0, 8.0, 0.0), (21.0, 6.5, 0.0)
    hung = Problem(m, Robot("diff-drive", {}, Footprint.circle(0.28)), start, goal, planner="RRTConnect", time_limit=4.0)
    quick = Problem(m, Robot("diff-drive", {}, Footprint.circle(0.29)), start, goal, planner="RRTConnect",
                    time_limit=5.0, seed=3)
    with ThreadPoolExecutor(1) as ex:
        building = ex.submit(solve, hung, _fault="hang-world")  # a world whose building never ends
        time.sleep(0.5)  # handed to a worker by now
        quicks = [solve(quick) for _ in range(3)]  # other plans go on meanwhile, on another worker
        assert not building.done()
        r = building.result()
    assert r.status == "timeout" and "building the collision world" in r.reason  # killed on its limit
    assert all(q.status == "exact" for q in quicks)
    # the first plan built its world in its own time; the next ones found it held by the worker
    assert quicks[0].stats.planning_time >= quicks[0].stats.setup_time > 0
    assert quicks[1].stats.setup_time == quicks[2].stats.setup_time == 0
    assert np.array_equal(quicks[0].path.sample(0.05), quicks[2].path.sample(0.05))  # OMPL's seed took effect


def test_a_world_that_outlasts_its_plan_s_limit_is_built_on_for_the_next_plans():
    # a 4-million-cell map's world took 0.54 s to build: with 0.5 s limits every plan was killed while building
    # it, so none ever found it built
    m = lot()
    p = Problem(m, Robot("diff-drive", {}, Footprint.circle(0.27)), (2.0, 8.0, 0.0), (21.0, 6.5, 0.0),
                planner="lattice", time_limit=0.3)
    slow = solve(p, _fault="slow-world")  # building it takes a second more than the limit
    assert slow.status == "timeout" and "goes on building it" in slow.reason
    for _ in range(100):  # the same plan, until it finds a worker that has finished the building
        r = solve(p, _fault="slow-world")
        if r.status == "exact":
            break
        assert r.status == "timeout" and "goes on building it" in r.reason
        time.sleep(0.1)
    assert r.status == "exact" and r.stats.setup_time < 1.0  # a building here would have taken a second


def test_a_worker_keeps_a_map_and_footprint_s_collision_world(tmp_path, monkeypatch):
    from wheelplan.maps.collision import world_key
    from wheelplan.planner import pool_server
    from wheelplan.planner.pipeline import plan

    m = lot()
    robot = Robot("diff-drive", {}, Footprint.circle(0.3))
    # a fixed weight: the plan is the same whatever the machine's speed (the anytime lattice's via poses go on until
    # the limit where they keep gaining, and the limit comes sooner on a loaded machine)
    p = Problem(m, robot, (2.0, 8.0, 0.0), (21.0, 6.5, 0.0), planner="lattice", heuristic_weight=1.5, time_limit=5.0,
                seed=3)
    pool_server._worlds.clear()
    world, built = pool_server.world_for(p)
    assert world is not None and built > 0
    # the same content in another Map object is the same world; a cell or the footprint changed is another
    again = maps.Map.from_grid(m.occupied.copy(), m.resolution, m.origin)
    kept_world, looked_up = pool_server.world_for(Problem(again, robot, p.start, p.goal))
    assert kept_world is world and looked_up < built
    changed = m.occupied.copy()
    changed[0, 0] = not changed[0, 0]
    assert world_key(maps.Map.from_grid(changed, m.resolution, m.origin), robot.footprint) != world_key(m, robot.footprint)
    assert world_key(m, Footprint.circle(0.31)) != world_key(m, robot.footprint)
    # a plan given the kept world is the plan it makes for itself, with the building counted in its time
    own, kept = plan(p), plan(p, world, built)
    assert own.status == kept.status == "exact" and np.array_equal(own.path.sample(0.05), kept.path.sample(0.05))
    assert kept.stats.planning_time >= built
    # a lattice job: the worker readies the robot's primitives (generated by the first plan) and grids
    # with the world, and the plan on them is the plan made from scratch
    lat = Problem(m, robot, p.start, p.goal, planner="lattice", heuristic_weight=1.5, time_limit=10.0, headings=8)
    own = plan(lat)
    pool_server._worlds.clear()
    world, built = pool_server.world_for(lat)
    from wheelplan.planner.lattice.search import _GRIDS, h2_scale

    key = (m.resolution, h2_scale(m.resolution, robot.footprint.inscribed_radius))
    assert key in _GRIDS[world]  # made with the world
    kept = plan(lat, world, built)
    assert own.stats.expansions > 0 and own.status == kept.status == "exact" and np.array_equal(own.path.sample(0.05), kept.path.sample(0.05))
    # a robot no plan has had: its primitives are generated with the world too, so that a generating that
    # outlasts the plan's limit goes on for the next plans as the building does
    from wheelplan.planner.lattice.primitive_cache import robot_lattice

    monkeypatch.setenv("WHEELPLAN_CACHE", str(tmp_path))  # none on disk
    new = Robot("diff-drive", {"v_max": 0.4}, Footprint.circle(0.333))
    assert robot_lattice(new, m.resolution, 8, make=False) is None
    pool_server.world_for(dataclasses.replace(lat, robot=new))
    assert robot_lattice(new, m.resolution, 8, make=False) is not None
    for i in range(pool_server.WORLDS + 1):
        pool_server.world_for(Problem(m, Robot("diff-drive", {}, Footprint.circle(0.1 + 0.01 * i)), p.start, p.goal))
    assert len(pool_server._worlds) == pool_server.WORLDS
    pool_server._worlds.clear()


def test_problem_validation():
    m = lot()
    robot = Robot("diff-drive")
    for kwargs, needle in [({"time_limit": 0}, "time_limit"), ({"seed": -1}, "seed"), ({"goal_tolerance": (1,)}, "goal_tolerance"),
                           ({"start": (0, 0, math.nan)}, "start")]:
        base = dict(map=m, robot=robot, start=(2, 8, 0), goal=(5, 8, 0))
        base.update(kwargs)
        with pytest.raises(PlannerError, match=needle):
            Problem(**base)
    with pytest.raises(PlannerError, match="not turning_radius"):
        Robot("diff-drive", {"turning_radius": 1.0})
    with pytest.raises(PlannerError, match="robot model"):
        Robot("hovercraft")
    with pytest.raises(ValueError, match="v_max"):
        Robot("diff-drive", {"v_max": -1})


def test_cost_heuristics_are_lower_bounds(rng):
    """No steering path, and no chain of them through a random via pose, costs less than the heuristic; the
    lattice's compiled bound is the model's own lower_bound."""
    from wheelplan.steering import DiffDrive, Dubins, Omni, ReedsShepp
    from wheelplan.steering.compiled import steer_bound

    scratch = (np.zeros(5), np.zeros(5), np.zeros(5), np.zeros(4, dtype=np.bool_), np.zeros(4))
    for sf in (Omni.four_mecanum(0.05, 0.3, 0.2, 10.0), Omni.three_omniwheel(0.05, 0.2, 8.0), DiffDrive(0.5, 1.0),
               ReedsShepp(0.5, reverse_penalty=0.5, gear_change_penalty=1.0), ReedsShepp(0.7), Dubins(0.4)):
        bound = sf.lower_bound()
        for _ in range(300):
            a, b, v = (tuple(rng.uniform(-3, 3, 2)) + (rng.uniform(-math.pi, math.pi),) for _ in range(3))
            h = bound(a, b)
            assert h <= sf.distance(a, b) + 1e-9
            assert h <= sf.distance(a, v) + sf.distance(v, b) + 1e-9
            assert steer_bound(sf.kernel_code, sf.kernel_params(), *a, *b, *scratch) == pytest.approx(h, rel=1e-9,
                                                                                                   abs=1e-12)


WARM_CHECK = r"""
import sys
import numba
from numba.core.registry import CPUDispatcher
from wheelplan import maps
from wheelplan.maps.collision import CollisionWorld
from wheelplan.maps.footprint import Footprint
from wheelplan.planner import Problem, Robot
from wheelplan.planner.pipeline import plan
from wheelplan.planner.warm_up import warm_up

def signatures():
    out = {}
    for name, mod in list(sys.modules.items()):
        if name.startswith("wheelplan."):
            for attr, obj in vars(mod).items():
                if isinstance(obj, CPUDispatcher):
                    out[f"{name}.{attr}"] = len(obj.signatures)
    return out

warm_up()
before = signatures()
m = maps.load(sys.argv[1])
for model, params in (("reeds-shepp", {"turning_radius": 0.5}), ("dubins", {"turning_radius": 0.5}),
                      ("diff-drive", {}), ("omni", {})):
    robot = Robot(model, params, Footprint.box(0.6, 0.4))
    for planner in ("rrtconnect", "lattice", "subdivision"):  # lattice-anytime is the lattice
        r = plan(Problem(m, robot, (2.0, 8.0, 0.0), (21.0, 6.5, 0.0), planner=planner, time_limit=10.0, seed=1))
        assert r.status == "exact" and r.stats.motion_checks > 1, (model, planner, r.status, r.reason)
    # a motion into an obstacle certified: its sampled poses first, then the continuous check
    world = CollisionWorld(m, robot.footprint)
    assert world.first_collision(robot.steering.path((2.0, 8.0, 0.0), (21.0, 6.5, 0.0))) is not None, model
after = signatures()
print({k: (before.get(k, 0), v) for k, v in after.items() if v != before.get(k, 0)})
"""


def test_the_warm_up_loads_every_kernel_a_plan_calls(tmp_path):
    """A kernel first called in a plan's process loads there (about 20 ms a plan in the zygote's children)."""
    import subprocess
    import sys

    env = dict(os.environ, WHEELPLAN_CACHE=str(tmp_path))
    out = subprocess.run([sys.executable, "-c", WARM_CHECK, LOT], capture_output=True, text=True, env=env,
                         cwd=os.path.dirname(os.path.dirname(__file__)), timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "{}", f"kernels first loaded by a plan: {out.stdout.strip()}"
