"""Collision checking against independent references: dense shapely sampling of the footprint, and FCL itself."""

import math
from types import SimpleNamespace
import os

import numpy as np
import pytest
import shapely

from wheelplan import maps
from wheelplan.maps.collision import CollisionWorld
from wheelplan.maps.gridcheck import span_verdict
from wheelplan.maps.footprint import Footprint
from wheelplan.steering import DiffDrive, Omni, ReedsShepp
from wheelplan.steering.path import concatenate

SHARED = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "maps")
needs_shared = pytest.mark.skipif(not os.path.isdir(SHARED), reason="../shared/data is not in this clone (developers' workspace only)")
BOX = Footprint.box(0.6, 0.4)
ARROW = [(0.4, 0.0), (-0.3, 0.3), (-0.1, 0.0), (-0.3, -0.3)]  # an arrowhead, not convex


def synthetic_grid():
    """A 12 x 8 m warehouse the tests make themselves: walls of racks and random clutter, 0.05 m cells."""
    rng = np.random.default_rng(5)
    occ = np.zeros((160, 240), dtype=bool)
    for r0 in (30, 70, 110):
        occ[r0:r0 + 8, 20:100] = True
        occ[r0:r0 + 8, 130:220] = True
    for _ in range(40):
        r, c = rng.integers(0, 150), rng.integers(0, 230)
        occ[r:r + rng.integers(2, 10), c:c + rng.integers(2, 10)] = True
    return maps.Map.from_grid(occ, 0.05, (-2.0, 1.0))


def synthetic_polygons():
    rng = np.random.default_rng(6)
    polys = [shapely.Polygon(np.column_stack([x + 0.6 * np.cos(a), y + 0.4 * np.sin(a)]))
             for x, y in rng.uniform(1, 11, (25, 2)) for a in [np.sort(rng.uniform(0, 2 * np.pi, 7))]]
    polys = [p if p.is_valid else p.convex_hull for p in polys]
    return maps.Map((0.0, 0.0, 12.0, 12.0), polygons=tuple(polys))


def real_map(name):
    return {
        "synthetic-grid": synthetic_grid,
        "synthetic-polygons": synthetic_polygons,
        "tb3_sandbox": lambda: maps.load(os.path.join(SHARED, "ros", "tb3_sandbox.yaml")),
        "depot": lambda: maps.load(os.path.join(SHARED, "ros", "depot.yaml")),
        "Denver_1_256": lambda: maps.load(os.path.join(SHARED, "movingai", "Denver_1_256.map"), cell_size=0.1),
        "parking1": lambda: maps.load(os.path.join(SHARED, "polygons", "parking1.svg")),
    }[name]()


class Reference:
    """The map's obstacles as shapely geometry built here from the raw grid or polygons, and footprint corners by hand."""

    def __init__(self, m, corners):
        if m.is_grid:
            r, c = np.nonzero(m.occupied)
            x0, y0, res = m.origin[0], m.origin[1], m.resolution
            geoms = shapely.box(x0 + c * res, y0 + r * res, x0 + (c + 1) * res, y0 + (r + 1) * res)
        else:
            geoms = np.array(m.polygons, dtype=object)
        self.tree = shapely.STRtree(geoms)
        self.geoms = geoms
        self.bounds = m.bounds
        self.corners = np.asarray(corners)

    def footprints(self, poses):
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        x = poses[:, 0:1] + c * self.corners[:, 0] - s * self.corners[:, 1]
        y = poses[:, 1:2] + s * self.corners[:, 0] + c * self.corners[:, 1]
        return shapely.polygons(np.stack([x, y], axis=-1)), x, y

    def collides(self, poses) -> np.ndarray:
        polys, x, y = self.footprints(poses)
        xmin, ymin, xmax, ymax = self.bounds
        out = (x.min(1) < xmin) | (x.max(1) > xmax) | (y.min(1) < ymin) | (y.max(1) > ymax)
        hit = self.tree.query(polys, predicate="intersects")
        out[hit[0]] = True
        return out


def box_corners(length=0.6, width=0.4):
    return [(-length / 2, -width / 2), (length / 2, -width / 2), (length / 2, width / 2), (-length / 2, width / 2)]


def free_poses(world, ref, rng, n):
    xmin, ymin, xmax, ymax = world.map.bounds
    out = []
    while len(out) < n:
        q = np.column_stack([rng.uniform(xmin, xmax, 4 * n), rng.uniform(ymin, ymax, 4 * n), rng.uniform(-math.pi, math.pi, 4 * n)])
        out.extend(q[~ref.collides(q)])
    return np.array(out[:n])


def random_path(rng, start):
    """One segment (arc, straight, spin or twist) of 0.5 - 3 m from a steering function."""
    kind = rng.integers(4)
    d = rng.uniform(0.5, 3.0)
    a = rng.uniform(-math.pi, math.pi)
    x, y, th = start
    if kind == 0:  # straight, forward or back
        s = d * rng.choice([-1, 1])
        return ReedsShepp(1.0).path(start, (x + s * math.cos(th), y + s * math.sin(th), th))
    if kind == 1:  # an arc of radius r and length d
        r = rng.uniform(0.3, 2.0)
        turn = d / r * rng.choice([-1, 1])
        turn = math.copysign(min(abs(turn), 1.9 * math.pi), turn)
        cx, cy = x - math.copysign(r, turn) * math.sin(th), y + math.copysign(r, turn) * math.cos(th)
        end_th = th + turn
        end = (cx + math.copysign(r, turn) * math.sin(end_th), cy - math.copysign(r, turn) * math.cos(end_th), end_th)
        p = ReedsShepp(r).path(start, end)
        return p
    if kind == 2:  # spin in place
        return DiffDrive(0.5, 1.0).path(start, (x, y, th + a))
    return Omni.four_mecanum(0.05, 0.3, 0.2, 10.0).path(start, (x + d * math.cos(a), y + d * math.sin(a), th + rng.uniform(-2, 2)))


#: samples checked at once by first_sampled_hit
HIT_CHUNK = 256


def first_sampled_hit(path, ref, reach):
    """Time (s) of the first footprint sample in collision, sampling every 1 mm of the fastest point's travel."""
    t0 = 0.0
    for seg in path.segments:
        vx, vy, w = seg.twist
        speed = math.hypot(vx, vy) + abs(w) * reach
        n = max(2, math.ceil(speed * seg.duration / 0.001) + 1)
        ts = np.linspace(0.0, seg.duration, n)
        # exact pose along a constant twist, written out here
        wt = w * ts
        with np.errstate(invalid="ignore", divide="ignore"):
            sx = np.where(np.abs(wt) > 1e-12, np.sin(wt) / np.where(w == 0, 1, w), ts)
            cx = np.where(np.abs(wt) > 1e-12, (1 - np.cos(wt)) / np.where(w == 0, 1, w), 0.0)
        dxb, dyb = vx * sx - vy * cx, vy * sx + vx * cx
        x0, y0, th0 = seg.start
        q = np.column_stack([x0 + math.cos(th0) * dxb - math.sin(th0) * dyb,
                             y0 + math.sin(th0) * dxb + math.cos(th0) * dyb, th0 + wt])
        for k in range(0, n, HIT_CHUNK):  # in time order, so that a colliding motion stops at its first hit
            hit = np.flatnonzero(ref.collides(q[k:k + HIT_CHUNK]))
            if len(hit):
                return t0 + ts[k + hit[0]], speed
        t0 += seg.duration
    return None, None


@pytest.mark.parametrize("name,count", [
    pytest.param("depot", 700, marks=needs_shared), pytest.param("tb3_sandbox", 500, marks=needs_shared),
    pytest.param("Denver_1_256", 500, marks=needs_shared), pytest.param("parking1", 300, marks=needs_shared),
    ("synthetic-grid", 300), ("synthetic-polygons", 200),
])
def test_exact_path_check_agrees_with_dense_sampling(rng, name, count):
    m = real_map(name)
    world = CollisionWorld(m, BOX)
    ref = Reference(m, box_corners())
    reach = BOX.circumscribed_radius
    starts = free_poses(world, ref, rng, count)
    seen = {"hit": 0, "free": 0}
    for start in starts:
        path = random_path(rng, start)
        contact = world.first_collision(path)
        assert world.path_free(path) == (contact is None)
        t_hit, speed = first_sampled_hit(path, ref, reach)
        if t_hit is None:
            seen["free"] += 1
            if contact is not None:
                # a grazing contact between samples: it must be real to within a centimetre
                d = shapely.distance(ref.footprints(np.array([contact.pose]))[0][0], shapely.union_all(ref.geoms[ref.tree.query(
                    shapely.box(contact.pose[0] - 1, contact.pose[1] - 1, contact.pose[0] + 1, contact.pose[1] + 1))]))
                xmin, ymin, xmax, ymax = m.bounds
                assert d < 0.01 or not (xmin + 0.36 < contact.pose[0] < xmax - 0.36 and ymin + 0.36 < contact.pose[1] < ymax - 0.36)
            continue
        seen["hit"] += 1
        assert contact is not None, f"missed collision: {path} from {start.tolist()}"
        t_contact = sum(s.duration for s in path.segments[:contact.segment]) + contact.fraction * path.segments[contact.segment].duration
        # never late, and early by less than 1 cm of the fastest point's travel
        assert t_contact <= t_hit + 1e-9
        assert (t_hit - t_contact) * speed < 0.01
    assert seen["hit"] > count // 10 and seen["free"] > count // 10  # both kinds were exercised


@pytest.mark.parametrize("name", [pytest.param(n, marks=needs_shared) for n in ("depot", "tb3_sandbox", "Denver_1_256", "parking1")]
                         + ["synthetic-grid", "synthetic-polygons"])
def test_pose_checks_agree_with_shapely_and_fcl(rng, name):
    m = real_map(name)
    ref = Reference(m, box_corners())
    world = CollisionWorld(m, BOX)
    xmin, ymin, xmax, ymax = m.bounds
    n = 20000 if m.is_grid else 2000
    q = np.column_stack([rng.uniform(xmin - 1, xmax + 1, n), rng.uniform(ymin - 1, ymax + 1, n), rng.uniform(-4, 4, n)])
    fast = world.are_free(q)
    assert np.array_equal(fast, ~ref.collides(q))
    fcl_free = np.array([world.is_free_fcl(p) for p in q[:3000]])
    assert not np.any(fast[:3000] & ~fcl_free)  # never free where FCL sees a collision
    assert np.mean(fast[:3000] == fcl_free) > 0.999
    assert 0.01 < fast.mean() < 0.99  # both outcomes exercised


@needs_shared
def test_clearance(rng):
    m = real_map("depot")
    world = CollisionWorld(m, BOX)
    ref = Reference(m, box_corners())
    obst = shapely.union_all(ref.geoms)
    edge = shapely.box(*m.bounds).exterior
    poses = free_poses(world, ref, rng, 40)
    expects = []
    for p in poses:
        fp = ref.footprints(p[None])[0][0]
        expects.append(min(shapely.distance(fp, obst), shapely.distance(fp, edge)))
        assert world.clearance(p) == pytest.approx(expects[-1], abs=1e-9)
    # the vectorised form agrees pose by pose, a colliding pose included (0)
    hit = next(q for q in rng.uniform((0, 0, -3), (m.bounds[2], m.bounds[3], 3), (500, 3)) if not world.is_free(q))
    got = world.clearances(np.vstack([poses, hit]))
    assert np.allclose(got, expects + [0.0], atol=1e-9)
    assert world.clearance((1.0, 1.0, 0.0) if not world.is_free((1.0, 1.0, 0.0)) else (-5.0, 0.0, 0.0)) == 0.0


def open_hall():
    """A 30 x 20 m hall, 0.05 m cells, with a few blocks and a wall: clearances of metres, found buckets away."""
    occ = np.zeros((400, 600), dtype=bool)
    occ[100:120, 100:140] = True
    occ[250:262, 380:500] = True
    occ[300:400, 200:204] = True
    occ[30:34, 520:524] = True
    return maps.Map.from_grid(occ, 0.05, origin=(-3.0, 2.0))


@pytest.mark.parametrize("where", ["warehouse", "hall"])
@pytest.mark.parametrize("shape", ["box", "arrow", "disc"])
def test_clearances_on_a_grid_equal_shapely_distances(rng, shape, where):
    """The compiled clearance (grid maps) against shapely, written here: the footprint's distance to the union
    of the occupied cell squares and to the map's edge, for a box, a concave arrowhead and a disc (its exact
    circle: the centre's distance less the radius), on free poses of the synthetic warehouse (many close to
    a rack) and of an open hall (metres from anything)."""
    m = synthetic_grid() if where == "warehouse" else open_hall()
    footprint, ref = {"box": (BOX, Reference(m, box_corners())),
                      "arrow": (Footprint.polygon(ARROW), Reference(m, ARROW)),
                      "disc": (Footprint.circle(0.25), DiscReference(m, 0.25))}[shape]
    world = CollisionWorld(m, footprint)
    obstacles = shapely.union_all(ref.geoms)
    edge = shapely.box(*m.bounds).exterior
    poses = free_poses(world, ref, rng, 600)
    poses = poses[world.are_free(poses)]
    if shape == "disc":
        centres = shapely.points(poses[:, :2])
        expect = np.minimum(shapely.distance(centres, obstacles), shapely.distance(centres, edge)) - 0.25
    else:
        fps = ref.footprints(poses)[0]
        expect = np.minimum(shapely.distance(fps, obstacles), shapely.distance(fps, edge))
    got = world.clearances(poses)
    assert np.allclose(got, expect, rtol=0.0, atol=1e-9), np.abs(got - expect).max()
    if where == "warehouse":
        assert (expect < 0.05).sum() > 20  # close to a rack
    else:
        assert (expect > 2.0).sum() > 50  # several buckets from the nearest obstacle
    off = np.array([(m.bounds[2] + 1.0, m.bounds[1] + 1.0, 0.0)])  # off the map: in collision
    assert world.clearances(off)[0] == 0.0


def test_small_world_by_hand():
    # a 4 x 3 m room with a 1 m block in the middle, 0.1 m cells
    occ = np.zeros((30, 40), dtype=bool)
    occ[10:20, 15:25] = True
    m = maps.Map.from_grid(occ, 0.1)
    for fp in (BOX, Footprint.circle(0.25), Footprint.polygon([(0.3, 0), (-0.2, 0.2), (-0.1, 0), (-0.2, -0.2)])):
        w = CollisionWorld(m, fp)
        assert w.is_free((0.5, 0.5, 0.3))
        assert not w.is_free((2.0, 1.5, 0.0))  # on the block
        assert not w.is_free((0.1, 0.5, 0.0))  # over the left wall
        assert w.path_free(ReedsShepp(0.5).path((0.5, 0.5, 0.0), (0.5, 2.5, math.pi)))
        c = w.first_collision(ReedsShepp(0.5).path((0.5, 1.5, 0.0), (3.5, 1.5, 0.0)))
        assert c is not None and c.segment == 0
        # the front of the footprint reaches the block's face x = 1.5 first
        front = max(x for x, _ in np.asarray(fp.shape.exterior.coords))
        assert c.pose[0] + front == pytest.approx(1.5, abs=0.01) and c.pose[0] + front <= 1.5 + 1e-6
    # 0.3 m to the block's face at x = 1.5 (the left wall is 0.6 m away)
    assert CollisionWorld(m, BOX).clearance((0.9, 1.5, 0.0)) == pytest.approx(0.3, abs=1e-9)
    # by hand: a disc of 0.25 m at (0.9, 0.6) is 0.35 m from the map's lower edge, 0.65 m from its left one
    # and 0.47 m from the block's corner (1.5, 1.0); on the block, 0
    assert CollisionWorld(m, Footprint.circle(0.25)).clearances(np.array([(0.9, 0.6, 0.0), (2.0, 1.5, 0.0)])) == \
        pytest.approx([0.35, 0.0], abs=1e-3)


def test_certification_after_path_free_finds_the_same_contact():
    # a plan's joins pass path_free before certification, which then does not check them again: a path of
    # such joins and a colliding one gets the contact a world that has checked nothing finds
    occ = np.zeros((30, 40), dtype=bool)
    occ[10:20, 15:25] = True
    m = maps.Map.from_grid(occ, 0.1)
    sf = ReedsShepp(0.5)
    free = [sf.path((0.5, 0.5, 0.0), (1.2, 0.5, 0.0)), sf.path((1.2, 0.5, 0.0), (3.2, 0.5, 0.0)),
            sf.path((3.2, 0.5, 0.0), (3.4, 2.5, math.pi / 2))]
    into = sf.path((3.4, 2.5, math.pi / 2), (0.6, 2.5, math.pi))  # its second segment meets the block
    whole = concatenate([*free, into])
    seen = CollisionWorld(m, BOX)
    assert all(seen.path_free(p) for p in free) and not seen.path_free(into)
    c, ref = seen.first_collision(whole), CollisionWorld(m, BOX).first_collision(whole)
    assert ref is not None and ref.segment >= sum(len(p.segments) for p in free)
    assert c == ref
    assert seen.first_collision(concatenate(free)) is None


@needs_shared
def test_circle_and_concave_footprints_agree_with_references(rng):
    m = real_map("depot")
    xmin, ymin, xmax, ymax = m.bounds
    n = 20000
    q = np.column_stack([rng.uniform(xmin - 0.5, xmax + 0.5, n), rng.uniform(ymin - 0.5, ymax + 0.5, n), rng.uniform(-math.pi, math.pi, n)])
    # a disc: colliding when an occupied cell is within r of the centre, or the disc leaves the bounds
    r = 0.3
    ref = Reference(m, box_corners())
    pts = shapely.points(q[:, :2])
    hit = np.zeros(n, dtype=bool)
    hit[ref.tree.query(pts, predicate="dwithin", distance=r)[0]] = True
    hit |= (q[:, 0] - r < xmin) | (q[:, 0] + r > xmax) | (q[:, 1] - r < ymin) | (q[:, 1] + r > ymax)
    disc = CollisionWorld(m, Footprint.circle(r))
    free = disc.are_free(q)
    assert np.array_equal(free, ~hit)
    assert not np.any(free[:2000] & ~np.array([disc.is_free_fcl(p) for p in q[:2000]]))
    # an arrowhead, not convex: checked piece by piece
    world = CollisionWorld(m, Footprint.polygon(ARROW))
    free = world.are_free(q)
    assert np.array_equal(free, ~Reference(m, ARROW).collides(q))
    assert not np.any(free[:2000] & ~np.array([world.is_free_fcl(p) for p in q[:2000]]))


def _verdict(world, x, y, th, vx, vy, w, t0, t1):
    m = world.map
    radius = -1.0 if world.footprint.radius is None else world.footprint.radius
    g, c = world.grid, world._checks
    return span_verdict(x, y, th, vx, vy, w, t0, t1, world._reach, world.distance_field, m.resolution, m.origin[0],
                        m.origin[1], world._bounds, m.occupied, g.pieces, g.counts, radius, g.masks, g.mcounts,
                        c.margin, c.cmasks, c.cmcounts)


class DiscReference(Reference):
    """A disc footprint of radius r: colliding when an occupied cell is within r of the centre or the disc
    leaves the bounds."""

    def __init__(self, m, r):
        super().__init__(m, box_corners())
        self.r = r

    def footprints(self, poses):
        return shapely.buffer(shapely.points(poses[:, :2]), self.r), None, None

    def collides(self, poses):
        xmin, ymin, xmax, ymax = self.bounds
        x, y, r = poses[:, 0], poses[:, 1], self.r
        out = (x - r < xmin) | (x + r > xmax) | (y - r < ymin) | (y + r > ymax)
        out[self.tree.query(shapely.points(poses[:, :2]), predicate="dwithin", distance=r)[0]] = True
        return out


@pytest.mark.parametrize("shape", ["box", "arrow", "disc"])
def test_the_cheap_verdict_is_sound_and_clears_motions_near_walls(rng, shape):
    """maps.gridcheck.span_verdict calls a motion free (0) or colliding (1) without FCL; dense sampling of the
    footprint (1 mm of the fastest point's travel, shapely) must agree every time, also where the motion
    passes within a few centimetres of an obstacle.  A box, a concave arrowhead (in convex pieces), a disc."""
    m = synthetic_grid()
    footprint, ref = {"box": (BOX, lambda: Reference(m, box_corners())),
                      "arrow": (Footprint.polygon(ARROW), lambda: Reference(m, ARROW)),
                      "disc": (Footprint.circle(0.25), lambda: DiscReference(m, 0.25))}[shape]
    world, ref = CollisionWorld(m, footprint), ref()
    obstacles = shapely.union_all(ref.geoms)
    counts = {"free": 0, "free, within 3 cm of an obstacle": 0, "colliding": 0, "unknown": 0}
    for start in free_poses(world, ref, rng, 1500):
        seg = random_path(rng, start).segments[0]
        t1 = min(seg.duration, 2.0 / (math.hypot(*seg.twist[:2]) + abs(seg.twist[2]) * world._reach))
        verdict = _verdict(world, *seg.start, *seg.twist, 0.0, t1)
        # the batch form (a piece's spans before FCL) is the same walk, span by span
        assert list(world._span_verdicts(seg, 0.0, t1, 3)) == [
            _verdict(world, *seg.start, *seg.twist, t1 * i / 3, t1 * (i + 1) / 3) for i in range(3)]
        dense = SimpleNamespace(segments=[seg._replace(duration=t1)])
        t_hit, _ = first_sampled_hit(dense, ref, world._reach)
        if verdict == 0:
            assert t_hit is None, f"called free, but the footprint collides at {t_hit} s on {seg}"
            assert _fcl_contact(world, seg, t1) is None, f"called free, but FCL finds a contact on {seg}"
            counts["free"] += 1
            poses = world_poses(seg, np.linspace(0.0, t1, 50))
            if min(shapely.distance(ref.footprints(poses)[0], obstacles)) < 0.03:
                counts["free, within 3 cm of an obstacle"] += 1
        elif verdict == 1:
            assert t_hit is not None, f"called colliding, but dense samples are free on {seg}"
            counts["colliding"] += 1
        else:
            counts["unknown"] += 1
    assert counts["free, within 3 cm of an obstacle"] > 25 and counts["colliding"] > 100, counts
    assert counts["unknown"] > 0, counts  # conservative: some motions close to obstacles are left to FCL


def _fcl_contact(world, seg, t1):
    """FCL's first contact time on the segment's motion up to t1, FCL alone (no cheap verdict first): in
    turns of at most MAX_TURN and spans of at most SPAN m, as the continuous check takes them."""
    from wheelplan.maps.collision import MAX_TURN, SPAN

    speed = math.hypot(*seg.twist[:2]) + abs(seg.twist[2]) * world._reach
    pieces = max(1, math.ceil(abs(seg.twist[2]) * t1 / MAX_TURN - 1e-12))
    n = pieces * max(1, math.ceil(speed * t1 / pieces / SPAN))
    for i in range(n):
        t = world._span_contact(seg, t1 * i / n, t1 * (i + 1) / n)
        if t is not None:
            return t
    return None


def world_poses(seg, ts):
    """Poses along a segment's constant twist at times ts, written out here."""
    x0, y0, th0 = seg.start
    vx, vy, w = seg.twist
    out = []
    for t in ts:
        if abs(w * t) > 1e-12:
            sx, cx = math.sin(w * t) / w, (1 - math.cos(w * t)) / w
        else:
            sx, cx = t, 0.0
        dx, dy = vx * sx - vy * cx, vy * sx + vx * cx
        out.append((x0 + math.cos(th0) * dx - math.sin(th0) * dy, y0 + math.sin(th0) * dx + math.cos(th0) * dy,
                    th0 + w * t))
    return np.array(out)


def test_the_cheap_verdict_by_hand():
    # a wall along y = 1.0; the 0.6 x 0.4 box drives along it, 3 cm or 5 mm from it (the margin: 1.25 cm)
    occ = np.zeros((40, 60), dtype=bool)
    occ[20:, :] = True
    world = CollisionWorld(maps.Map.from_grid(occ, 0.05), BOX)
    assert world._checks.margin == pytest.approx(0.0125)
    # 3 cm off: strides; 5 mm off for 0.5 m: conservative advancement proves it; for 2 m, it takes more than
    # PROOF_STEPS steps in a row, and 0.05 mm off is below PROOF_CLEARANCE: both left to FCL
    for gap, t1, verdict in ((0.03, 4.0, 0), (0.005, 1.0, 0), (0.005, 4.0, 2), (0.00005, 1.0, 2)):
        y = 1.0 - 0.2 - gap
        assert _verdict(world, 0.5, y, 0.0, 0.5, 0.0, 0.0, 0.0, t1) == verdict, (gap, t1)
        path = ReedsShepp(0.5).path((0.5, y, 0.0), (0.5 + 0.5 * t1, y, 0.0))
        # free either way, by FCL if need be (first_collision first: it does not check again what path_free passed)
        assert world.first_collision(path) is None and world.path_free(path)
        assert world.first_collision(path) is None
    assert _verdict(world, 0.5, 0.81, 0.0, 0.5, 0.0, 0.0, 0.0, 4.0) == 1  # 1 cm into the wall
    assert not world.path_free(ReedsShepp(0.5).path((0.5, 0.79, 0.0), (2.5, 0.81, 0.0)))


def test_non_finite_motions_are_never_free_and_never_crash():
    # a denormal speed once made a plan's segments last for ever: the motion's poses came out NaN, which passed
    # every bounds test as inside, and the heading bin int(NaN) read far outside the footprint's masks (a
    # segfault of the worker); a NaN pose is now in collision, and a motion that reaches one collides
    from wheelplan.maps.gridcheck import poses_free
    occ = np.zeros((30, 40), dtype=bool)
    occ[10:20, 15:25] = True
    world = CollisionWorld(maps.Map.from_grid(occ, 0.1), BOX)
    bad = np.array([(math.nan, 0.5, 0.0), (0.5, math.nan, 0.0), (0.5, 0.5, math.nan), (math.inf, 0.5, 0.0),
                    (0.5, 0.5, -math.inf), (0.5, 0.5, 0.3)])
    assert poses_free(bad, *world.grid).tolist() == [False] * 5 + [True]
    start = np.array([(0.5, 0.5, 0.0)])
    for twist, duration in [((1e-310, 0.0, 1e-310), math.inf), ((1.0, 0.0, 0.0), math.inf),
                            ((0.0, 0.0, 0.0), math.inf), ((math.nan, 0.0, 0.0), 1.0), ((1.0, 0.0, 0.0), math.nan)]:
        assert not world.segments_free(start, np.array([twist]), np.array([duration])), (twist, duration)
    assert world.segments_free(start, np.array([(0.5, 0.0, 0.0)]), np.array([1.0]))


def test_the_segments_last_proven_free_are_remembered_past_the_cap(monkeypatch):
    # certification skips the segments path_free has passed; a world past its cap forgets the older ones, not the
    # plan in hand's (forgetting them all made a long plan's certification check its whole path again)
    from wheelplan.maps import collision

    monkeypatch.setattr(collision, "PROVEN_CAP", 8)
    world = CollisionWorld(maps.Map.from_grid(np.zeros((30, 40), dtype=bool), 0.1), BOX)
    sf = ReedsShepp(0.5)
    paths = [sf.path((0.5, 0.5 + 0.1 * k, 0.0), (3.0, 1.0 + 0.05 * k, 0.5)) for k in range(12)]
    for p in paths:
        assert world.path_free(p)
    assert len(world._proven) <= 8
    assert all(collision._motion(s) in world._proven for s in paths[-1].segments)
    assert not any(collision._motion(s) in world._proven for s in paths[0].segments)
