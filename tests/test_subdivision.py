"""Recursive subdivision from jagged reference paths, the subdivision planner, and the path metrics."""

import math
import os

import numpy as np
import pytest

from wheelplan import maps
from wheelplan.maps.collision import CollisionWorld
from wheelplan.maps.footprint import Footprint
from wheelplan.planner import Problem, Robot, solve
from wheelplan.planner.metrics import curvature_figures, path_metrics, smoothness
from wheelplan.planner.grid_route import inflated
from wheelplan.planner.subdivision import subdivide
from wheelplan.steering import DiffDrive, Dubins, Omni, ReedsShepp
from wheelplan.steering.path import concatenate
from test_planner import LOT, SHARED, box_corners, check_plan, needs_shared


def jagged_route(m, start, goal, radius):
    """A 4-connected grid route (90-degree corners only) on the map inflated by radius, by breadth-first search
    written here; as (K, 2) cell centres, ends replaced by the exact start and goal."""
    from collections import deque

    blocked = inflated(m, radius)
    (sr, sc), (tr, tc) = m.cell_of([start[:2], (goal or start)[:2]])
    prev = {(sr, sc): None}
    todo = deque([(sr, sc)])
    while todo:
        u = todo.popleft()
        if goal is None:
            tr, tc = u  # no goal given: the farthest cell reached
        elif u == (tr, tc):
            break
        for d in ((0, 1), (1, 0), (0, -1), (-1, 0)):
            v = (u[0] + d[0], u[1] + d[1])
            if 0 <= v[0] < blocked.shape[0] and 0 <= v[1] < blocked.shape[1] and not blocked[v] and v not in prev:
                prev[v] = u
                todo.append(v)
    cells = [(tr, tc)]
    while prev[cells[-1]] is not None:
        cells.append(prev[cells[-1]])
    cells = np.array(cells[::-1], dtype=float)
    pts = np.column_stack([m.origin[0] + (cells[:, 1] + 0.5) * m.resolution, m.origin[1] + (cells[:, 0] + 0.5) * m.resolution])
    pts[0] = start[:2]
    if goal is not None:
        pts[-1] = goal[:2]
    # keep only the corners: a staircase of straight runs
    turn = np.ones(len(pts), dtype=bool)
    d = np.diff(pts, axis=0)
    turn[1:-1] = np.any(np.abs(d[1:] - d[:-1]) > 1e-9, axis=1)
    return pts[turn]


def maps_and_problems():
    out = [pytest.param(LOT, {}, (1.8, 8.0, 0.0), (15.85, 2.5, -math.pi / 2), id="lot")]
    for name, rel, opts, a, b in [("depot", "ros/depot.yaml", {}, (2.0, 2.0, 0.0), (28.0, 13.0, 1.57)),
                                  ("Denver", "movingai/Denver_1_256.map", {"cell_size": 0.1}, None, None)]:
        out.append(pytest.param(os.path.join(SHARED, rel), opts, a, b, id=name, marks=needs_shared))
    return out


@pytest.mark.parametrize("mapfile,opts,start,goal", maps_and_problems())
@pytest.mark.parametrize("model", ["reeds-shepp", "diff-drive", "omni"])
def test_subdivision_succeeds_from_a_jagged_reference(mapfile, opts, start, goal, model):
    m = maps.load(mapfile, **opts)
    fp = Footprint.box(0.6, 0.4)
    params = {"reeds-shepp": {"turning_radius": 0.5}, "diff-drive": {}, "omni": {}}[model]
    robot = Robot(model, params, fp)
    world = CollisionWorld(m, fp)
    margin = fp.circumscribed_radius + 2 * m.resolution  # the reference keeps the whole footprint and 2 cells clear
    if start is None:  # a free cell far from every obstacle, and the farthest cell its component reaches
        d = ~inflated(m, margin)
        r, c = np.argwhere(d)[len(np.argwhere(d)) // 3]
        start = (m.origin[0] + (c + 0.5) * m.resolution, m.origin[1] + (r + 0.5) * m.resolution, 0.0)
        far = jagged_route(m, start, None, margin)[-1]
        goal = (float(far[0]), float(far[1]), 0.0)
    ref = jagged_route(m, start, goal, margin)
    assert len(ref) > 4  # it has corners
    sub = subdivide(ref, robot.steering, world, start, goal)
    assert sub.ok, sub.reason
    path = concatenate([robot.steering.path(a, b) for a, b in zip(sub.states, sub.states[1:])])
    problem = Problem(m, robot, start, goal)
    from wheelplan.planner import Result

    check_plan(m, box_corners(0.6, 0.4, 0.3), Result("exact", path=path), problem)


def test_dubins_in_a_corridor_hits_the_bound():
    # a corridor 1.2 m wide with a U-turn at its end; a Dubins car with a 2 m radius cannot follow it
    occ = np.ones((60, 100), dtype=bool)
    occ[20:32, 5:90] = False
    m = maps.Map.from_grid(occ, 0.1)
    fp = Footprint.box(0.6, 0.4)
    world = CollisionWorld(m, fp)
    ref = np.array([(1.0, 2.6), (8.5, 2.6), (2.0, 2.6)])  # out along the corridor and back
    sub = subdivide(ref, Dubins(2.0), world, (1.0, 2.6, 0.0), (2.0, 2.6, math.pi), max_depth=8)
    assert not sub.ok and sub.failed_piece is not None and sub.failed_piece[0] < sub.failed_piece[1]
    assert "no collision-free steering path" in sub.reason
    assert "depth 8" in sub.reason or "pieces of" in sub.reason
    assert sub.states[0] == (1.0, 2.6, 0.0)  # what was connected before it stopped


def test_subdivision_planner_and_smoothing_on_the_lot():
    m = maps.load(LOT)
    robot = Robot("reeds-shepp", {"turning_radius": 1.0}, Footprint.box(1.0, 0.6, rear=0.3))
    start, goal = (1.8, 8.0, 0.0), (15.85, 2.5, -math.pi / 2)
    for kwargs in ({"planner": "subdivision"}, {"planner": "rrtconnect", "smooth": "subdivision"},
                   {"planner": "subdivision", "shortcut": "random"}):
        p = Problem(m, robot, start, goal, time_limit=2.0, seed=4, **kwargs)
        r = solve(p)
        check_plan(m, box_corners(1.0, 0.6, 0.3), r, p)
        assert set(r.metrics) >= {"length", "duration", "cusps", "max_curvature", "normalized_curvature", "aol",
                                  "smoothness", "min_clearance", "mean_clearance"}
        assert r.metrics["min_clearance"] > 0 and r.metrics["length"] == pytest.approx(r.length)


def test_no_reference_path_is_a_clear_failure():
    occ = np.zeros((40, 40), dtype=bool)
    occ[:, 20] = True  # a wall across the map
    m = maps.Map.from_grid(occ, 0.1)
    r = solve(Problem(m, Robot("diff-drive", {}, Footprint.circle(0.2)), (0.5, 2.0, 0.0), (3.5, 2.0, 0.0),
                      planner="subdivision", time_limit=1.0))
    assert r.status == "no_valid_path" and "no reference path" in r.reason


def test_metrics_of_a_straight_line():
    p = ReedsShepp(1.0).path((0, 0, 0), (3, 0, 0))
    f = path_metrics(p)
    assert f["length"] == 3.0 and f["cusps"] == 0 and f["max_curvature"] == 0.0
    assert f["normalized_curvature"] == 0.0 and f["aol"] == 0.0 and f["smoothness"] == pytest.approx(0.0, abs=1e-9)


def test_metrics_of_a_full_circle():
    # four quarter turns of a Dubins car of radius 2: a full circle of length 4 pi
    d = Dubins(2.0)
    q = [(0, 0, 0), (2, 2, math.pi / 2), (0, 4, math.pi), (-2, 2, -math.pi / 2), (0, 0, 0)]
    p = concatenate([d.path(a, b) for a, b in zip(q, q[1:])])
    f = curvature_figures(p)
    assert f["length"] == pytest.approx(4 * math.pi) and f["max_curvature"] == pytest.approx(0.5)
    assert f["normalized_curvature"] == pytest.approx(2 * math.pi) and f["aol"] == pytest.approx(0.5)
    # OMPL's smoothness on samples about 0.1 m apart: each triple turns by 0.1 / 2 rad over 0.2 m,
    # k = 2 (0.05) / 0.2 = 1 / r, and adds k^2 = 0.25
    pts = p.sample(0.1)[:, :2]
    assert smoothness(pts) == pytest.approx((len(pts) - 2) * 0.25, rel=0.01)


def test_smoothness_is_ompls(rng):
    """planner.metrics.smoothness against OMPL's own PathGeometric::smoothness, on random and nearly
    straight polylines in the plane."""
    from ompl import base as ob
    from ompl import geometric as og

    space = ob.RealVectorStateSpace(2)
    space.setBounds(-100.0, 100.0)
    si = ob.SpaceInformation(space)
    for n in (3, 4, 40, 300):
        for kind in ("random", "straight"):
            pts = rng.normal(size=(n, 2))
            if kind == "straight":
                pts = np.cumsum(np.abs(pts) + 1.0, axis=0) * 0.1
            path = og.PathGeometric(si)
            for x, y in pts:
                st = space.allocState()
                st[0], st[1] = float(x), float(y)
                path.append(st)
            assert smoothness(pts) == pytest.approx(path.smoothness(), rel=1e-9, abs=1e-12)


def test_metrics_of_an_s_curve_with_a_cusp():
    # forward along a left quarter circle (r = 1), then back along it to the start: one cusp
    rs = ReedsShepp(1.0)
    a = rs.path((0, 0, 0), (1, 1, math.pi / 2))
    b = rs.path((1, 1, math.pi / 2), (0, 0, 0))
    p = concatenate([a, b])
    f = curvature_figures(p)
    assert [s.direction for s in p.segments] == [1, -1]
    assert f["cusps"] == 1 and f["length"] == pytest.approx(math.pi) and f["max_curvature"] == pytest.approx(1.0)
    assert f["normalized_curvature"] == pytest.approx(math.pi) and f["aol"] == pytest.approx(1.0)


def test_metrics_with_spins_and_twists():
    dd = DiffDrive(1.0, 1.0).path((0, 0, 0), (1.924, 0.383, -7 * math.pi / 8))  # FRB
    f = curvature_figures(dd)
    assert f["max_curvature"] == math.inf and f["normalized_curvature"] == 0.0
    assert f["aol"] == pytest.approx((7 * math.pi / 8) / dd.length, rel=1e-3) and f["cusps"] == 1
    tw = Omni.four_mecanum(0.05, 0.3, 0.2, 10).path((0, 0, 0), (1, 0, 1.0))
    vx, vy, w = tw.segments[0].twist
    assert curvature_figures(tw)["max_curvature"] == pytest.approx(abs(w) / math.hypot(vx, vy))


@needs_shared
def test_a_car_wedged_in_at_the_start_is_led_out_along_its_heading():
    # Denver_1_256 at 0.1 m: the start faces across the grid route with 6 cm to spare; subdividing the
    # route from the start stops, the route from the end of a straight drive along the heading does not
    m = maps.load(os.path.join(SHARED, "movingai", "Denver_1_256.map"), cell_size=0.1)
    fp = Footprint.box(0.6, 0.4)
    p = Problem(m, Robot("reeds-shepp", {"turning_radius": 0.5}, fp), (5.1176499833627735, 1.0841741204522777, -2.020409997523626),
                (17.020181928756024, 4.432072868416083, 2.5923338359884163), planner="subdivision", time_limit=2.0, seed=12)
    assert CollisionWorld(m, fp).clearance(p.start) < 0.06
    r = solve(p)
    check_plan(m, box_corners(0.6, 0.4, 0.3), r, p)


@needs_shared
def test_where_no_grid_route_subdivides_the_lattice_path_is_the_reference():
    # depot: the goal has 3 cm to spare, no route keeps the circumscribed radius, the inscribed one
    # does not subdivide; the lattice plan's path does, at about the lattice's cost
    m = maps.load(os.path.join(SHARED, "ros", "depot.yaml"))
    fp = Footprint.box(0.6, 0.4)
    start = (20.228382639411816, 9.67068181424772, 0.09162801734100512)
    goal = (13.201987949944389, 13.064862381345703, -3.063242099727239)
    for model, params in (("reeds-shepp", {"turning_radius": 0.5}), ("diff-drive", {"v_max": 0.5, "omega_max": 1.0})):
        robot = Robot(model, params, fp)
        p = Problem(m, robot, start, goal, planner="subdivision", time_limit=2.0, seed=15)
        r = solve(p)
        check_plan(m, box_corners(0.6, 0.4, 0.3), r, p)
        lat = solve(Problem(m, robot, start, goal, planner="lattice", time_limit=5.0))
        assert r.cost <= 1.15 * lat.cost, (r.cost, lat.cost)
