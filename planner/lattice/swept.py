"""The cells a footprint sweeps along each primitive, for the lattice search's collision check.

The footprint is placed at poses along the primitive a quarter of a cell apart
(and a quarter of a cell's worth of rotation at its farthest point).  A cell
is swept when its square, grown on every side by the most any footprint point
moves between two placements, meets the footprint at some placement (an exact
separating-axis test, maps.gridcheck): that covers the whole swept area.  A
primitive is free at a cell when none of its swept cells is occupied, which
is conservative (never free where the exact check finds a collision); the
plan is certified by the exact check all the same.
"""

from __future__ import annotations

import hashlib
import math
import os

import numba
import numpy as np

from wheelplan.maps.footprint import Footprint
from wheelplan.maps.gridcheck import _poly_hits_box, pack_pieces
from wheelplan.planner.lattice.primitives import PrimitiveSet, cache_dir, cache_write
from wheelplan.steering.base import wrap_angles

#: bump when the sweep changes, so cached sweeps are made anew
SWEEP_VERSION = 2
#: spacing of the quick test's discs along a primitive, in circumscribed radii
DISC_SPACING = 0.5


@numba.njit(cache=True)
def _sweep(poses, grow, pieces, counts, radius, res, span):
    """Cell offsets (dx, dy) swept by the footprint at ``poses`` (relative to the start cell centre)."""
    side = 2 * span + 1
    hit = np.zeros((side, side), dtype=np.bool_)
    known = np.zeros((side, side), dtype=np.bool_)
    npieces = pieces.shape[0]
    px = np.empty((max(npieces, 1), pieces.shape[1]))
    py = np.empty((max(npieces, 1), pieces.shape[1]))
    for i in range(-1, poses.shape[0]):
        # pass -1: the cells the footprint meets at the start, free whenever the start state is valid
        x, y, th = poses[max(i, 0), 0], poses[max(i, 0), 1], poses[max(i, 0), 2]
        g = 0.0 if i < 0 else grow
        mark = known if i < 0 else hit
        c, s = math.cos(th), math.sin(th)
        for p in range(npieces):
            for v in range(counts[p]):
                px[p, v] = x + c * pieces[p, v, 0] - s * pieces[p, v, 1]
                py[p, v] = y + s * pieces[p, v, 0] + c * pieces[p, v, 1]
        if radius > 0.0:
            bx0, bx1, by0, by1 = x - radius, x + radius, y - radius, y + radius
        else:
            bx0, bx1, by0, by1 = math.inf, -math.inf, math.inf, -math.inf
            for p in range(npieces):
                for v in range(counts[p]):
                    bx0, bx1 = min(bx0, px[p, v]), max(bx1, px[p, v])
                    by0, by1 = min(by0, py[p, v]), max(by1, py[p, v])
        lo_x = int(math.floor((bx0 - g) / res + 0.5))
        hi_x = int(math.floor((bx1 + g) / res + 0.5))
        lo_y = int(math.floor((by0 - g) / res + 0.5))
        hi_y = int(math.floor((by1 + g) / res + 0.5))
        for cy in range(lo_y, hi_y + 1):
            for cx in range(lo_x, hi_x + 1):
                if mark[cy + span, cx + span]:
                    continue
                x0, y0 = (cx - 0.5) * res - g, (cy - 0.5) * res - g
                x1, y1 = (cx + 0.5) * res + g, (cy + 0.5) * res + g
                if radius > 0.0:
                    dx = max(x0 - x, 0.0, x - x1)
                    dy = max(y0 - y, 0.0, y - y1)
                    h = dx * dx + dy * dy <= radius * radius
                else:
                    h = False
                    for p in range(npieces):
                        if _poly_hits_box(px[p], py[p], counts[p], x0, y0, x1, y1):
                            h = True
                            break
                if h:
                    mark[cy + span, cx + span] = True
    ys, xs = np.nonzero(hit & ~known)
    out = np.empty((xs.shape[0], 2), dtype=np.int32)
    for i in range(xs.shape[0]):
        out[i, 0], out[i, 1] = xs[i] - span, ys[i] - span
    return out


def _key(ps: PrimitiveSet, footprint: Footprint) -> str:
    h = hashlib.sha256()
    h.update(repr((SWEEP_VERSION, ps.resolution)).encode() + footprint.key())
    for p in ps.primitives:
        h.update(repr((p.start, p.end, p.cells, [(s.start, s.twist, s.duration) for s in p.path.segments])).encode())
    return h.hexdigest()[:24]


def swept_cells(ps: PrimitiveSet, footprint: Footprint) -> tuple[np.ndarray, ...]:
    """CSR arrays for ``ps.primitives``: ``ptr`` (P + 1,), ``cells`` (N, 2) int32 (dx, dy), and the
    covering discs ``dptr`` (P + 1,), ``dcells`` (M, 2) int32, ``drad`` (M,) m.

    Primitive i sweeps cells[ptr[i]:ptr[i + 1]], less the cells the footprint
    meets at the start (free whenever the start state is valid).  Its swept
    area also lies within the discs of radius drad about the centres of the
    cells dcells[dptr[i]:dptr[i + 1]] (relative to the start cell): the
    reference point every DISC_SPACING circumscribed radii along the path,
    each disc the circumscribed radius plus half the spacing plus half a cell
    diagonal, so a primitive is free wherever each disc's cell has more
    clearance than its radius (the quick test).  Kept on disk
    next to the generated primitive sets, keyed by the primitives' exact
    motions, the footprint and the resolution.
    """
    path = os.path.join(cache_dir(), "swept", _key(ps, footprint) + ".npz")
    names = ("ptr", "cells", "dptr", "dcells", "drad")
    try:
        with np.load(path) as z:
            return tuple(z[n] for n in names)
    except (OSError, ValueError, KeyError):
        pass
    out = _swept_cells(ps, footprint)
    cache_write(path, lambda tmp: np.savez(tmp, **dict(zip(names, out))))
    return out


def _swept_cells(ps: PrimitiveSet, footprint: Footprint) -> tuple[np.ndarray, ...]:
    res = ps.resolution
    radius = footprint.circumscribed_radius
    step = min(0.25 * res, 0.25 * res / max(radius, 1e-9))
    pieces, counts = pack_pieces(footprint)
    circle = -1.0 if footprint.radius is None else footprint.radius
    ptr, out, dptr, dcells, drad = [0], [], [0], [], []
    spacing = DISC_SPACING * radius
    for p in ps.primitives:
        poses = p.path.sample(step) if p.path.segments else np.array([p.path.start], dtype=np.float64)
        if len(poses) > 1:
            turn = np.abs(wrap_angles(np.diff(poses[:, 2])))
            grow = float(np.max(np.hypot(*np.diff(poses[:, :2], axis=0).T) + radius * turn)) + 1e-9
        else:
            grow = 1e-9
        far = float(np.max(np.hypot(poses[:, 0], poses[:, 1]))) + radius + grow
        span = int(math.ceil(far / res)) + 2
        cells = _sweep(np.ascontiguousarray(poses), grow, pieces, counts, circle, res, span)
        out.append(cells)
        ptr.append(ptr[-1] + len(cells))
        centres = p.path.sample(spacing)[:, :2] if p.path.segments else np.zeros((1, 2))
        dc = np.unique(np.floor(centres / res + 0.5).astype(np.int32), axis=0)
        dcells.append(dc)
        drad += [radius + 0.5 * spacing + math.sqrt(0.5) * res + 1e-9] * len(dc)
        dptr.append(dptr[-1] + len(dc))
    cells = np.concatenate(out).astype(np.int32) if out else np.zeros((0, 2), np.int32)
    return (np.array(ptr, dtype=np.int64), cells, np.array(dptr, dtype=np.int64),
            np.concatenate(dcells).astype(np.int32), np.array(drad))
