"""A cheap refusal of steering motions that collide: poses sampled along them, each checked exactly on the grid.

A sampled pose in collision proves that the motion collides (the pose check of
maps.gridcheck is exact); all samples free proves nothing (the footprint may
touch between them), so a motion that passes still takes the exact continuous
check.  Compiled and model-generic, from the steering function's own words, so
it needs no steering Path: the lattice kernel asks it before each analytic
expansion.  Grid maps only.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from wheelplan.maps.gridcheck import pose_free
from wheelplan.steering.compiled import steer_pieces
from wheelplan.steering.twist import twist_pose

#: a motion that collides usually overlaps an obstacle for many consecutive samples: every COARSE-th
#: sample is looked at first, which refuses most colliding motions in a fraction of the looks
COARSE = 16


@numba.njit(cache=True)
def _twist_samples_free(x, y, th, vx, vy, w, t, step, reach, occ, clear, res, ox, oy, bounds, pieces, counts, radius,
                        masks, mcounts, every):
    """Whether every ``every``-th of the poses ``step`` m (and step / reach rad) apart along a constant
    twist is free.

    Where the clearance field shows more room about the reference point than the footprint's reach, the
    samples whose reference point lies within that margin are free without a look (the footprint stays
    within ``reach`` of its reference point whatever its heading), so open space is crossed in long strides.
    """
    speed = math.hypot(vx, vy)
    extent = max(abs(speed * t), abs(w * t) * reach)
    if not math.isfinite(extent):
        return False  # int() of it would be undefined, and no sampling covers it
    n = max(1, int(math.ceil(extent / step)))
    ny, nx = occ.shape
    i = every
    while i <= n:
        px, py, pt = twist_pose(x, y, th, vx, vy, w, t * i / n)
        cx, cy = int(math.floor((px - ox) / res)), int(math.floor((py - oy) / res))
        if 0 <= cx < nx and 0 <= cy < ny:
            room = min(clear[cy, cx], px - bounds[0], bounds[2] - px, py - bounds[1], bounds[3] - py) - reach
            if room > 0.0:
                if speed * t <= 0.0:
                    return True  # a turn in place: the footprint never leaves the disc that is free
                i += every * (1 + int(room / (every * speed * t / n)))
                continue
        if not pose_free(px, py, pt, occ, res, ox, oy, bounds[0], bounds[1], bounds[2], bounds[3], pieces, counts,
                          radius, masks, mcounts, masks.shape[0]):
            return False
        i += every
    return True


@numba.njit(cache=True)
def steer_samples_free(code, kp, x, y, th, goal, occ, clear, res, ox, oy, bounds, pieces, counts, radius, masks, mcounts,
                       reach, raw, bk, bl, spin, val):
    """Whether the steering path from (x, y, th) to the goal, as the steering function makes it (``kp``: its kernel
    parameters), has all its poses free, sampled every half cell (every COARSE-th first): a cheap refusal of
    motions that collide, before the exact continuous check."""
    seg = np.empty((5, 7))
    m = steer_pieces(code, kp, x, y, th, goal, raw, bk, bl, spin, val, seg)
    for every in (COARSE, 1):
        for i in range(m):
            if not _twist_samples_free(seg[i, 0], seg[i, 1], seg[i, 2], seg[i, 3], seg[i, 4], seg[i, 5], seg[i, 6],
                                       0.5 * res, reach, occ, clear, res, ox, oy, bounds, pieces, counts, radius,
                                       masks, mcounts, every):
                return False
    return True


@numba.njit(cache=True)
def steer_last_unrefused(code, kp, x, y, th, goals, wanted, lo, hi, occ, clear, res, ox, oy, bounds, pieces, counts,
                         radius, masks, mcounts, reach, raw, bk, bl, spin, val):
    """The largest j in [lo, hi) with wanted[j] whose path from (x, y, th) to goals[j]
    :func:`steer_samples_free` does not refuse, or -1."""
    for j in range(hi - 1, lo - 1, -1):
        if wanted[j] and steer_samples_free(code, kp, x, y, th, goals[j], occ, clear, res, ox, oy, bounds, pieces,
                                            counts, radius, masks, mcounts, reach, raw, bk, bl, spin, val):
            return j
    return -1


@numba.njit(cache=True)
def steer_refused(code, kp, starts, goals, occ, clear, res, ox, oy, bounds, pieces, counts, radius, masks, mcounts,
                  reach, raw, bk, bl, spin, val):
    """(N,) bool: whether :func:`steer_samples_free` refuses the path from each of starts (N, 3) to the goal
    beside it in goals (N, 3); one side may be a single pose (1, 3)."""
    n = goals.shape[0] if starts.shape[0] == 1 else starts.shape[0]
    out = np.empty(n, dtype=np.bool_)
    for j in range(n):
        q = starts[min(j, starts.shape[0] - 1)]
        out[j] = not steer_samples_free(code, kp, q[0], q[1], q[2], goals[min(j, goals.shape[0] - 1)], occ, clear,
                                        res, ox, oy, bounds, pieces, counts, radius, masks, mcounts, reach, raw, bk,
                                        bl, spin, val)
    return out


class SampledRefusal:
    """``refuses(a, b)``: whether poses sampled along the steering function's path from pose a to pose b
    prove that it collides in ``world`` (False proves nothing: the exact check must still pass it).
    Grid maps only; on a polygon map it never refuses."""

    def __init__(self, sf, world):
        self.code, self.kp = sf.kernel_code, sf.kernel_params()
        g = world.grid
        self.on = g is not None
        if self.on:
            # steer_samples_free's arguments after the start and goal
            self.grid = (g.occ, world.distance_field, g.res, g.ox, g.oy, g.bounds, g.pieces, g.counts, g.radius,
                         g.masks, g.mcounts, max(world.footprint.circumscribed_radius, 1e-9))
        self.scratch = (np.zeros(5), np.zeros(5), np.zeros(5), np.zeros(4, dtype=np.bool_), np.zeros(4))

    def kernel_args(self) -> tuple:
        """What a compiled caller of :func:`steer_samples_free` passes after the map's occupancy and clearance
        field and the model's kernel code and parameters: (bounds, pieces, counts, radius, masks, mcounts,
        reach, on), placeholders when off."""
        if self.on:
            return (*self.grid[5:], True)
        return (np.zeros(4), np.zeros((1, 3, 2)), np.zeros(1, np.int64), -1.0, np.zeros((1, 1, 2), np.int64),
                np.zeros(1, np.int64), 1.0, False)

    def refuses(self, a, b) -> bool:
        """:meth:`refused` for one start pose a and one goal pose b."""
        return bool(self.refused(a, b)[0])

    def refused(self, starts, goals) -> np.ndarray:
        """(N,) bool: whether poses sampled along the steering path from each of starts (N, 3) to the goal
        beside it in goals (N, 3) prove that it collides (:func:`steer_refused`; never on a polygon map); one
        side may be a single pose."""
        starts = np.ascontiguousarray(starts, dtype=np.float64).reshape(-1, 3)
        goals = np.ascontiguousarray(goals, dtype=np.float64).reshape(-1, 3)
        if len(starts) != 1 and len(goals) != 1 and len(starts) != len(goals):
            raise ValueError(f"{len(starts)} start poses and {len(goals)} goal poses: one side must be one pose "
                             "or both as many")
        if not self.on:
            return np.zeros(len(goals) if len(starts) == 1 else len(starts), dtype=bool)
        return steer_refused(self.code, self.kp, starts, goals, *self.grid, *self.scratch)

    def last_unrefused(self, a, goals: np.ndarray, wanted: np.ndarray, lo: int, hi: int) -> int:
        """The largest j in [lo, hi) with wanted[j] whose path from pose a to goals[j] (N, 3) is not
        refused, or -1."""
        if not self.on:
            idx = np.flatnonzero(wanted[lo:hi])
            return int(lo + idx[-1]) if len(idx) else -1
        return int(steer_last_unrefused(self.code, self.kp, float(a[0]), float(a[1]), float(a[2]), goals,
                                        wanted, lo, hi, *self.grid, *self.scratch))
