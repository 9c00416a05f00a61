"""Collision checking of a footprint in a map with FCL (python-fcl): poses, and steering paths exactly.

The world is extruded to prisms of height 1 m about z = 0: grid maps as merged
rectangles (fcl.Box), polygon maps as triangles (fcl.Convex), both cut into
tiles of at most 2 m, and walls outside the bounds, so leaving the map is a
collision.  The footprint is an
fcl.Cylinder or convex prisms.

A steering segment is one constant body twist, and so one FCL motion: a
translation when it does not turn, else a screw about the fixed vertical axis
(an arc, a spin in place, an omni twist).  Known FCL behaviour shapes the
calls: a screw with zero rotation gives wrong times of contact (so a straight
is a translation), a turn of more than pi is taken the short way round (so
turns are split into quarter turns), GST_LIBCCD misses contacts (GST_INDEP is
used), BVH models under conservative advancement crash (only primitives and
convex prisms are used), and there is no continuous broad phase (candidates
come from the swept segment's bounding box).

On grid maps a conservative certificate comes first (maps.gridcheck.span_verdict),
so that FCL is asked only about motions that pass within about a centimetre of
an obstacle: a distance field proves stretches of the motion free where it
leaves room for the whole footprint, and the exact pose check of
maps.gridcheck, with the footprint grown by a quarter of a cell, proves the
rest free near each pose it clears.
"""

from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import dataclass

import fcl
import numba
import numpy as np
from scipy.ndimage import distance_transform_edt
import shapely

from wheelplan.maps.convert import rectangles
from wheelplan.maps.errors import MapFormatError
from wheelplan.maps.footprint import Footprint
from wheelplan.maps.gridcheck import (CLEAR_MARGIN, GridArgs, build_masks, first_hit, pack_pieces, poses_free, rect_buckets,
                            segments_verdict, spans_verdict)
from wheelplan.maps.gridcheck import clearances as grid_clearances
from wheelplan.maps.map import Map
from wheelplan.steering import Path
from wheelplan.steering.base import as_pose, as_poses
from wheelplan.steering.twist import twist_pose, twist_poses

_Z = 1.0  # prism height (m)
#: largest rotation of one FCL screw motion (rad)
MAX_TURN = 0.5 * math.pi
#: FCL's time-of-contact tolerance, as a fraction of one motion
TOC_ERR = 1e-6
#: longest distance (m) the footprint's fastest point moves in one FCL query
SPAN = 0.25
#: largest side (m) of one obstacle primitive: FCL's conservative advancement misses contacts
#: far from the centre of large boxes (measured: 16 of 200 approaches missed on a 20 m box, 0 on 2 m)
TILE = 2.0
#: side (m) of the buckets of the obstacle rectangles that the clearance looks through, nearest first
CLEARANCE_BUCKET = 1.0
#: thickness of the walls around the bounds (m), more than a span
WALL = 1.0
#: segments a world remembers that path_free has passed (then it forgets the older half)
PROVEN_CAP = 4096


def _tiles(x0: float, y0: float, x1: float, y1: float):
    """The rectangle cut into tiles of at most TILE x TILE."""
    nx, ny = max(1, math.ceil((x1 - x0) / TILE - 1e-9)), max(1, math.ceil((y1 - y0) / TILE - 1e-9))
    if nx == 1 and ny == 1:
        return [(float(x0), float(y0), float(x1), float(y1))]
    xs = [x0 + (x1 - x0) * i / nx for i in range(nx)] + [x1]
    ys = [y0 + (y1 - y0) * j / ny for j in range(ny)] + [y1]
    return [(xs[i], ys[j], xs[i + 1], ys[j + 1]) for i in range(nx) for j in range(ny)]


def _transform(x: float, y: float, th: float) -> fcl.Transform:
    h = 0.5 * th
    return fcl.Transform(np.array([math.cos(h), 0.0, 0.0, math.sin(h)]), np.array([x, y, 0.0]))


def _prism(points: np.ndarray) -> fcl.Convex:
    """A convex prism over a counter-clockwise convex polygon (K, 2)."""
    n = len(points)
    verts = np.vstack([np.column_stack([points, np.full(n, -_Z / 2)]), np.column_stack([points, np.full(n, _Z / 2)])])
    faces = [n, *range(n - 1, -1, -1), n, *range(n, 2 * n)]
    for i in range(n):
        j = (i + 1) % n
        faces += [4, i, j, n + j, n + i]
    return fcl.Convex(verts, n + 2, faces)


@dataclass(frozen=True)
class Contact:
    """The first contact along a path: segment index, fraction of that segment's duration, pose (x, y, theta)."""

    segment: int
    fraction: float
    pose: tuple[float, float, float]


class CollisionWorld:
    """A map and a footprint, ready for collision queries (poses in metres and radians, world frame)."""

    def __init__(self, map: Map, footprint: Footprint):
        self.map = map
        self.footprint = footprint
        self._ccd = fcl.ContinuousCollisionRequest(num_max_iterations=200, toc_err=TOC_ERR,
                                                   ccd_motion_type=fcl.CCDMotionType.CCDM_SCREW,
                                                   gjk_solver_type=fcl.GJKSolverType.GST_INDEP,
                                                   ccd_solver_type=fcl.CCDSolverType.CCDC_CONSERVATIVE_ADVANCEMENT)
        self._ccd_trans = fcl.ContinuousCollisionRequest(num_max_iterations=200, toc_err=TOC_ERR,
                                                         ccd_motion_type=fcl.CCDMotionType.CCDM_TRANS,
                                                         gjk_solver_type=fcl.GJKSolverType.GST_INDEP,
                                                         ccd_solver_type=fcl.CCDSolverType.CCDC_CONSERVATIVE_ADVANCEMENT)
        self._creq = fcl.CollisionRequest(gjk_solver_type=fcl.GJKSolverType.GST_INDEP)
        self._build_obstacles()
        if footprint.radius is not None:
            geoms = [fcl.Cylinder(footprint.radius, _Z)]
        else:
            geoms = [_prism(p) for p in footprint.pieces]
        self._robot = [fcl.CollisionObject(g, fcl.Transform()) for g in geoms]
        self._reach = footprint.circumscribed_radius
        self._bounds = np.array(map.bounds, dtype=np.float64)
        # the motions of segments path_free has passed, oldest first: certification skips them
        self._proven: dict = {}
        # the back end: the compiled exact checks of a grid map, or FCL and shapely on a polygon map
        self._checks = _GridChecks(self) if map.is_grid and not map.polygons else _PolygonChecks(self)

    # -- the world in FCL ------------------------------------------------------------------------

    @property
    def distance_field(self) -> np.ndarray | None:
        """Grid maps: :func:`clearance_field` of the map (m per cell, a lower bound); None for polygon maps."""
        return self._checks.field

    @property
    def grid(self) -> GridArgs | None:
        """Grid maps: the map and footprint as maps.gridcheck's compiled checks take them; None on polygon maps
        (whose checks are FCL's)."""
        return self._checks.grid

    def _build_obstacles(self):
        """The obstacles as tiles: bounding boxes now, FCL objects when a query first needs each one."""
        m = self.map
        specs, boxes = [], []  # spec: ("box", None) or ("prism", points)

        def add_box(x0, y0, x1, y1):
            for tile in _tiles(x0, y0, x1, y1):
                specs.append(None)
                boxes.append(tile)

        self._rects = rectangles(m) if m.is_grid else np.zeros((0, 4))
        for r in self._rects:
            add_box(*r)
        for poly in m.polygons:
            for tile in _tiles(*poly.bounds):
                part = poly.intersection(shapely.box(*tile))
                for piece in getattr(part, "geoms", [part]):
                    if piece.geom_type != "Polygon" or piece.area <= 0:
                        continue
                    for t in shapely.constrained_delaunay_triangles(piece).geoms:
                        if t.area > 0:
                            specs.append(np.asarray(shapely.geometry.polygon.orient(t).exterior.coords)[:-1])
                            boxes.append(t.bounds)
        # walls outside the bounds; a motion that starts inside cannot cross one unseen
        xmin, ymin, xmax, ymax = m.bounds
        t = WALL
        for wall in [(xmin - t, ymin - t, xmin, ymax + t), (xmax, ymin - t, xmax + t, ymax + t),
                     (xmin, ymin - t, xmax, ymin), (xmin, ymax, xmax, ymax + t)]:
            add_box(*wall)
        self._specs = specs
        self._boxes = np.array(boxes, dtype=np.float64).reshape(-1, 4)
        self._objects: dict[int, fcl.CollisionObject] = {}
        self._manager_ = None

    def _obstacle(self, i: int) -> fcl.CollisionObject:
        obj = self._objects.get(i)
        if obj is None:
            spec = self._specs[i]
            if spec is None:
                x0, y0, x1, y1 = self._boxes[i]
                obj = fcl.CollisionObject(fcl.Box(x1 - x0, y1 - y0, _Z),
                                          fcl.Transform(np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])))
            else:
                obj = fcl.CollisionObject(_prism(spec), fcl.Transform())
            self._objects[i] = obj
        return obj

    @property
    def _manager(self) -> fcl.DynamicAABBTreeCollisionManager:
        if self._manager_ is None:
            self._manager_ = fcl.DynamicAABBTreeCollisionManager()
            self._manager_.registerObjects([self._obstacle(i) for i in range(len(self._specs))])
            self._manager_.setup()
        return self._manager_

    # -- poses -----------------------------------------------------------------------------------

    def _inside(self, pose) -> bool:
        x, y, th = pose
        xmin, ymin, xmax, ymax = self.map.bounds
        if self.footprint.radius is not None:
            r = self.footprint.radius
            return xmin <= x - r and x + r <= xmax and ymin <= y - r and y + r <= ymax
        c, s = math.cos(th), math.sin(th)
        for piece in self.footprint.pieces:
            px, py = x + c * piece[:, 0] - s * piece[:, 1], y + s * piece[:, 0] + c * piece[:, 1]
            if px.min() < xmin or px.max() > xmax or py.min() < ymin or py.max() > ymax:
                return False
        return True

    def _fcl_free(self, pose) -> bool:
        if not self._inside(pose):
            return False
        tf = _transform(*pose)
        for obj in self._robot:
            obj.setTransform(tf)
            data = fcl.CollisionData(self._creq, fcl.CollisionResult())
            self._manager.collide(obj, data, fcl.defaultCollisionCallback)
            if data.result.is_collision:
                return False
        return True

    def is_free(self, pose) -> bool:
        """Whether the footprint at ``pose`` overlaps no obstacle and stays inside the bounds."""
        return bool(self.are_free(np.asarray([as_pose(pose)]))[0])

    def are_free(self, poses) -> np.ndarray:
        """(N,) bool for (N, 3) poses.  Grid maps use the exact numba check of maps.gridcheck, polygon maps FCL."""
        return self._checks.poses_free(as_poses(poses))

    def _start_free(self, pose) -> bool:
        return bool(self._checks.poses_free(np.array([as_pose(pose)]))[0])

    def is_free_fcl(self, pose) -> bool:
        """:meth:`is_free` by FCL alone, whatever the map (the reference the fast checks are tested against)."""
        return self._fcl_free(as_pose(pose))

    def clearance(self, pose) -> float:
        """Distance (m) from the footprint at ``pose`` to the nearest obstacle or the map's edge; 0 in collision.

        Exact: on grid maps by maps.gridcheck.clearances (the footprint's
        pieces, or its circle, against the merged obstacle rectangles), else
        with shapely (GEOS).  Not FCL's: its box-box distance was measured 8 mm
        off at 2.2 m on depot, and its broad-phase distance query sometimes
        returned a farther obstacle than the nearest.
        """
        return float(self.clearances(np.array([as_pose(pose)]))[0])

    def clearances(self, poses) -> np.ndarray:
        """(N,) :meth:`clearance` of each of the (N, 3) poses, in one vectorised pass."""
        q = as_poses(poses)
        out = np.zeros(len(q))
        free = np.flatnonzero(self.are_free(q)) if len(q) else np.zeros(0, np.int64)
        if len(free):
            out[free] = self._checks.clearances(q[free])
        return out

    # -- paths -----------------------------------------------------------------------------------

    def _pieces_of(self, seg):
        """(t0, t1) sub-intervals of a segment, each turning at most MAX_TURN."""
        n = max(1, math.ceil(abs(seg.angle) / MAX_TURN - 1e-12))
        return [(seg.duration * i / n, seg.duration * (i + 1) / n) for i in range(n)]

    def _span_verdicts(self, seg, t0, t1, n: int) -> np.ndarray | None:
        """The cheap verdict of each of the n equal spans of [t0, t1] of the segment (0 free, 1 colliding,
        2 unknown); None where the back end has none."""
        return self._checks.span_verdicts(seg, t0, t1, n)

    def _candidates(self, seg, t0, t1) -> np.ndarray:
        return boxes_near(*seg.start, *seg.twist, t0, t1, self._reach, self._boxes)

    def _piece_contact(self, seg, t0, t1, any_contact: bool = False) -> float | None:
        """Time of first contact in [t0, t1] (s from the segment's start), or None.

        The piece is cut into spans that move the footprint's fastest point at most
        SPAN metres; spans are taken in order, so the first contact found is the first.
        Those the cheap verdict proves free are skipped; with ``any_contact`` (the
        caller asks only whether there is one), a span it proves colliding ends the
        search at that span's start.
        """
        vx, vy, w = seg.twist
        speed = math.hypot(vx, vy) + abs(w) * self._reach
        n = max(1, math.ceil(speed * (t1 - t0) / SPAN))
        verdict = self._span_verdicts(seg, t0, t1, n)
        for i in range(n):
            if verdict is not None and verdict[i] == 0:
                continue
            a, b = t0 + (t1 - t0) * i / n, t0 + (t1 - t0) * (i + 1) / n
            if any_contact and verdict is not None and verdict[i] == 1:
                return a
            t = self._span_contact(seg, a, b)
            if t is not None:
                return t
        return None

    def _span_contact(self, seg, t0, t1) -> float | None:
        """FCL's time of first contact in the span [t0, t1], or None."""
        cand = self._candidates(seg, t0, t1)
        if not len(cand):
            return None
        p0 = twist_pose(*seg.start, *seg.twist, t0)
        p1 = twist_pose(*seg.start, *seg.twist, t1)
        turning = abs(seg.twist[2]) * (t1 - t0) > 1e-12
        req = self._ccd if turning else self._ccd_trans
        tf0, tf1 = _transform(*p0), _transform(*p1)
        best = math.inf
        for robot in self._robot:
            for i in cand:
                robot.setTransform(tf0)
                res = fcl.ContinuousCollisionResult()
                obstacle = self._obstacle(i)
                fcl.continuousCollide(robot, tf1, obstacle, obstacle.getTransform(), req, res)
                if res.is_collide:
                    best = min(best, res.time_of_contact)
                    if best == 0.0:
                        break
        return None if best == math.inf else t0 + best * (t1 - t0)

    def _segment_contact(self, seg, stop_at_first_sample: bool) -> float | None:
        """Time of the segment's first contact, or None.  Its callers have taken out the segments the cheap
        verdict proves free (the back end's ``verdicts``)."""
        t_hit = self._checks.first_sampled_hit(seg)
        if t_hit is not None and stop_at_first_sample:
            return t_hit
        horizon = seg.duration if t_hit is None else t_hit
        for t0, t1 in self._pieces_of(seg):
            if t0 >= horizon:
                break
            t = self._piece_contact(seg, t0, min(t1, horizon))
            if t is not None:
                return t
        return t_hit  # the contact lies at the sampled hit itself (FCL found none before it)

    def first_collision(self, path: Path) -> Contact | None:
        """The first contact along the path by exact continuous collision, or None if it is free.

        A segment that :meth:`path_free` has passed already (a plan's joins, checked before they were
        taken) is not checked again: it is the same check of the same motion.
        """
        if not self._start_free(path.start):
            return Contact(0 if path.segments else -1, 0.0, tuple(path.start))
        todo = [k for k, seg in enumerate(path.segments) if _motion(seg) not in self._proven]
        segs = [path.segments[k] for k in todo]
        verdict = self._checks.verdicts(np.array([s.start for s in segs]), np.array([s.twist for s in segs]),
                                        np.array([s.duration for s in segs])) if segs else ()
        for i, (k, seg) in enumerate(zip(todo, segs)):
            if verdict[i] == 0:
                continue  # certified free
            t = self._segment_contact(seg, stop_at_first_sample=False)
            if t is not None:
                frac = t / seg.duration if seg.duration > 0 else 0.0
                return Contact(k, frac, tuple(twist_pose(*seg.start, *seg.twist, t)))
        return None

    def path_free(self, path: Path) -> bool:
        """Whether every segment of the path is collision-free, by exact continuous collision."""
        segs = path.segments
        if not segs:
            return self._start_free(path.start)
        free = self.segments_free(np.array([s.start for s in segs]), np.array([s.twist for s in segs]),
                                  np.array([s.duration for s in segs]))
        if free:
            for motion in map(_motion, segs):
                self._proven.pop(motion, None)
                self._proven[motion] = True  # the most recent last
            if len(self._proven) > PROVEN_CAP:  # the older half forgotten: the plan in hand's are the recent ones
                for motion in list(itertools.islice(self._proven, len(self._proven) - PROVEN_CAP // 2)):
                    del self._proven[motion]
        return free

    def segments_free(self, starts: np.ndarray, twists: np.ndarray, durations: np.ndarray) -> bool:
        """path_free for a path given as arrays: segment starts (K, 3), body twists (K, 3), durations (K,)."""
        if not len(durations):
            return True
        if not self._start_free(starts[0]):
            return False
        verdict = self._checks.verdicts(starts, twists, durations)
        if (verdict == 1).any():
            return False
        # the rest only the continuous check can tell
        for k in np.flatnonzero(verdict == 2):
            seg = _segment(starts[k], twists[k], durations[k])
            if any(self._piece_contact(seg, t0, t1, any_contact=True) is not None for t0, t1 in self._pieces_of(seg)):
                return False
        return True


class _GridChecks:
    """The back end of a grid map: maps.gridcheck's compiled exact checks, on the distance field, the
    footprint's pieces and its per-heading cell masks (made here once; a zygote's forks inherit them)."""

    def __init__(self, world: CollisionWorld):
        m, fp = world.map, world.footprint
        masks, mcounts = build_masks(fp, m.resolution)
        self.margin = CLEAR_MARGIN * m.resolution
        self.cmasks, self.cmcounts = build_masks(fp, m.resolution, margin=self.margin)
        pieces, counts = pack_pieces(fp)
        self.grid = GridArgs(m.occupied, m.resolution, m.origin[0], m.origin[1], world._bounds, pieces, counts,
                             -1.0 if fp.radius is None else fp.radius, masks, mcounts)
        self.field = clearance_field(m)
        self.reach = world._reach
        x0, y0, x1, y1 = world._bounds
        size = max(CLEARANCE_BUCKET, m.resolution)
        nbx, nby = max(1, math.ceil((x1 - x0) / size)), max(1, math.ceil((y1 - y0) / size))
        rects = np.ascontiguousarray(world._rects, dtype=np.float64).reshape(-1, 4)
        ptr, idx = rect_buckets(rects, float(x0), float(y0), size, nbx, nby)
        self.buckets = (rects, ptr, idx, float(x0), float(y0), size, nbx, nby)

    def poses_free(self, q: np.ndarray) -> np.ndarray:
        return poses_free(q, *self.grid)

    def clearances(self, q: np.ndarray) -> np.ndarray:
        """Of free poses: exact, against the obstacle rectangles looked up in buckets, nearest first."""
        g = self.grid
        return grid_clearances(q, *self.buckets, g.bounds, g.pieces, g.counts, g.radius, self.reach)

    def verdicts(self, starts: np.ndarray, twists: np.ndarray, durations: np.ndarray) -> np.ndarray:
        """maps.gridcheck.segments_verdict of the segments (0 free, 1 colliding, 2 unknown)."""
        g = self.grid
        return segments_verdict(starts, twists, durations, self.reach, self.field, g.res, g.ox, g.oy, g.bounds,
                                g.occ, g.pieces, g.counts, g.radius, g.masks, g.mcounts, self.margin, self.cmasks,
                                self.cmcounts)

    def span_verdicts(self, seg, t0: float, t1: float, n: int) -> np.ndarray:
        g = self.grid
        return spans_verdict(*seg.start, *seg.twist, t0, t1, n, self.reach, self.field, g.res, g.ox, g.oy, g.bounds,
                             g.occ, g.pieces, g.counts, g.radius, g.masks, g.mcounts, self.margin, self.cmasks,
                             self.cmcounts)

    def first_sampled_hit(self, seg) -> float | None:
        """The time of the first sampled pose in collision by the exact pose check, or None.

        Samples are half a cell of the fastest footprint point's travel apart.  A
        sample in collision proves the segment collides and bounds the first
        contact from above; free samples prove nothing, so the spans stay to check.
        """
        vx, vy, w = seg.twist
        speed = math.hypot(vx, vy) + abs(w) * self.reach
        n = max(2, math.ceil(speed * seg.duration / (0.5 * self.grid.res)) + 1)
        ts = np.linspace(0.0, seg.duration, n)
        i = first_hit(twist_poses(*seg.start, vx, vy, w, ts), *self.grid)
        return float(ts[i]) if i >= 0 else None


class _PolygonChecks:
    """The back end of a polygon map: FCL for poses, shapely (GEOS) for clearances, no cheap verdicts (every
    motion goes to FCL's continuous check)."""

    grid = None
    field = None

    def __init__(self, world: CollisionWorld):
        self.world = world
        self.shapes = None  # made when a clearance is first asked for

    def poses_free(self, q: np.ndarray) -> np.ndarray:
        return np.array([self.world._fcl_free(p) for p in q], dtype=bool)

    def clearances(self, q: np.ndarray) -> np.ndarray:
        """Of free poses: shapely's distance to the nearest obstacle and to the map's edge."""
        w = self.world
        if self.shapes is None:
            geoms = list(shapely.box(*w._rects.T)) if len(w._rects) else []
            geoms += list(w.map.polygons)
            self.shapes = shapely.STRtree(np.array(geoms, dtype=object)) if geoms else False
            self.edge = shapely.box(*w.map.bounds).exterior
        fps = w.footprint.at_many(q)
        d = shapely.distance(fps, self.edge)
        if self.shapes is not False:
            (i, _), near = self.shapes.query_nearest(fps, return_distance=True, all_matches=False)
            d[i] = np.minimum(d[i], near)
        return d

    def verdicts(self, starts: np.ndarray, twists: np.ndarray, durations: np.ndarray) -> np.ndarray:
        return np.full(len(durations), 2, dtype=np.int64)  # unknown: only the continuous check can tell

    def span_verdicts(self, seg, t0: float, t1: float, n: int) -> None:
        return None

    def first_sampled_hit(self, seg) -> None:
        return None


@numba.njit(cache=True)
def boxes_near(x, y, th, vx, vy, w, t0, t1, reach, boxes) -> np.ndarray:
    """Indices of the (N, 4) boxes (x0, y0, x1, y1) that the footprint may meet along the twist from time t0
    to t1: those overlapping the bounding box of 5 poses along it, grown by the reach and by half the most
    any footprint point moves between two of them."""
    n = 5
    speed = math.hypot(vx, vy) + abs(w) * reach
    pad = reach + 0.5 * speed * (t1 - t0) / (n - 1) + 1e-6
    lox, loy, hix, hiy = math.inf, math.inf, -math.inf, -math.inf
    for i in range(n):
        px, py, _ = twist_pose(x, y, th, vx, vy, w, t0 + (t1 - t0) * i / (n - 1))
        lox, loy, hix, hiy = min(lox, px), min(loy, py), max(hix, px), max(hiy, py)
    lox, loy, hix, hiy = lox - pad, loy - pad, hix + pad, hiy + pad
    out = np.empty(boxes.shape[0], np.int64)
    k = 0
    for j in range(boxes.shape[0]):
        if boxes[j, 0] <= hix and boxes[j, 2] >= lox and boxes[j, 1] <= hiy and boxes[j, 3] >= loy:
            out[k] = j
            k += 1
    return out[:k]


def _motion(seg) -> tuple:
    # what the continuous check of a segment depends on
    return seg.start, seg.twist, seg.duration


def _segment(start, twist, duration):
    """A Segment for the continuous check, from arrays (its kind and length do not matter there)."""
    from wheelplan.steering import Segment

    x, y, th = (float(v) for v in start)
    vx, vy, w = (float(v) for v in twist)
    d = float(duration)
    return Segment("twist", 1, math.hypot(vx, vy) * d, w * d, d, (x, y, th), twist_pose(x, y, th, vx, vy, w, d), (vx, vy, w))


def warm_up() -> None:
    """Load (or compile) the kernels of the continuous check, which a plan's process would otherwise load on
    its first motion close to an obstacle: the spans' verdicts and candidates, and the sampled poses the
    certification looks at first (their first load took 0.65 s of a plan on tb3_sandbox, in a fresh cache)."""
    world = CollisionWorld(Map.from_grid(np.zeros((20, 20), dtype=bool), 0.1), Footprint.box(0.2, 0.1))
    seg = _segment(np.array([1.0, 1.0, 0.0]), np.array([0.5, 0.0, 0.5]), 1.0)
    world._span_verdicts(seg, 0.0, 1.0, 2)
    world._candidates(seg, 0.0, 1.0)
    world._checks.first_sampled_hit(seg)


def world_key(m: Map, footprint: Footprint) -> str:
    """A digest of all a CollisionWorld is built from: the map's bounds, grid and polygons, and the footprint."""
    h = hashlib.blake2b(digest_size=16)
    h.update(repr((tuple(m.bounds), m.resolution, m.origin, None if m.occupied is None else m.occupied.shape)).encode())
    if m.occupied is not None:
        h.update(np.packbits(m.occupied).tobytes())
    for p in m.polygons:
        h.update(p.wkb)
    h.update(footprint.key())
    return h.hexdigest()


def clearance_field(m: Map) -> np.ndarray:
    """(H, W): per cell, a lower bound (m) on the distance from any of its points to the nearest occupied cell.

    The Euclidean distance transform gives centre-to-centre distances; a point
    is within half a diagonal of its cell's centre and a cell's points within
    half a diagonal of the occupied centre, hence the sqrt(2) cells taken off.
    """
    if not m.occupied.any():
        return np.full(m.occupied.shape, np.inf)
    return distance_transform_edt(~m.occupied) * m.resolution - math.sqrt(2.0) * m.resolution


__all__ = ["CollisionWorld", "Contact", "MapFormatError", "world_key"]
