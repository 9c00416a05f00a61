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
from wheelplan.steering import DiffDrive, Dubins, ReedsShepp
from wheelplan.steering.car import to_local
from wheelplan.steering.diff_drive import dd_unit, dd_unit_args
from wheelplan.steering.dubins import KAPPA, dubins_best
from wheelplan.steering.reeds_shepp import rs_best_into
from wheelplan.steering.twist import relative_pose, twist_between, twist_pose

DUBINS, REEDS_SHEPP, DIFF_DRIVE, OMNI = 0, 1, 2, 3


def model_of(sf) -> tuple[int, np.ndarray]:
    """(model code, parameters) of a steering function, as :func:`steer_samples_free` takes them: the path
    it samples is the one ``sf.path`` makes."""
    if isinstance(sf, Dubins):
        return DUBINS, np.array([sf.turning_radius, 1.0, 0.0])
    if isinstance(sf, ReedsShepp):
        return REEDS_SHEPP, np.array([sf.turning_radius, sf.reverse_penalty, sf.gear_change_penalty / sf.turning_radius])
    if isinstance(sf, DiffDrive):
        return DIFF_DRIVE, np.array([2.0 * sf.v_max / sf.omega_max, 0.0, 0.0])
    return OMNI, np.zeros(3)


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
def steer_pieces(model, pp, x, y, th, goal, raw, bk, bl, spin, val, out) -> int:
    """The constant twists of the steering path from (x, y, th) to the goal, as the steering function makes
    it (``pp``: its parameters): rows (x, y, theta at the piece's start, vx, vy, omega, duration) of ``out``
    (at least 5 x 7); returns how many."""
    gx, gy, gt = goal[0], goal[1], goal[2]
    m = 0
    if model == DUBINS or model == REEDS_SHEPP:
        r = pp[0]
        lx, ly, phi = to_local(x, y, th, gx, gy, gt, r)
        if model == DUBINS:
            best, lengths, _ = dubins_best(lx, ly, phi)
            n = 3
            for i in range(3):
                bk[i], bl[i] = KAPPA[best, i], lengths[i]
        else:
            n = rs_best_into(lx, ly, phi, pp[1], pp[2], raw, bk, bl)[0]
        for i in range(n):
            d = 1.0 if bl[i] >= 0.0 else -1.0
            t = abs(bl[i]) * r
            if t <= 1e-12:
                continue
            out[m, 0], out[m, 1], out[m, 2], out[m, 3], out[m, 4], out[m, 5], out[m, 6] = x, y, th, d, 0.0, bk[i] * d / r, t
            m += 1
            x, y, th = twist_pose(x, y, th, d, 0.0, bk[i] * d / r, t)
        return m
    if model == DIFF_DRIVE:
        two_b = pp[0]
        ux, uy, uphi = dd_unit_args(x, y, th, gx, gy, gt, two_b)
        n = dd_unit(ux, uy, uphi, spin, val)
        for i in range(n):
            t = val[i]
            if abs(t) <= 1e-12:
                continue
            sign = 1.0 if t > 0.0 else -1.0
            if spin[i]:
                vx, w, dur = 0.0, sign, 2.0 * abs(t)
            else:
                vx, w, dur = sign, 0.0, abs(t) * two_b
            out[m, 0], out[m, 1], out[m, 2], out[m, 3], out[m, 4], out[m, 5], out[m, 6] = x, y, th, vx, 0.0, w, dur
            m += 1
            x, y, th = twist_pose(x, y, th, vx, 0.0, w, dur)
        return m
    dx, dy, dth = relative_pose(x, y, th, gx, gy, gt)
    vx, vy, w = twist_between(dx, dy, dth)
    out[0, 0], out[0, 1], out[0, 2], out[0, 3], out[0, 4], out[0, 5], out[0, 6] = x, y, th, vx, vy, w, 1.0
    return 1


@numba.njit(cache=True)
def steer_samples_free(model, pp, x, y, th, goal, occ, clear, res, ox, oy, bounds, pieces, counts, radius, masks, mcounts,
                       reach, raw, bk, bl, spin, val):
    """Whether the steering path from (x, y, th) to the goal, as the steering function makes it (``pp``: its
    parameters), has all its poses free, sampled every half cell (every COARSE-th first): a cheap refusal of
    motions that collide, before the exact continuous check."""
    seg = np.empty((5, 7))
    m = steer_pieces(model, pp, x, y, th, goal, raw, bk, bl, spin, val, seg)
    for every in (COARSE, 1):
        for i in range(m):
            if not _twist_samples_free(seg[i, 0], seg[i, 1], seg[i, 2], seg[i, 3], seg[i, 4], seg[i, 5], seg[i, 6],
                                       0.5 * res, reach, occ, clear, res, ox, oy, bounds, pieces, counts, radius,
                                       masks, mcounts, every):
                return False
    return True


@numba.njit(cache=True)
def steer_last_unrefused(model, pp, x, y, th, goals, wanted, lo, hi, occ, clear, res, ox, oy, bounds, pieces, counts,
                         radius, masks, mcounts, reach, raw, bk, bl, spin, val):
    """The largest j in [lo, hi) with wanted[j] whose path from (x, y, th) to goals[j]
    :func:`steer_samples_free` does not refuse, or -1."""
    for j in range(hi - 1, lo - 1, -1):
        if wanted[j] and steer_samples_free(model, pp, x, y, th, goals[j], occ, clear, res, ox, oy, bounds, pieces,
                                            counts, radius, masks, mcounts, reach, raw, bk, bl, spin, val):
            return j
    return -1


@numba.njit(cache=True)
def steer_refused(model, pp, x, y, th, goals, occ, clear, res, ox, oy, bounds, pieces, counts, radius, masks, mcounts,
                  reach, raw, bk, bl, spin, val):
    """(N,) bool: whether :func:`steer_samples_free` refuses the path from (x, y, th) to each of goals (N, 3)."""
    out = np.empty(goals.shape[0], dtype=np.bool_)
    for j in range(goals.shape[0]):
        out[j] = not steer_samples_free(model, pp, x, y, th, goals[j], occ, clear, res, ox, oy, bounds, pieces, counts,
                                        radius, masks, mcounts, reach, raw, bk, bl, spin, val)
    return out


class SampledRefusal:
    """``refuses(a, b)``: whether poses sampled along the steering function's path from pose a to pose b
    prove that it collides in ``world`` (False proves nothing: the exact check must still pass it).
    Grid maps only; on a polygon map it never refuses."""

    def __init__(self, sf, world):
        self.model, self.pp = model_of(sf)
        field = world.distance_field
        self.on = field is not None
        if self.on:
            occ, res, ox, oy, bounds, pieces, counts, radius, masks, mcounts = world.grid_args()
            self.grid = (occ, field, res, ox, oy, bounds, pieces, counts, radius, masks, mcounts,
                         max(world.footprint.circumscribed_radius, 1e-9))
        self.scratch = (np.zeros(5), np.zeros(5), np.zeros(5), np.zeros(4, dtype=np.bool_), np.zeros(4))

    def kernel_args(self) -> tuple:
        """What a compiled caller of :func:`steer_samples_free` passes after the map's occupancy and clearance
        field: (pp, bounds, pieces, counts, radius, masks, mcounts, reach, on), placeholders when off."""
        if self.on:
            return (self.pp, *self.grid[5:], True)
        return (self.pp, np.zeros(4), np.zeros((1, 3, 2)), np.zeros(1, np.int64), -1.0, np.zeros((1, 1, 2), np.int64),
                np.zeros(1, np.int64), 1.0, False)

    def refuses(self, a, b) -> bool:
        """:meth:`refused` for one goal pose b."""
        return bool(self.refused(a, b)[0])

    def refused(self, a, goals: np.ndarray) -> np.ndarray:
        """(N,) bool: whether poses sampled along the steering path from pose a to each of goals (N, 3)
        prove that it collides (:func:`steer_refused`; never on a polygon map)."""
        goals = np.ascontiguousarray(goals, dtype=np.float64).reshape(-1, 3)
        if not self.on:
            return np.zeros(len(goals), dtype=bool)
        return steer_refused(self.model, self.pp, float(a[0]), float(a[1]), float(a[2]), goals, *self.grid,
                             *self.scratch)

    def last_unrefused(self, a, goals: np.ndarray, wanted: np.ndarray, lo: int, hi: int) -> int:
        """The largest j in [lo, hi) with wanted[j] whose path from pose a to goals[j] (N, 3) is not
        refused, or -1."""
        if not self.on:
            idx = np.flatnonzero(wanted[lo:hi])
            return int(lo + idx[-1]) if len(idx) else -1
        return int(steer_last_unrefused(self.model, self.pp, float(a[0]), float(a[1]), float(a[2]), goals,
                                        wanted, lo, hi, *self.grid, *self.scratch))
