"""The state-lattice planner: primitives, imports and exports, swept cells, heuristics, optimality, limits."""

import dataclasses
import heapq
import json
import math
import os
import tracemalloc

import numpy as np
import pytest
import shapely

from wheelplan import maps
from wheelplan.maps.collision import CollisionWorld
from wheelplan.maps.footprint import Footprint
from wheelplan.planner import PlannerError, Problem, Robot, solve
from wheelplan.planner.lattice import primitive_cache
from wheelplan.planner.lattice import search as LS
from wheelplan.planner.lattice.formats import load_primitives, read_nav2, read_sbpl, write_nav2
from wheelplan.planner.lattice.primitives import PRUNE_CELLS, PRUNE_COST, cached_primitives, generate, lattice_headings
from wheelplan.planner.lattice.swept import swept_cells
from wheelplan.planner.context import Context
from wheelplan.planner.outcome import NAV2_CODE, Outcome
from wheelplan.planner.pipeline import plan
from wheelplan.planner.termination import Termination
from wheelplan.planner.problem import Stats
from test_planner import box_corners, check_plan, check_poses, lot

ROOT = os.path.join(os.path.dirname(__file__), "..")
PRIMS = os.path.join(ROOT, "..", "shared", "data", "primitives")
SHARED_MAPS = os.path.join(ROOT, "..", "shared", "data", "maps")
needs_prims = pytest.mark.skipif(not os.path.isdir(PRIMS), reason="../shared/data is not in this clone (developers' workspace only)")
needs_maps = pytest.mark.skipif(not os.path.isdir(SHARED_MAPS), reason="../shared/data is not in this clone (developers' workspace only)")

ROBOTS = {
    "reeds-shepp": Robot("reeds-shepp", {"turning_radius": 0.5}, Footprint.box(0.6, 0.4)),
    "dubins": Robot("dubins", {"turning_radius": 0.5}, Footprint.box(0.6, 0.4)),
    "diff-drive": Robot("diff-drive", {"v_max": 0.5, "omega_max": 1.0}, Footprint.box(0.6, 0.4)),
    "omni": Robot("omni", {}, Footprint.box(0.6, 0.4)),
}


def wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("WHEELPLAN_CACHE", str(tmp_path / "cache"))


# ---- primitives -----------------------------------------------------------------------------------

def test_sixteen_headings_are_nav2s_and_straights_end_on_cell_centres():
    h = lattice_headings(16)
    vectors = [(1, 0), (2, 1), (1, 1), (1, 2)]
    for k in range(16):
        a, b = vectors[k % 4]
        for _ in range(k // 4):
            a, b = -b, a
        assert abs(wrap(h[k] - math.atan2(b, a))) < 1e-12
    assert np.allclose(lattice_headings(8), np.arange(8) * math.pi / 4)
    with pytest.raises(PlannerError, match="multiple of 4"):
        lattice_headings(6)


@pytest.mark.parametrize("model", list(ROBOTS))
def test_generated_primitives_are_exact_steering_paths_between_lattice_states(model):
    robot = ROBOTS[model]
    res = 0.05
    ps = generate(robot, res)
    sf = robot.steering
    assert len({(p.start, p.end, p.cells) for p in ps.primitives}) == len(ps.primitives)
    for k in range(16):
        assert ps.from_heading(k), f"no primitive from heading {k}"
    for p in ps.primitives:
        a = (0.0, 0.0, wrap(ps.headings[p.start]))
        b = (p.cells[0] * res, p.cells[1] * res, wrap(ps.headings[p.end]))
        assert np.allclose(p.path.start, a, atol=1e-12)
        q = p.path.sample(0.01)
        assert np.hypot(*(q[-1, :2] - b[:2])) < 1e-9 and abs(wrap(q[-1, 2] - b[2])) < 1e-9
        assert abs(p.cost - sf.distance(a, b)) < 1e-9  # the steering function's own optimum
        problem = Problem(maps.Map.from_grid(np.zeros((2, 2), bool), 10.0), robot, a, b, goal_tolerance=(1e-6, 1e-6))
        if p.path.segments:
            kinematics_only(q, problem)
        assert p.direction in (-1, 0, 1)  # one gear (or in place)
    moves = {(p.start, p.end) for p in ps.primitives}
    if model in ("dubins", "reeds-shepp"):
        assert all(p.direction != 0 for p in ps.primitives)
        assert (0, 1) in moves and (0, 15) in moves
        assert any(p.direction == -1 for p in ps.primitives) == (model == "reeds-shepp")
    if model == "diff-drive":
        assert any(p.direction == 0 and p.cells == (0, 0) for p in ps.primitives)  # spins in place
    if model == "omni":
        assert any(p.start == p.end == 0 and p.cells[0] == 0 and p.cells[1] != 0 for p in ps.primitives)  # sideways


def kinematics_only(q, problem):
    """check_poses without the map: the motion the model can make."""
    m = maps.Map.from_grid(np.zeros((4, 4), bool), 10.0, origin=(-20.0, -20.0))
    check_poses(m, np.zeros((3, 2)), q, problem, 0.01)


@pytest.mark.parametrize("model", ["reeds-shepp", "diff-drive"])
def test_pruned_sets_hold_nothing_another_primitive_or_a_pair_nearly_reproduces(model):
    ps = generate(ROBOTS[model], 0.05)
    prims = ps.primitives
    for p in prims:
        for q in prims:
            if q is p or q.start != p.start or q.end != p.end:
                continue
            near = math.dist(q.cells, p.cells) <= PRUNE_CELLS
            assert not (near and q.cost <= PRUNE_COST * p.cost), (p, q)
        for q in prims:
            if q is p or q.start != p.start:
                continue
            for r in prims:
                if r is p or r.start != q.end or r.end != p.end or not (q.direction == r.direction == p.direction):
                    continue
                end = (q.cells[0] + r.cells[0], q.cells[1] + r.cells[1])
                assert not (math.dist(end, p.cells) <= PRUNE_CELLS and q.cost + r.cost <= PRUNE_COST * p.cost)


def test_generated_sets_are_cached_on_disk_by_their_parameters(tmp_path):
    robot = ROBOTS["reeds-shepp"]
    a = cached_primitives(robot, 0.05)
    files = list((tmp_path / "cache" / "primitives").iterdir())
    assert len(files) == 1
    b = cached_primitives(robot, 0.05)
    assert b.source == "cache" and [(p.start, p.end, p.cells) for p in a.primitives] == \
        [(p.start, p.end, p.cells) for p in b.primitives]
    assert all(abs(p.cost - q.cost) < 1e-12 for p, q in zip(a.primitives, b.primitives))
    cached_primitives(Robot("reeds-shepp", {"turning_radius": 0.6}), 0.05)
    assert len(list((tmp_path / "cache" / "primitives").iterdir())) == 2


def test_a_readied_lattice_is_kept_and_loads_to_the_same_arrays_and_paths(tmp_path, monkeypatch):
    m = small_world()
    problem = Problem(m, SMALL, SMALL_START, SMALL_GOAL, planner="lattice", headings=8)
    monkeypatch.setattr(primitive_cache, "_MEMO", type(primitive_cache._MEMO)())
    fresh = primitive_cache.build_lattice(primitive_cache.problem_primitives(problem), SMALL.footprint)
    first = primitive_cache.problem_lattice(problem)
    assert primitive_cache.problem_lattice(problem) is first  # kept in the process
    assert len(list((tmp_path / "cache" / "lattice").iterdir())) == 1
    monkeypatch.setattr(primitive_cache, "_MEMO", type(primitive_cache._MEMO)())
    loaded = primitive_cache.problem_lattice(problem)  # from the disk, without its Primitive objects
    assert loaded.primitives is None
    for name in ("hptr", "pstart", "pdx", "pdy", "pend", "pcost", "pturn", "pdir", "pbox", "sptr", "scells", "dptr",
                 "dcells", "drad"):
        assert np.array_equal(getattr(loaded, name), getattr(fresh, name)), name
    for p in range(len(fresh.pcost)):
        a, b = fresh.primitive(p), loaded.primitive(p)
        assert (a.start, a.end, a.cells) == (b.start, b.end, b.cells)
        assert np.allclose(a.path.sample(0.01), b.path.sample(0.01), atol=1e-12)
    # another footprint is another lattice
    other = Problem(m, Robot("reeds-shepp", {"turning_radius": 0.3}, Footprint.box(0.3, 0.3)), SMALL_START,
                    SMALL_GOAL, planner="lattice", headings=8)
    assert primitive_cache.problem_lattice(other) is not loaded
    assert len(list((tmp_path / "cache" / "lattice").iterdir())) == 2


# ---- imports and exports ----------------------------------------------------------------------------

def passes_through(path, poses, tol):
    q = path.sample(0.002)
    for x, y, th in poses:
        d = np.hypot(q[:, 0] - x, q[:, 1] - y) + 0.1 * np.abs(wrap(q[:, 2] - th))
        assert d.min() < tol, (x, y, th)


@needs_prims
@pytest.mark.parametrize("name,model", [("0.5m_ackermann", "reeds-shepp"), ("0.5m_ackermann", "dubins"),
                                        ("0.5m_diff", "diff-drive"), ("0.5m_omni", "omni")])
def test_nav2_files_import_with_their_own_endpoints(name, model):
    path = os.path.join(PRIMS, "nav2", name, "output.json")
    doc = json.load(open(path))
    ps = read_nav2(path, ROBOTS[model])
    res = doc["lattice_metadata"]["grid_resolution"]
    rs = model == "reeds-shepp"  # each forward move is followed by its reversal
    assert len(ps.primitives) == len(doc["primitives"]) * (2 if rs else 1)
    for p, row in zip(ps.primitives[::2] if rs else ps.primitives, doc["primitives"]):
        assert (p.start, p.end) == (row["start_angle_index"], row["end_angle_index"])
        end = row["poses"][-1]
        q = p.path.sample(0.01)
        assert abs(q[-1, 0] - end[0]) < 1e-4 and abs(q[-1, 1] - end[1]) < 1e-4
        assert abs(wrap(q[-1, 2] - end[2])) < 1e-4
        assert np.hypot(q[-1, 0] - p.cells[0] * res, q[-1, 1] - p.cells[1] * res) < 1e-9  # exactly on the lattice
        passes_through(p.path, row["poses"][:-1], 2e-3)
    if rs:  # nav2 adds the reverse moves for a Reeds-Shepp car; so does the import
        for p, q in zip(ps.primitives[::2], ps.primitives[1::2]):
            assert q.direction == -1 and (q.start, q.end, q.cells) == (p.end, p.start, (-p.cells[0], -p.cells[1]))


@needs_prims
@pytest.mark.parametrize("name,model", [("unicycle_0.25.mprim", "diff-drive"), ("pr2_10cm.mprim", "omni"),
                                        ("non_uniform_res01_rad3_err005.mprim", "diff-drive")])
def test_sbpl_files_import_with_their_own_endpoints(name, model):
    path = os.path.join(PRIMS, "sbpl", name)
    ps = read_sbpl(path, ROBOTS[model])
    text = open(path).read().split("primID:")[1:]
    assert len(ps.primitives) == len(text)
    res = ps.resolution
    for p, block in zip(ps.primitives, text):
        lines = block.strip().splitlines()
        dx, dy, e = (int(v) for v in lines[2].split(":")[1].split())
        assert p.cells == (dx, dy) and p.end == e % ps.n_headings
        assert float(lines[3].split(":")[1]) == p.cost_factor
        q = p.path.sample(0.01)
        assert np.hypot(q[-1, 0] - dx * res, q[-1, 1] - dy * res) < 1e-9
        assert abs(wrap(q[-1, 2] - ps.headings[p.end])) < 1e-9


@needs_prims
def test_a_set_the_robot_cannot_drive_is_refused_by_name():
    with pytest.raises(PlannerError, match=r"pr2_10cm.mprim: primitive \d+: a dubins robot cannot drive"):
        load_primitives(os.path.join(PRIMS, "sbpl", "pr2_10cm.mprim"), ROBOTS["dubins"])
    with pytest.raises(PlannerError, match="a reeds-shepp robot cannot drive"):
        load_primitives(os.path.join(PRIMS, "sbpl", "non_uniform_res01_rad3_err005.mprim"), ROBOTS["reeds-shepp"])


@pytest.mark.parametrize("bad,match", [
    ("{", "not a nav2 lattice primitive file"),
    ('{"lattice_metadata": {"grid_resolution": 0.05, "num_of_headings": 16}, "primitives": []}', "holds no primitives"),
    ('{"lattice_metadata": {"grid_resolution": 0.05, "num_of_headings": 16}, "primitives": '
     '[{"start_angle_index": 20, "end_angle_index": 0, "poses": [[0.1, 0, 0]]}]}', "heading index out of 0..15"),
])
def test_bad_nav2_files_name_what_is_wrong(tmp_path, bad, match):
    f = tmp_path / "set.json"
    f.write_text(bad)
    with pytest.raises(PlannerError, match=match):
        load_primitives(str(f), ROBOTS["reeds-shepp"])


def test_bad_sbpl_files_and_extensions_name_what_is_wrong(tmp_path):
    f = tmp_path / "set.mprim"
    f.write_text("resolution_m: 0.1\nnumberofangles: 16\ntotalnumberofprimitives: 1\nprimID: 0\nstartangle_c: 0\n")
    with pytest.raises(PlannerError, match=r"set.mprim: line 6: expected 'endpose_c:'"):
        load_primitives(str(f), ROBOTS["diff-drive"])
    with pytest.raises(PlannerError, match="are .json .nav2. or .mprim"):
        load_primitives(str(tmp_path / "set.txt"), ROBOTS["diff-drive"])
    with pytest.raises(PlannerError, match="cannot read|No such file|does not exist|not found"):
        load_primitives(str(tmp_path / "missing.json"), ROBOTS["diff-drive"])


def test_export_and_reimport_round_trips(tmp_path):
    robot = ROBOTS["reeds-shepp"]
    ps = generate(robot, 0.05)
    f = str(tmp_path / "set.json")
    write_nav2(ps, f)
    doc = json.load(open(f))
    assert doc["lattice_metadata"]["num_of_headings"] == 16 and len(doc["primitives"]) == len(ps.primitives)
    back = read_nav2(f, robot)  # the same robot: the steering function's own paths again
    assert [(p.start, p.end, p.cells) for p in back.primitives] == [(p.start, p.end, p.cells) for p in ps.primitives]
    assert all(abs(p.cost - q.cost) < 1e-9 for p, q in zip(back.primitives, ps.primitives))
    other = read_nav2(f, Robot("reeds-shepp", {"turning_radius": 0.45}))  # another robot follows the poses
    assert [(p.start, p.end, p.cells) for p in other.primitives] == [(p.start, p.end, p.cells) for p in ps.primitives]
    for p, q in zip(other.primitives, ps.primitives):
        passes_through(p.path, q.path.sample(0.05)[1:-1], 2e-3)


@needs_prims
def test_an_imported_nav2_set_exports_and_reimports_to_the_same_moves(tmp_path):
    robot = ROBOTS["diff-drive"]
    ps = read_nav2(os.path.join(PRIMS, "nav2", "0.5m_diff", "output.json"), robot)
    f = str(tmp_path / "again.json")
    write_nav2(ps, f)
    back = read_nav2(f, robot)
    assert [(p.start, p.end, p.cells) for p in back.primitives] == [(p.start, p.end, p.cells) for p in ps.primitives]
    assert all(abs(p.cost - q.cost) < 1e-6 for p, q in zip(back.primitives, ps.primitives))


# ---- swept cells ----------------------------------------------------------------------------------

@pytest.mark.parametrize("model", ["reeds-shepp", "diff-drive", "omni"])
def test_swept_cells_cover_every_cell_the_footprint_meets(model):
    robot = ROBOTS[model]
    res = 0.05
    ps = generate(robot, res)
    ptr, cells, dptr, dcells, drad = swept_cells(ps, robot.footprint)
    shape = robot.footprint.shape
    for i, p in enumerate(ps.primitives[::3]):
        i *= 3
        listed = {tuple(c) for c in cells[ptr[i]:ptr[i + 1]]}
        q = p.path.sample(0.002) if p.path.segments else np.array([p.path.start])
        start = shapely.affinity.rotate(shape, q[0, 2], origin=(0, 0), use_radians=True)
        area = shapely.union_all([shapely.affinity.translate(shapely.affinity.rotate(shape, th, origin=(0, 0), use_radians=True), x, y)
                                  for x, y, th in q])
        x0, y0, x1, y1 = area.bounds
        for cx in range(math.floor(x0 / res) - 1, math.ceil(x1 / res) + 2):
            for cy in range(math.floor(y0 / res) - 1, math.ceil(y1 / res) + 2):
                box = shapely.box((cx - 0.5) * res, (cy - 0.5) * res, (cx + 0.5) * res, (cy + 0.5) * res)
                if box.intersection(area).area > 1e-12 and not box.intersects(start):
                    assert (cx, cy) in listed, (p, cx, cy)
        # and the quick test's discs cover the swept area
        discs = shapely.union_all([shapely.Point(cx * res, cy * res).buffer(r, 32)
                                   for (cx, cy), r in zip(dcells[dptr[i]:dptr[i + 1]], drad[dptr[i]:dptr[i + 1]])])
        assert area.difference(discs).area < 1e-9


# ---- search: heuristics and optimality ------------------------------------------------------------

def small_world():
    """A 3 x 2.4 m room at 0.1 m with a wall and a pillar, a 0.4 x 0.3 m box robot."""
    occ = np.zeros((24, 30), dtype=bool)
    occ[:, 0] = occ[:, -1] = occ[0, :] = occ[-1, :] = True
    occ[1:14, 12:14] = True
    occ[16:19, 21:24] = True
    return maps.Map.from_grid(occ, 0.1)


SMALL = Robot("reeds-shepp", {"turning_radius": 0.3}, Footprint.box(0.4, 0.3))
SMALL_START, SMALL_GOAL = (0.45, 0.45, 0.0), (2.55, 0.45, 0.0)


def ready(problem):
    world = CollisionWorld(problem.map, problem.robot.footprint)
    ctx = Context(problem.robot.steering, world, Stats(), Termination(1e18))
    lat = primitive_cache.build_lattice(primitive_cache.problem_primitives(problem), problem.robot.footprint)
    s = LS._Search(problem, ctx, lat)
    assert s.start_edges() == ""
    return s, lat, world


def lattice_graph(s, lat):
    """Every lattice state's free primitives, by the swept cells, written out independently of the kernel."""
    occ = s.occ
    ny, nx = occ.shape
    edges = {}
    for iy in range(ny):
        for ix in range(nx):
            for k in range(s.H):
                out = []
                for p in range(lat.hptr[k], lat.hptr[k + 1]):
                    jx, jy = ix + lat.pdx[p], iy + lat.pdy[p]
                    if not (0 <= jx < nx and 0 <= jy < ny):
                        continue
                    c = lat.scells[lat.sptr[p]:lat.sptr[p + 1]] + (ix, iy)
                    if (c < 0).any() or (c[:, 0] >= nx).any() or (c[:, 1] >= ny).any() or occ[c[:, 1], c[:, 0]].any():
                        continue
                    out.append((s.key(jx, jy, int(lat.pend[p])), float(lat.pcost[p])))
                edges[s.key(ix, iy, k)] = out
    return edges


def analytic_costs(s, world, keys):
    sf, goal = s.ctx.sf, s.problem.goal
    out = {}
    for key in keys:
        path = sf.path(s.pose(key), goal)
        if world.path_free(path):
            out[key] = path.cost
    return out


@pytest.fixture(scope="module")
def small_graph(tmp_path_factory):
    os.environ["WHEELPLAN_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    m = small_world()
    problem = Problem(m, SMALL, SMALL_START, SMALL_GOAL, planner="lattice", headings=8)
    s, lat, world = ready(problem)
    edges = lattice_graph(s, lat)
    free_states = [k for k in edges if world.is_free(s.pose(k))]
    return problem, s, lat, world, edges, analytic_costs(s, world, free_states)


def test_the_grid_search_settles_every_block_at_its_dijkstra_distance_from_the_goal():
    """The lazy grid search (resumed query after query, its open list's entries pushed again as distances fall)
    against Dijkstra's search written here over the same blocks and steps, on a grid of random obstacles."""
    rng = np.random.default_rng(5)
    occ = rng.random((60, 70)) < 0.3
    occ[:, 0] = occ[:, -1] = occ[0, :] = occ[-1, :] = True
    occ[2:5, 2:5] = occ[-5:-2, -5:-2] = False
    m = maps.Map.from_grid(occ, 0.1)
    robot = Robot("diff-drive", {}, Footprint.circle(0.04))
    s = ready(Problem(m, robot, (0.35, 0.35, 0.0), (6.65, 5.65, 0.0), planner="lattice", headings=8))[0]
    free, w = s.free2, s.nx2 + 2
    goal = s._h2(s.gcx, s.gcy)
    dist = {goal: 0}
    heap = [(0, goal)]
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist[u]:
            continue
        for dx, dy, c in ((1, 0, 29), (-1, 0, 29), (0, 1, 29), (0, -1, 29), (1, 1, 41), (-1, 1, 41), (1, -1, 41),
                          (-1, -1, 41)):
            v = u + dx + dy * w
            if free[v] and d + c < dist.get(v, math.inf):
                dist[v] = d + c
                heapq.heappush(heap, (d + c, v))
    assert len(dist) > 1000
    unit = s.res * s.block / 29
    for c in np.flatnonzero(free)[::-1]:  # far from the start first: many a query resumes the search
        d = s._dist2(int(c))
        while s.seen2[c] != LS.H.SETTLED and s.state["heap2"][0] > 0:
            d = s._dist2(int(c))
        assert (d == math.inf) if c not in dist else math.isclose(d, dist[c] * unit, rel_tol=1e-12), (c, d)


@pytest.mark.parametrize("block", [None, 2, 3])
def test_the_heuristic_never_exceeds_the_true_cost_to_go(small_graph, monkeypatch, block):
    """Also with the grid heuristic's blocks of 2 x 2 and 3 x 3 cells (None: the size it takes here)."""
    problem, s, lat, world, edges, analytic = small_graph
    if block is not None:
        monkeypatch.setattr(LS, "h2_scale", lambda res, radius: block)
        s = ready(problem)[0]  # a new world, so new grids
        assert s.block == block
    # cost to go over the lattice and its analytic expansions: Dijkstra backwards from the goal
    back = {}
    for u, out in edges.items():
        for v, c in out:
            back.setdefault(v, []).append((u, c))
    dist = dict(analytic)
    heap = [(c, k) for k, c in dist.items()]
    heapq.heapify(heap)
    while heap:
        d, v = heapq.heappop(heap)
        if d > dist.get(v, math.inf):
            continue
        for u, c in back.get(v, ()):
            if d + c < dist.get(u, math.inf):
                dist[u] = d + c
                heapq.heappush(heap, (d + c, u))
    assert len(dist) > 1000
    far = []
    for key, d in dist.items():
        if not world.is_free(s.pose(key)):
            continue  # the search never holds a state in collision
        h = s.heuristic(key)
        iy, ix = divmod(key // (s.G * s.H), s.nx)
        h_grid = s.h_of(ix, iy)  # the obstacle-aware part alone, which the blocks change
        assert h <= d + 1e-9 and h_grid <= h + 1e-12, (s.pose(key), h, h_grid, d)
        if d > 1.0:
            far.append((h / d, h_grid / d))
    far = np.array(far)
    # and neither is a trivial bound
    assert np.median(far[:, 0]) > 0.6 and far[:, 0].max() > 0.95 and np.median(far[:, 1]) > 0.3


# beside a wall: the start edge the search's first plan takes passes the sampled check and fails the exact
# one, so the search takes it out and searches again
NEAR_WALL_START = (1.9022, 1.4494, 1.3985)


def brute_force(small_graph, start, goal=SMALL_GOAL):
    """The cheapest plan over the lattice and every analytic expansion: Dijkstra from the start edges (every
    free steering path from the start to the lattice states of its cell and the neighbouring ones at the
    nearest headings), then the cheapest lattice state + free steering path to the goal; and how many start
    edges have free samples but fail the exact check."""
    problem, s, lat, world, edges, analytic = small_graph
    if goal != SMALL_GOAL:
        analytic = _analytic_to(s, world, edges, goal)
    sf = SMALL.steering
    k0 = int(np.argmin(np.abs(wrap(s.lat.headings - start[2]))))
    cx, cy = int(start[0] / 0.1), int(start[1] / 0.1)
    dist, heap, touching = {}, [], 0
    for iy in range(cy - 1, cy + 2):
        for ix in range(cx - 1, cx + 2):
            for dk in (-1, 0, 1):
                key = s.key(ix, iy, (k0 + dk) % s.H)
                path = sf.path(start, s.pose(key))
                if not world.path_free(path):
                    touching += world.are_free(path.sample(0.05)).all()  # free samples, a real contact
                    continue
                if path.cost < dist.get(key, math.inf):
                    dist[key] = path.cost
                    heapq.heappush(heap, (path.cost, key))
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist[u]:
            continue
        for v, c in edges[u]:
            if d + c < dist.get(v, math.inf):
                dist[v] = d + c
                heapq.heappush(heap, (d + c, v))
    return min(dist[k] + a for k, a in analytic.items() if k in dist), touching


_ANALYTIC: dict = {}


def _analytic_to(s, world, edges, goal):
    # the free steering paths from every free lattice state to another goal
    if goal not in _ANALYTIC:
        sf, out = SMALL.steering, {}
        for key in edges:
            if world.is_free(s.pose(key)):
                path = sf.path(s.pose(key), goal)
                if world.path_free(path):
                    out[key] = path.cost
        _ANALYTIC[goal] = out
    return _ANALYTIC[goal]


@pytest.mark.parametrize("start", [SMALL_START, NEAR_WALL_START], ids=["open", "near-wall"])
def test_lattice_astar_cost_equals_a_brute_force_dijkstra(small_graph, monkeypatch, start):
    problem, s, lat, world, edges, analytic = small_graph
    problem = Problem(problem.map, SMALL, start, SMALL_GOAL, planner="lattice", headings=8)
    sf = SMALL.steering
    best, touching = brute_force(small_graph, start)
    assert touching > 0 if start == NEAR_WALL_START else True
    monkeypatch.setattr(LS, "ANALYTIC_RATIO", 1e12)  # an analytic expansion at every expansion
    ctx = Context(sf, world, Stats(), Termination(1e18))
    found = LS.search(problem, ctx)
    assert found.outcome is None and found.reason == ""
    legs = found.legs
    assert abs(sum(p.cost for p in legs) - best) < 1e-9
    # the legs chain exactly from the start to the exact goal
    assert np.allclose(legs[0].start, start) and np.allclose(legs[-1].end, SMALL_GOAL, atol=1e-9)
    assert world.path_free(legs[0])
    for a, b in zip(legs, legs[1:]):
        assert np.allclose(a.end[:2], b.start[:2], atol=1e-9) and abs(wrap(a.end[2] - b.start[2])) < 1e-9


GOALS = [SMALL_GOAL, (2.6, 1.2, math.pi / 2), (1.8, 1.0, -math.pi / 2), (1.65, 1.95, math.pi)]


def test_the_anytime_search_improves_monotonically_within_its_proven_bounds(small_graph, monkeypatch):
    problem, s, lat, world, edges, analytic = small_graph
    monkeypatch.setattr(LS, "ANALYTIC_RATIO", 1e12)  # every analytic expansion the brute force counts is tried
    sf = SMALL.steering
    several = 0
    for goal in GOALS:
        best, _ = brute_force(small_graph, SMALL_START, goal)
        stats = Stats()
        found = LS.search(Problem(problem.map, SMALL, SMALL_START, goal, planner="lattice", headings=8),
                          Context(sf, world, stats, Termination(1e18)))
        profile = stats.improvements
        costs = [p["cost"] for p in profile]
        assert all(b < a for a, b in zip(costs, costs[1:])), costs  # each plan cheaper than the last
        for p in profile:
            assert best - 1e-9 <= p["cost"] <= p["bound"] * best + 1e-9, (goal, p, best)
        assert [p["time"] for p in profile] == sorted(p["time"] for p in profile)
        # no limit: it ends proven optimal, with the brute force's cost
        assert stats.suboptimality_bound == 1.0 and abs(costs[-1] - best) < 1e-9
        assert abs(sum(q.cost for q in found.legs) - best) < 1e-9
        several += len(profile) > 1 and profile[0]["bound"] > 1.0
    assert several >= 2  # the first plans were not already the optimum


def test_a_search_cut_by_its_budget_after_its_first_plan_returns_it_with_its_bound(small_graph, monkeypatch):
    problem, s, lat, world, edges, analytic = small_graph
    monkeypatch.setattr(LS, "ANALYTIC_RATIO", 1e12)
    sf = SMALL.steering
    goal = GOALS[1]
    best, _ = brute_force(small_graph, SMALL_START, goal)
    probe = Stats()
    LS.search(Problem(problem.map, SMALL, SMALL_START, goal, planner="lattice", headings=8),
              Context(sf, world, probe, Termination(1e18)))
    assert probe.improvements[0]["bound"] > 1.0 and probe.expansions > 20
    for budget in (probe.expansions // 4, probe.expansions // 2):
        stats = Stats()
        found = LS.search(Problem(problem.map, SMALL, SMALL_START, goal, planner="lattice", headings=8,
                                  max_iterations=budget), Context(sf, world, stats, Termination(1e18, budget)))
        assert stats.expansions <= budget
        if not stats.improvements:
            continue  # the budget came before a first plan
        cost = sum(q.cost for q in found.legs)
        assert found.outcome is None and stats.suboptimality_bound > 1.0
        assert best - 1e-9 <= cost <= stats.suboptimality_bound * best + 1e-9
        assert abs(cost - stats.improvements[-1]["cost"]) < 1e-9
        assert np.allclose(found.legs[-1].end, goal, atol=1e-9) and all(world.path_free(q) for q in found.legs)
        break
    else:
        pytest.fail("no budget fell between the first plan and the proof of the optimum")


def test_a_search_hands_on_its_arrays_zeroed_and_the_next_plans_as_from_fresh_ones(small_graph):
    problem, s, lat, world, edges, analytic = small_graph
    sf = SMALL.steering
    goals = GOALS

    def plans():
        out = []
        for goal in goals:
            p = Problem(problem.map, SMALL, SMALL_START, goal, planner="lattice", headings=8)
            found = LS.search(p, Context(sf, world, Stats(), Termination(1e18)))
            assert found.reason == ""
            states, legs = found.states, found.legs
            d2, pool2, seen2, lut, pages = LS._SPARE[(len(s.seen2), len(s.lut))]
            assert not seen2.any() and not lut.any() and not pages.any()  # handed on as zero as fresh pages
            out.append((states, [p.cost for p in legs]))
        return out

    reused = plans()  # each search after the first takes the arrays the one before handed on
    for goal, (states, costs) in zip(goals, reused):
        LS._SPARE.clear()  # fresh pages
        p = Problem(problem.map, SMALL, SMALL_START, goal, planner="lattice", headings=8)
        found = LS.search(p, Context(sf, world, Stats(), Termination(1e18)))
        assert found.states == states and [q.cost for q in found.legs] == costs


def test_bounds_without_a_new_scan_of_the_open_list_are_those_of_the_lower_bounds_found_before(small_graph,
                                                                                                 monkeypatch):
    """Where the scan of the open list for a lower bound would end past the deadline it is not made: the bound
    then comes from the largest lower bound the search found before, which still bounds the optimum."""
    problem, s, lat, world, edges, analytic = small_graph
    monkeypatch.setattr(LS, "ANALYTIC_RATIO", 1e12)
    step = LS._Search.unstoppable
    monkeypatch.setattr(LS._Search, "unstoppable",  # the first scan made, every later one said to end too late
                        lambda self, kind, size, term, f: step(self, kind, size, term, f)
                        if kind != "bound" or "bound" not in self.rates else False)
    scans = []
    scan = LS.Q.lower_bound
    monkeypatch.setattr(LS.Q, "lower_bound", lambda *a: scans.append(1) or scan(*a))
    goal = GOALS[1]
    best, _ = brute_force(small_graph, SMALL_START, goal)
    stats = Stats()
    found = LS.search(Problem(problem.map, SMALL, SMALL_START, goal, planner="lattice", headings=8),
                      Context(SMALL.steering, world, stats, Termination(1e18)))
    assert len(stats.improvements) > 1 and len(scans) == 1  # the first plan's scan only
    for p in stats.improvements:
        assert best - 1e-9 <= p["cost"] <= p["bound"] * best + 1e-9, p
    cost = sum(q.cost for q in found.legs)
    assert best - 1e-9 <= cost <= stats.suboptimality_bound * best + 1e-9
    assert stats.suboptimality_bound >= stats.improvements[-1]["bound"] - 1e-12 or stats.suboptimality_bound == 1.0


@pytest.mark.parametrize("weight", [1.05, 1.5, 3.0, 5.0])  # below GREEDY_WEIGHT, the greedy search's plan bounds it
def test_weighted_astar_stays_within_its_bound(small_graph, monkeypatch, weight):
    problem, s, lat, world, edges, analytic = small_graph
    monkeypatch.setattr(LS, "ANALYTIC_RATIO", 1e12)
    sf = SMALL.steering
    exact = LS.search(problem, Context(sf, world, Stats(), Termination(1e18))).legs
    weighted = LS.search(Problem(problem.map, SMALL, SMALL_START, SMALL_GOAL, planner="lattice", headings=8,
                                 heuristic_weight=weight), Context(sf, world, Stats(), Termination(1e18))).legs
    c0, c1 = sum(p.cost for p in exact), sum(p.cost for p in weighted)
    assert c0 - 1e-9 <= c1 <= weight * c0 + 1e-9


# ---- plans ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("model", list(ROBOTS))
def test_lattice_plans_pass_the_independent_checks(model):
    m = lot()
    robot = Robot(model, dict(ROBOTS[model].params, **({"turning_radius": 1.0} if "turning_radius" in ROBOTS[model].params else {})),
                  Footprint.box(1.0, 0.6, rear=0.3))
    p = Problem(m, robot, (1.8, 8.0, 0.0), (15.85, 2.5, -math.pi / 2), planner="lattice", time_limit=2.0)
    r = plan(p)
    check_plan(m, box_corners(1.0, 0.6, 0.3), r, p)
    assert r.stats.expansions > 0  # the lattice did the work, not the direct path
    assert np.allclose(r.path.end, p.goal, atol=1e-9)  # the analytic expansion ends exactly at the goal


def test_lattice_through_the_worker_and_the_same_result_twice():
    m = lot()
    p = Problem(m, Robot("reeds-shepp", {"turning_radius": 1.0}, Footprint.box(1.0, 0.6, rear=0.3)),
                (1.8, 8.0, 0.0), (15.85, 2.5, -math.pi / 2), planner="Lattice", time_limit=60.0)
    assert p.planner == "lattice"
    assert dataclasses.replace(p, planner="lattice-anytime").planner == "lattice"  # the name it had, the same planner
    # a limit that does not cut the via poses' rounds (they end in 6 - 9 s here): then the plan is the same plan
    a, b = solve(p), solve(p)
    assert a.status == b.status == "exact" and a.cost == b.cost and len(a.path.segments) == len(b.path.segments)


@needs_prims
def test_planning_with_an_imported_nav2_set():
    m = maps.load(os.path.join(SHARED_MAPS, "ros", "tb3_sandbox.yaml"))
    robot = ROBOTS["reeds-shepp"]
    p = Problem(m, robot, (-1.5, -0.5, 0.0), (1.5, 0.5, 1.57), planner="lattice", time_limit=5.0,
                primitives=os.path.join(PRIMS, "nav2", "0.5m_ackermann", "output.json"))
    r = plan(p)
    check_plan(m, box_corners(0.6, 0.4, 0.3), r, p)


@needs_prims
def test_an_imported_set_at_another_resolution_is_refused():
    p = Problem(lot(), ROBOTS["reeds-shepp"], (1.8, 8.0, 0.0), (15.85, 2.5, -math.pi / 2), planner="lattice",
                primitives=os.path.join(PRIMS, "nav2", "0.5m_ackermann", "output.json"))
    with pytest.raises(PlannerError, match="resolution 0.05 m is not the map's 0.1 m"):
        plan(p)


def test_lattice_on_a_polygon_map():
    m = maps.Map((0.0, 0.0, 6.0, 4.0), polygons=(shapely.box(2.5, 0.0, 3.0, 2.8),))
    p = Problem(m, ROBOTS["diff-drive"], (1.0, 1.0, 0.0), (5.0, 1.0, 0.0), planner="lattice", time_limit=5.0)
    r = plan(p)
    assert r.status == "exact", r.reason
    world = CollisionWorld(m, ROBOTS["diff-drive"].footprint)
    assert world.path_free(r.path)
    q = r.path.sample(0.01)
    fp = [ROBOTS["diff-drive"].footprint.at(x) for x in q]
    assert not any(f.intersects(m.polygons[0]) for f in fp)


def test_unreachable_goals_end_quickly_with_a_clear_status():
    m = small_world()
    occ = m.occupied.copy()
    occ[:, 12:14] = True  # the wall now closes the room
    m = maps.Map.from_grid(occ, 0.1)
    r = plan(Problem(m, SMALL, SMALL_START, SMALL_GOAL, planner="lattice", time_limit=5.0))
    assert r.status == Outcome.NO_VALID_PATH and "cannot be reached" in r.reason
    assert r.stats.expansions == 0  # the grid bound proved it before the lattice search began


def test_limits_on_expansions_and_states_are_respected():
    m = lot()
    robot = Robot("reeds-shepp", {"turning_radius": 1.0}, Footprint.box(1.0, 0.6, rear=0.3))
    args = (m, robot, (1.8, 8.0, 0.0), (15.85, 2.5, -math.pi / 2))
    r = plan(Problem(*args, planner="lattice", time_limit=5.0, max_iterations=5))  # before a first plan
    assert r.status == "timeout" and "limit of 5 expansions" in r.reason and r.stats.expansions <= 5
    r = plan(Problem(*args, planner="lattice", time_limit=5.0, max_iterations=50))  # after it: the plan, bounded
    assert r.status == "exact" and r.stats.expansions <= 50 and r.stats.suboptimality_bound > 1.0
    check_plan(m, box_corners(1.0, 0.6, 0.3), r, Problem(*args, planner="lattice"))
    r = plan(Problem(*args, planner="lattice", time_limit=5.0, max_states=50))
    assert "cap of 50 lattice states" in r.reason and r.stats.states <= 50 + 64
    with pytest.raises(PlannerError, match="heuristic_weight must be a factor >= 1"):
        Problem(*args, planner="lattice", heuristic_weight=0.5)
    with pytest.raises(PlannerError, match="max_iterations must be a whole number"):
        Problem(*args, planner="lattice", max_iterations=0)


def test_a_set_up_that_took_the_whole_limit_leaves_no_search_and_says_what_took_it():
    # as a planning worker reports a new 4-million-cell world built in 0.54 s of a 0.5 s limit: the search ran
    # 76 ms on (a step of expansions before its first look at the clock); now it does not start
    m = lot()
    robot = Robot("reeds-shepp", {"turning_radius": 1.0}, Footprint.box(1.0, 0.6, rear=0.3))
    p = Problem(m, robot, (1.8, 8.0, 0.0), (15.85, 2.5, -math.pi / 2), planner="lattice", time_limit=1.0)
    r = plan(p, CollisionWorld(m, robot.footprint), setup_time=1.0)
    assert r.status == Outcome.TIMEOUT and r.stats.expansions == 0 and r.stats.setup_time == 1.0
    assert "building the collision world of this map and footprint took 1 s of the limit" in r.reason


@needs_maps
def test_memory_stays_bounded_on_the_maze_and_a_2000_cell_square():
    maze = maps.load(os.path.join(SHARED_MAPS, "movingai", "maze512-32-9.map"), cell_size=0.1)
    robot = Robot("diff-drive", {"v_max": 0.5, "omega_max": 1.0}, Footprint.circle(0.15))
    world = CollisionWorld(maze, robot.footprint)
    free = np.argwhere(~maze.occupied)
    rng = np.random.default_rng(3)
    a, b = free[rng.choice(len(free), 2, replace=False)]
    start = (maze.origin[0] + (a[1] + 0.5) * 0.1, maze.origin[1] + (a[0] + 0.5) * 0.1, 0.0)
    goal = (maze.origin[0] + (b[1] + 0.5) * 0.1, maze.origin[1] + (b[0] + 0.5) * 0.1, 0.0)
    assert world.is_free(start) and world.is_free(goal)
    big = np.zeros((2000, 2000), dtype=bool)
    big[::50, :] = True
    for c in range(0, 2000, 400):
        big[::50, c + (c // 400) % 2 * 150:c + (c // 400) % 2 * 150 + 12] = False  # walls with 0.6 m gaps
    big = maps.Map.from_grid(big, 0.05)
    for m, s, g, cap in ((maze, start, goal, 400_000), (big, (1.0, 1.2, 0.0), (99.0, 98.8, 0.0), 400_000)):
        tracemalloc.start()
        r = plan(Problem(m, robot, s, g, planner="lattice", time_limit=3.0, max_states=cap))
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert r.status in ("exact", "timeout", "no_valid_path") and r.reason or r.status == "exact"
        assert r.stats.states <= cap + 64
        cells = m.occupied.size
        assert peak < 80 * cells + 120 * cap + 50e6, peak  # grids (a few per cell) plus the capped search


def test_a_lattice_that_holds_no_path_is_no_valid_path_not_a_timeout():
    # a corridor 1.2 m wide: a Dubins car (r = 1 m, forward only) cannot turn round in it, though the grid bound,
    # which knows positions only, sees the goal's cell open; the search runs to its end and proves there is none
    occ = np.zeros((12, 40), dtype=bool)
    m = maps.Map.from_grid(occ, 0.1)
    robot = Robot("dubins", {"turning_radius": 1.0}, Footprint.box(0.3, 0.2))
    r = plan(Problem(m, robot, (0.5, 0.6, 0.0), (3.5, 0.6, math.pi), planner="lattice", time_limit=60.0, headings=8))
    assert r.status == Outcome.NO_VALID_PATH and r.stats.expansions > 0 and "holds none" in r.reason, r.reason
    assert NAV2_CODE[r.status] == 208
    r = plan(Problem(m, robot, (0.5, 0.6, 0.0), (3.5, 0.6, math.pi), planner="lattice", time_limit=60.0, headings=8,
                     max_iterations=3))
    assert r.status == Outcome.TIMEOUT and NAV2_CODE[r.status] == 207  # a budget that ends the search proves nothing


def test_a_cancel_event_stops_an_in_process_search_as_cancelled(monkeypatch):
    import threading

    monkeypatch.setattr(LS, "CHUNK", 1)  # the search looks at its termination after every expansion
    problem = Problem(small_world(), SMALL, SMALL_START, SMALL_GOAL, planner="lattice", time_limit=60.0, headings=8)
    assert plan(problem).status == Outcome.EXACT  # the wall is in the way: it needs a search
    cancel = threading.Event()
    cancel.set()
    r = plan(problem, cancel=cancel)
    assert r.status == Outcome.CANCELLED and r.path is None and r.stats.expansions <= 1


def test_a_step_no_clock_stops_is_not_begun_when_its_last_one_says_it_would_end_past_the_deadline():
    """A step no clock stops (a table's rehash, the open list's reopening, ...) runs to its end once begun: the
    search does not begin one that the last of its kind, scaled to its size, says would end past the deadline."""
    import time

    from wheelplan.planner.termination import Termination

    s = LS._Search.__new__(LS._Search)  # the method needs only the rates it keeps
    s.rates = {}
    ran = []
    soon = Termination(time.perf_counter() + 0.05)
    assert s.unstoppable("table", 1000, soon, lambda: ran.append(1000)) and ran == [1000]  # no rate yet: it runs
    s.rates["table"] = 1e-3  # a second per 1,000 elements, as if the last rehash had been that slow
    assert not s.unstoppable("table", 2000, soon, lambda: ran.append(2000)) and ran == [1000]
    later = Termination(time.perf_counter() + 1e6)
    assert s.unstoppable("table", 2000, later, lambda: ran.append(2000)) and ran == [1000, 2000]
    assert s.rates["table"] < 1e-3  # the step just made is the next one's measure


@pytest.mark.parametrize("kind", ["table", "heap"])
def test_a_search_whose_growing_table_would_end_past_the_deadline_stops_as_at_the_limit(monkeypatch, kind):
    """The state table's and the open list's growth go by that rule: with a small first size, so that both must
    grow, and the step of ``kind`` refused, the search (no plan yet) ends there as at its time limit, though the
    limit is 60 s away: no step of any kind is asked for after the refused one."""
    problem = Problem(small_world(), SMALL, SMALL_START, SMALL_GOAL, planner="lattice", time_limit=60.0, headings=8)
    monkeypatch.setattr(LS, "_INITIAL_TABLE", 64)
    whole = plan(problem)
    assert whole.status == Outcome.EXACT
    asked = []
    step = LS._Search.unstoppable
    monkeypatch.setattr(LS._Search, "unstoppable",
                        lambda self, k, *a: asked.append(k) or (k != kind and step(self, k, *a)))
    cut = plan(problem)
    assert asked[-1] == kind and asked.count(kind) == 1
    assert cut.status == Outcome.TIMEOUT and cut.path is None
    assert cut.stats.expansions < whole.stats.expansions
