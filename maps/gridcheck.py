"""Fast exact footprint-vs-grid checks in numba, for grid maps.

A pose collides when the footprint (a circle or convex pieces) overlaps an
occupied cell square or leaves the bounds.  For each heading bin a mask lists
the cell offsets the footprint can reach from anywhere in the pose's cell at
any heading in the bin (cells grown by the cell's half diagonal plus how far
the bin's rotation moves the footprint's farthest point, tested against the
footprint at the bin's centre heading); only occupied cells of the
mask are tested, each by an exact separating-axis test.  Contacts closer than
TOUCH (m) count as collisions, so this check errs towards 'collision'.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from wheelplan.maps.errors import FootprintTooLarge
from wheelplan.steering.twist import twist_pose


class GridArgs(NamedTuple):
    """One grid map and footprint as the pose checks here take them, in their order (``*args``): the occupancy
    (H, W) bool, row 0 the lowest y; the resolution (m); the origin (m); the bounds (xmin, ymin, xmax, ymax;
    m); the footprint's convex pieces and their vertex counts (:func:`pack_pieces`); its radius (m) when it
    is a circle, else -1; the per-heading masks of cells it can reach and their counts (:func:`build_masks`)."""

    occ: np.ndarray
    res: float
    ox: float
    oy: float
    bounds: np.ndarray
    pieces: np.ndarray
    counts: np.ndarray
    radius: float
    masks: np.ndarray
    mcounts: np.ndarray

TOUCH = 1e-9
HEADING_BINS = 64
#: the sampled certificate's margin, in cells: its samples are half a cell of the fastest footprint point's
#: travel apart, so no point of the footprint between two of them is farther than this from where it is
#: at the nearer one
CLEAR_MARGIN = 0.25
#: the least clearance (m) by which the walk of :func:`span_verdict` proves a motion free: a motion that comes
#: nearer an obstacle without touching it, far below any tolerance of FCL's, is left to the continuous check
PROOF_CLEARANCE = 1e-4
#: steps of that walk's conservative advancement in a row, at most (a motion sliding along a wall a fraction of
#: a millimetre off would take thousands; the continuous check takes a few calls)
PROOF_STEPS = 256


_MASKS: dict = {}


#: the most cell offsets a footprint's masks may hold, over all heading bins (16 bytes each: 256 MB; a footprint
#: up to about 12 m across at 0.025 m cells, 50 m at 0.1 m); a larger one is FootprintTooLarge, refused before
#: any of the work
MAX_MASK_ENTRIES = 16_000_000


def check_footprint(footprint, resolution: float, bins: int = HEADING_BINS) -> None:
    """FootprintTooLarge unless the footprint's masks at ``resolution`` stay within MAX_MASK_ENTRIES."""
    reach = math.ceil(footprint.circumscribed_radius / resolution) + 2
    n = (1 if footprint.radius is not None else bins) * (2 * reach + 1) ** 2
    if n > MAX_MASK_ENTRIES:
        most = resolution * (math.sqrt(MAX_MASK_ENTRIES / (1 if footprint.radius is not None else bins)) - 5)
        raise FootprintTooLarge(f"a footprint {2 * footprint.circumscribed_radius:.3g} m across is too large for "
                                f"{resolution:g} m cells: at most {most:.3g} m across at this resolution "
                                f"(use a coarser map for a larger robot)")


def build_masks(footprint, resolution: float, bins: int = HEADING_BINS,
                margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(bins, M, 2) int cell offsets (d_row, d_col) per heading bin, padded, and (bins,) counts: the cells
    within ``margin`` (m) of the footprint (see the module text); FootprintTooLarge (check_footprint) first.

    Cached per footprint shape, resolution and margin: a process builds them once.
    """
    check_footprint(footprint, resolution, bins)
    key = (footprint.radius, footprint.shape.wkb, float(resolution), bins, float(margin))
    if key not in _MASKS:
        _MASKS[key] = _build_masks(footprint, resolution, bins, margin)
    return _MASKS[key]


def _build_masks(footprint, resolution: float, bins: int, margin: float) -> tuple[np.ndarray, np.ndarray]:
    if footprint.radius is not None:
        bins = 1
    half = math.pi / bins
    e = (resolution * math.sqrt(0.5) + footprint.circumscribed_radius * (0.0 if footprint.radius is not None else half)
         + margin + 1e-9)
    reach = int(math.ceil((footprint.circumscribed_radius + e) / resolution)) + 1
    pieces, counts = pack_pieces(footprint)
    radius = -1.0 if footprint.radius is None else footprint.radius
    masks = [_mask(pieces, counts, radius, -math.pi + (k + 0.5) * 2 * half, resolution, e, reach) for k in range(bins)]
    m = max(len(x) for x in masks)
    out = np.zeros((len(masks), m, 2), dtype=np.int64)
    n = np.array([len(x) for x in masks], dtype=np.int64)
    for k, x in enumerate(masks):
        out[k, :len(x)] = x
    return out, n


@numba.njit(cache=True)
def _mask(pieces, counts, radius, th, res, e, reach) -> np.ndarray:
    """Cell offsets whose square, grown by e on every side (a superset of the square's e-neighbourhood),
    meets the footprint placed at heading th with its reference point at the centre of cell (0, 0);
    nearest cells first."""
    c, s = math.cos(th), math.sin(th)
    npieces = pieces.shape[0]
    px = np.empty((npieces, pieces.shape[1]))
    py = np.empty((npieces, pieces.shape[1]))
    for p in range(npieces):
        for v in range(counts[p]):
            px[p, v] = 0.5 * res + c * pieces[p, v, 0] - s * pieces[p, v, 1]
            py[p, v] = 0.5 * res + s * pieces[p, v, 0] + c * pieces[p, v, 1]
    side = 2 * reach + 1
    out = np.empty((side * side, 2), dtype=np.int64)
    dist = np.empty(side * side)
    n = 0
    for dr in range(-reach, reach + 1):
        for dc in range(-reach, reach + 1):
            x0, y0 = dc * res - e, dr * res - e
            x1, y1 = (dc + 1) * res + e, (dr + 1) * res + e
            hit = False
            if radius > 0.0:
                cx, cy = 0.5 * res, 0.5 * res
                dx = max(x0 - cx, 0.0, cx - x1)
                dy = max(y0 - cy, 0.0, cy - y1)
                hit = dx * dx + dy * dy <= radius * radius
            else:
                for p in range(npieces):
                    if _poly_hits_box(px[p], py[p], counts[p], x0, y0, x1, y1):
                        hit = True
                        break
            if hit:
                out[n, 0], out[n, 1] = dr, dc
                dist[n] = math.hypot(dr + 0.5, dc + 0.5)
                n += 1
    order = np.argsort(dist[:n], kind="mergesort")
    return out[:n][order]


def pack_pieces(footprint) -> tuple[np.ndarray, np.ndarray]:
    """(P, V, 2) vertices of the convex pieces (counter-clockwise, padded) and (P,) vertex counts."""
    if not footprint.pieces:
        return np.zeros((0, 3, 2)), np.zeros(0, dtype=np.int64)
    v = max(len(p) for p in footprint.pieces)
    out = np.zeros((len(footprint.pieces), v, 2))
    n = np.array([len(p) for p in footprint.pieces], dtype=np.int64)
    for i, p in enumerate(footprint.pieces):
        out[i, :len(p)] = p
    return out, n


@numba.njit(cache=True)
def _poly_hits_box(px, py, n, x0, y0, x1, y1) -> bool:
    # separating axes: the box's x and y, then the polygon's edge normals
    if px[:n].max() < x0 - TOUCH or px[:n].min() > x1 + TOUCH or py[:n].max() < y0 - TOUCH or py[:n].min() > y1 + TOUCH:
        return False
    for i in range(n):
        j = (i + 1) % n
        nx, ny = py[j] - py[i], px[i] - px[j]  # outward normal of a counter-clockwise edge
        ln = math.hypot(nx, ny)
        if ln == 0.0:
            continue
        nx, ny = nx / ln, ny / ln
        edge = nx * px[i] + ny * py[i]
        lo = min(nx * x0 + ny * y0, nx * x1 + ny * y0, nx * x0 + ny * y1, nx * x1 + ny * y1)
        if lo > edge + TOUCH:
            return False
    return True


@numba.njit(cache=True, inline="always")
def _footprint_at(x, y, th, pieces, counts):
    """(th wrapped to [-pi, pi), and the vertices px, py of the footprint's pieces with its reference point at
    (x, y) and heading th)."""
    th = (th + math.pi) % (2.0 * math.pi) - math.pi
    c, s = math.cos(th), math.sin(th)
    px = np.empty((pieces.shape[0], pieces.shape[1]))
    py = np.empty((pieces.shape[0], pieces.shape[1]))
    for p in range(pieces.shape[0]):
        for v in range(counts[p]):
            px[p, v] = x + c * pieces[p, v, 0] - s * pieces[p, v, 1]
            py[p, v] = y + s * pieces[p, v, 0] + c * pieces[p, v, 1]
    return th, px, py


@numba.njit(cache=True, inline="always")
def _cell_bin(x, y, th, ox, oy, res, bins):
    """The cell (row, column) holding the point (x, y) and the heading bin of the masks (build_masks) that
    holds heading th (rad, in [-pi, pi))."""
    k = 0 if bins == 1 else min(max(int((th + math.pi) / (2.0 * math.pi) * bins), 0), bins - 1)
    return int(math.floor((y - oy) / res)), int(math.floor((x - ox) / res)), k


@numba.njit(cache=True, inline="always")
def pose_clear(x, y, th, margin, occ, res, ox, oy, bx0, by0, bx1, by1, pieces, counts, radius, masks, mcounts, bins):
    """Whether the footprint at the world pose (x, y, th), grown by ``margin`` (m), stays inside the bounds
    and meets no occupied cell (conservative for margin > 0: each cell is grown by the margin as a square;
    exact for 0).  ``masks`` must be built for at least this margin."""
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)):
        return False  # NaN passes every bounds test below as "inside", and int(NaN) indexes far outside the masks
    h, w = occ.shape
    npieces = pieces.shape[0]
    th, px, py = _footprint_at(x, y, th, pieces, counts)
    if radius > 0.0:
        rm = radius + margin
        if x - rm < bx0 or x + rm > bx1 or y - rm < by0 or y + rm > by1:
            return False
    else:
        for p in range(npieces):
            for v in range(counts[p]):
                X, Y = px[p, v], py[p, v]
                if X - margin < bx0 or X + margin > bx1 or Y - margin < by0 or Y + margin > by1:
                    return False
    row, col, k = _cell_bin(x, y, th, ox, oy, res, bins)
    for m in range(mcounts[k]):
        r, cc = row + masks[k, m, 0], col + masks[k, m, 1]
        if r < 0 or r >= h or cc < 0 or cc >= w or not occ[r, cc]:
            continue
        x0, y0 = ox + cc * res - margin, oy + r * res - margin
        x1, y1 = x0 + res + 2.0 * margin, y0 + res + 2.0 * margin
        if radius > 0.0:
            dx = max(x0 - x, 0.0, x - x1)
            dy = max(y0 - y, 0.0, y - y1)
            if dx * dx + dy * dy <= (radius + TOUCH) ** 2:
                return False
        else:
            for p in range(npieces):
                if _poly_hits_box(px[p], py[p], counts[p], x0, y0, x1, y1):
                    return False
    return True


@numba.njit(cache=True)
def pose_free(x, y, th, occ, res, ox, oy, bx0, by0, bx1, by1, pieces, counts, radius, masks, mcounts, bins):
    """Whether the footprint at the world pose (x, y, th) is inside the bounds and meets no occupied cell:
    the exact check behind :func:`poses_free`, for one pose (arguments as :class:`GridArgs` holds them)."""
    return pose_clear(x, y, th, 0.0, occ, res, ox, oy, bx0, by0, bx1, by1, pieces, counts, radius, masks, mcounts,
                      bins)


@numba.njit(cache=True)
def pose_clearance(x, y, th, cap, occ, res, ox, oy, bx0, by0, bx1, by1, pieces, counts, radius, masks, mcounts,
                   bins) -> float:
    """The distance (m) from the footprint at the world pose (x, y, th) to the nearest occupied cell square or
    the edge of the bounds, or ``cap`` when that is more (``masks`` built for a margin of at least cap, so
    every cell nearer than cap is in them); -1 when the footprint overlaps one or leaves the bounds (touching,
    within TOUCH, counts as overlapping, as in :func:`pose_free`)."""
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)):
        return -1.0
    h, w = occ.shape
    npieces = pieces.shape[0]
    th, px, py = _footprint_at(x, y, th, pieces, counts)
    best = cap
    if radius > 0.0:
        best = min(best, x - bx0 - radius, bx1 - x - radius, y - by0 - radius, by1 - y - radius)
    else:
        for p in range(npieces):
            for v in range(counts[p]):  # a convex piece is nearest the edge at a vertex
                best = min(best, px[p, v] - bx0, bx1 - px[p, v], py[p, v] - by0, by1 - py[p, v])
    if best <= TOUCH:
        return -1.0
    row, col, k = _cell_bin(x, y, th, ox, oy, res, bins)
    for m in range(mcounts[k]):
        r, cc = row + masks[k, m, 0], col + masks[k, m, 1]
        if r < 0 or r >= h or cc < 0 or cc >= w or not occ[r, cc]:
            continue
        x0, y0 = ox + cc * res, oy + r * res
        x1, y1 = x0 + res, y0 + res
        if radius > 0.0:
            d = _point_rect(x, y, x0, y0, x1, y1) - radius
        else:
            d = math.inf
            for p in range(npieces):
                if _poly_hits_box(px[p], py[p], counts[p], x0, y0, x1, y1):
                    return -1.0
                d = min(d, _polygon_rect(px[p], py[p], counts[p], x0, y0, x1, y1))
        if d <= TOUCH:
            return -1.0
        best = min(best, d)
    return best


@numba.njit(cache=True)
def first_hit(poses, occ, res, ox, oy, bounds, pieces, counts, radius, masks, mcounts) -> int:
    """Index of the first pose (N, 3) in collision, or -1."""
    bins = masks.shape[0]
    for i in range(poses.shape[0]):
        if not pose_free(poses[i, 0], poses[i, 1], poses[i, 2], occ, res, ox, oy,
                          bounds[0], bounds[1], bounds[2], bounds[3], pieces, counts, radius, masks, mcounts, bins):
            return i
    return -1


@numba.njit(cache=True)
def poses_free(poses, occ, res, ox, oy, bounds, pieces, counts, radius, masks, mcounts) -> np.ndarray:
    """(N,) bool: whether each pose (N, 3) is collision-free."""
    out = np.empty(poses.shape[0], dtype=np.bool_)
    bins = masks.shape[0]
    for i in range(poses.shape[0]):
        out[i] = pose_free(poses[i, 0], poses[i, 1], poses[i, 2], occ, res, ox, oy,
                            bounds[0], bounds[1], bounds[2], bounds[3], pieces, counts, radius, masks, mcounts, bins)
    return out


@numba.njit(cache=True)
def span_verdict(x, y, th, vx, vy, w, t0, t1, reach, dist, res, ox, oy, bounds, occ, pieces, counts, radius, masks,
                 mcounts, margin, cmasks, cmcounts) -> int:
    """What the cheap checks can tell of the footprint's motion along the body twist (vx, vy, w) from time t0
    to t1 after pose (x, y, th): 0 free, 1 colliding, 2 unknown (only the continuous check can tell).

    The motion is walked from t0, each step proving the footprint free up to a later time: where ``dist``
    (per cell, a lower bound on the distance from any of its points to an obstacle) leaves ``room`` beyond
    the footprint's ``reach`` about its reference point, up to room / speed later (no footprint point moves
    faster than speed = |v| + |w| reach), so open space is crossed in long strides; elsewhere by a pose
    whose footprint, grown by ``margin`` (m; :func:`pose_clear`, ``cmasks`` built for it), meets nothing,
    which proves it free margin / speed either side; and where a grown pose meets an obstacle, by
    conservative advancement: the footprint's exact clearance c (:func:`pose_clearance`) proves the motion
    free c / speed on.  Only where the footprint comes within PROOF_CLEARANCE of an obstacle (or the
    advancement takes PROOF_STEPS steps in a row) is a pose checked exactly (``masks``): in collision, the
    motion collides (1); if not, it is unknown (2), and the walk goes on in steps of twice the margin
    looking for a colliding pose.  The end pose is checked first, the likeliest place for a contact.
    """
    speed = math.hypot(vx, vy) + abs(w) * reach
    bins = masks.shape[0]
    cbins = cmasks.shape[0]
    h, wd = dist.shape
    px, py, pt = twist_pose(x, y, th, vx, vy, w, t1)
    if not pose_free(px, py, pt, occ, res, ox, oy, bounds[0], bounds[1], bounds[2], bounds[3], pieces, counts, radius,
                     masks, mcounts, bins):
        return 1
    if speed * (t1 - t0) <= 1e-12:  # no motion: the end pose was the whole of it
        return 0
    step = margin / speed  # the time either side of a pose clear by the margin that it proves free
    out = 0
    t = t0  # the motion is proven free (or, once out == 2, looked at) up to t
    while t < t1:
        px, py, pt = twist_pose(x, y, th, vx, vy, w, t)
        r = int(math.floor((py - oy) / res))
        c = int(math.floor((px - ox) / res))
        if out == 0 and 0 <= r < h and 0 <= c < wd:
            room = min(dist[r, c], px - bounds[0], bounds[2] - px, py - bounds[1], bounds[3] - py) - reach
            if room > margin:
                t += room / speed
                continue
        s = min(t + step, t1)
        qx, qy, qt = twist_pose(x, y, th, vx, vy, w, s)
        if out == 0 and pose_clear(qx, qy, qt, margin, occ, res, ox, oy, bounds[0], bounds[1], bounds[2], bounds[3],
                                   pieces, counts, radius, cmasks, cmcounts, cbins):
            t = s + step
            continue
        if out == 0:
            # conservative advancement from t: the footprint there, clear by clr, stays clear until its fastest
            # point has moved clr, so the motion is free until then (back to the strides once clr reaches the margin)
            proven = False  # up to t1, or up to where the strides may take over again
            for _ in range(PROOF_STEPS):
                clr = pose_clearance(px, py, pt, margin, occ, res, ox, oy, bounds[0], bounds[1], bounds[2], bounds[3],
                                     pieces, counts, radius, cmasks, cmcounts, cbins)
                if clr < 0.0:
                    return 1
                if clr <= PROOF_CLEARANCE:
                    break
                t += (clr - 0.5 * PROOF_CLEARANCE) / speed
                if clr >= margin or t >= t1:
                    proven = True
                    break
                px, py, pt = twist_pose(x, y, th, vx, vy, w, t)
            if proven:
                continue
            s = min(t + step, t1)
            qx, qy, qt = twist_pose(x, y, th, vx, vy, w, s)
        px, py, pt = qx, qy, qt
        if not pose_free(px, py, pt, occ, res, ox, oy, bounds[0], bounds[1], bounds[2], bounds[3], pieces, counts,
                         radius, masks, mcounts, bins):
            return 1
        out = 2
        t = s + step
    return out


@numba.njit(cache=True)
def spans_verdict(x, y, th, vx, vy, w, t0, t1, n, reach, dist, res, ox, oy, bounds, occ, pieces, counts, radius, masks,
                  mcounts, margin, cmasks, cmcounts) -> np.ndarray:
    """(n,) :func:`span_verdict` of each of the n equal spans of [t0, t1] (arguments as span_verdict's)."""
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        out[i] = span_verdict(x, y, th, vx, vy, w, t0 + (t1 - t0) * i / n, t0 + (t1 - t0) * (i + 1) / n, reach, dist,
                              res, ox, oy, bounds, occ, pieces, counts, radius, masks, mcounts, margin, cmasks,
                              cmcounts)
    return out


@numba.njit(cache=True)
def segments_verdict(starts, twists, durations, reach, dist, res, ox, oy, bounds,
                     occ, pieces, counts, radius, masks, mcounts, margin, cmasks, cmcounts) -> np.ndarray:
    """:func:`span_verdict` of each segment of a path (starts (K, 3), body twists (K, 3), durations (K,)),
    stopping at the first that collides (1); the rest stay 2."""
    out = np.full(starts.shape[0], 2, dtype=np.int64)
    for k in range(starts.shape[0]):
        out[k] = span_verdict(starts[k, 0], starts[k, 1], starts[k, 2], twists[k, 0], twists[k, 1], twists[k, 2],
                              0.0, durations[k], reach, dist, res, ox, oy, bounds, occ, pieces, counts, radius,
                              masks, mcounts, margin, cmasks, cmcounts)
        if out[k] == 1:
            return out
    return out


# ---- clearance: exact distances from the footprint to the obstacle rectangles and the bounds -------------

@numba.njit(cache=True)
def rect_buckets(rects, x0, y0, size, nbx, nby):
    """A bucket index of the (R, 4) rectangles (x0, y0, x1, y1): buckets of ``size`` m from (x0, y0), nbx
    to a row; bucket b holds idx[ptr[b]:ptr[b + 1]], every rectangle that overlaps it."""
    span = np.empty((rects.shape[0], 4), np.int64)  # per rectangle, its first and last bucket column and row
    ptr = np.zeros(nbx * nby + 1, np.int64)
    for j in range(rects.shape[0]):
        span[j, 0] = min(max(int(math.floor((rects[j, 0] - x0) / size)), 0), nbx - 1)
        span[j, 1] = min(max(int(math.floor((rects[j, 2] - x0) / size)), 0), nbx - 1)
        span[j, 2] = min(max(int(math.floor((rects[j, 1] - y0) / size)), 0), nby - 1)
        span[j, 3] = min(max(int(math.floor((rects[j, 3] - y0) / size)), 0), nby - 1)
        for k in range(span[j, 2], span[j, 3] + 1):
            for i in range(span[j, 0], span[j, 1] + 1):
                ptr[k * nbx + i + 1] += 1
    for b in range(nbx * nby):
        ptr[b + 1] += ptr[b]
    idx = np.empty(ptr[-1], np.int64)
    fill = ptr[:-1].copy()
    for j in range(rects.shape[0]):
        for k in range(span[j, 2], span[j, 3] + 1):
            for i in range(span[j, 0], span[j, 1] + 1):
                idx[fill[k * nbx + i]] = j
                fill[k * nbx + i] += 1
    return ptr, idx


@numba.njit(cache=True, inline="always")
def _point_segment(px, py, ax, ay, bx, by):
    dx, dy = bx - ax, by - ay
    ll = dx * dx + dy * dy
    t = 0.0 if ll == 0.0 else min(1.0, max(0.0, ((px - ax) * dx + (py - ay) * dy) / ll))
    ex, ey = ax + t * dx - px, ay + t * dy - py
    return math.sqrt(ex * ex + ey * ey)


@numba.njit(cache=True, inline="always")
def _point_rect(px, py, x0, y0, x1, y1):
    dx = max(x0 - px, 0.0, px - x1)
    dy = max(y0 - py, 0.0, py - y1)
    return math.sqrt(dx * dx + dy * dy)


@numba.njit(cache=True)
def _polygon_rect(vx, vy, n, x0, y0, x1, y1):
    """Distance (m) between a convex polygon (n vertices) and a rectangle that do not overlap (0 if a
    vertex of one lies in the other): over both ways, the least distance from a vertex to the other's
    boundary, which is where two disjoint convex polygons come closest."""
    d = math.inf
    for i in range(n):
        d = min(d, _point_rect(vx[i], vy[i], x0, y0, x1, y1))
    cx, cy = (x0, x1, x1, x0), (y0, y0, y1, y1)
    for c in range(4):
        for i in range(n):
            j = (i + 1) % n
            d = min(d, _point_segment(cx[c], cy[c], vx[i], vy[i], vx[j], vy[j]))
    return d


@numba.njit(cache=True)
def clearances(poses, rects, ptr, idx, bx0, by0, size, nbx, nby, bounds, pieces, counts, radius, reach):
    """(N,) distance (m) from the footprint at each free pose (N, 3) to the nearest of the rectangles (bucket
    index from :func:`rect_buckets`) and the edge of ``bounds``: exact, for a footprint inside the bounds
    that overlaps no rectangle (a circle of ``radius`` when it is >= 0, else the convex pieces)."""
    out = np.empty(poses.shape[0])
    P = pieces.shape[0]
    V = pieces.shape[1]
    vx, vy = np.empty((max(P, 1), V)), np.empty((max(P, 1), V))
    for q in range(poses.shape[0]):
        x, y, th = poses[q, 0], poses[q, 1], poses[q, 2]
        if radius >= 0.0:
            best = min(x - bounds[0], bounds[2] - x, y - bounds[1], bounds[3] - y) - radius
        else:
            c, s = math.cos(th), math.sin(th)
            best = math.inf
            for p in range(P):
                for i in range(counts[p]):
                    vx[p, i] = x + c * pieces[p, i, 0] - s * pieces[p, i, 1]
                    vy[p, i] = y + s * pieces[p, i, 0] + c * pieces[p, i, 1]
                    best = min(best, vx[p, i] - bounds[0], bounds[2] - vx[p, i], vy[p, i] - bounds[1],
                               bounds[3] - vy[p, i])
        best = max(best, 0.0)
        # buckets in rings about the reference point's, until a ring is farther than the best found
        bi, bk = int(math.floor((x - bx0) / size)), int(math.floor((y - by0) / size))
        ring = 0
        while best > 0.0:
            if ring > 0 and (ring - 1) * size - reach >= best:
                break
            if ring > nbx + nby:
                break
            for k in range(bk - ring, bk + ring + 1):
                if k < 0 or k >= nby:
                    continue
                step = 1 if (k == bk - ring or k == bk + ring) else 2 * ring
                i = bi - ring
                while i <= bi + ring:
                    if 0 <= i < nbx:
                        b = k * nbx + i
                        for t in range(ptr[b], ptr[b + 1]):
                            j = idx[t]
                            dr = _point_rect(x, y, rects[j, 0], rects[j, 1], rects[j, 2], rects[j, 3])
                            if dr - reach >= best:
                                continue
                            if radius >= 0.0:
                                d = dr - radius
                            else:
                                d = math.inf
                                for p in range(P):
                                    d = min(d, _polygon_rect(vx[p], vy[p], counts[p], rects[j, 0], rects[j, 1],
                                                             rects[j, 2], rects[j, 3]))
                            best = min(best, max(d, 0.0))
                    i += step
            ring += 1
        out[q] = best
    return out
