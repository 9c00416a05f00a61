"""Dubins car: shortest forward-only paths at a minimum turning radius (Theorem 13.11).

The six words LSL, RSR, LSR, RSL, RLR, LRL are evaluated in closed form (Dubins
1957; the formulas of Shkel and Lumelsky 2001) and the shortest is taken.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from wheelplan.steering.base import KERNEL_DUBINS, pose_pairs
from wheelplan.steering.car import CAR_PARAMETERS, CarSteering, to_local
from wheelplan.steering.models import Model, register
from wheelplan.steering.path import Path

TWO_PI = 2.0 * math.pi
_NAN = math.nan
#: a word whose tangent condition fails by less than this (round-off on a tangency) still exists
EPS = 1e-12
#: distance_many runs on threads from this many pairs on; fewer run in the caller's thread
PARALLEL_MIN = 256

# curvature signs of the six words, in the order the kernel evaluates them
WORDS = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")
KAPPA = np.array([[1, 0, 1], [-1, 0, -1], [1, 0, -1], [-1, 0, 1], [-1, 1, -1], [1, -1, 1]], dtype=np.float64)


@numba.njit(cache=True, inline="always")
def _arc(a: float) -> float:
    # An arc angle in [0, 2pi); a value a hair below 2pi is a zero-length arc rounded the wrong way.
    a = a % TWO_PI
    return 0.0 if a > TWO_PI - 1e-10 else a


@numba.njit(cache=True)
def dubins_words(x: float, y: float, phi: float) -> np.ndarray:
    """(6, 3) arc/straight lengths of the six words, in turning radii, to the local goal (x, y, phi).

    A row of NaN is a word that does not exist for this goal.
    """
    out = np.full((6, 3), _NAN)
    d = math.hypot(x, y)
    th = math.atan2(y, x)
    a, b = -th, phi - th
    if d < 1e-14 and abs((phi + math.pi) % TWO_PI - math.pi) < 1e-14:
        out[0, 0] = out[0, 1] = out[0, 2] = 0.0
        return out
    sa, ca, sb, cb = math.sin(a), math.cos(a), math.sin(b), math.cos(b)
    cab = math.cos(a - b)
    # 2 - 2 cos(a - b), without the cancellation that would lose d^2 for tiny d
    h = math.sin(0.5 * (a - b))
    k = 4.0 * h * h
    # LSL
    p2 = d * d + k + 2.0 * d * (sa - sb)
    if p2 >= -EPS:
        g = math.atan2(cb - ca, d + sa - sb)
        out[0, 0], out[0, 1], out[0, 2] = _arc(g - a), math.sqrt(max(p2, 0.0)), _arc(b - g)
    # RSR
    p2 = d * d + k + 2.0 * d * (sb - sa)
    if p2 >= -EPS:
        g = math.atan2(ca - cb, d - sa + sb)
        out[1, 0], out[1, 1], out[1, 2] = _arc(a - g), math.sqrt(max(p2, 0.0)), _arc(g - b)
    # LSR
    p2 = d * d - k + 2.0 * d * (sa + sb)
    if p2 >= -EPS:
        p = math.sqrt(max(p2, 0.0))
        g = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        out[2, 0], out[2, 1], out[2, 2] = _arc(g - a), p, _arc(g - b)
    # RSL
    p2 = d * d - k - 2.0 * d * (sa + sb)
    if p2 >= -EPS:
        p = math.sqrt(max(p2, 0.0))
        g = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        out[3, 0], out[3, 1], out[3, 2] = _arc(a - g), p, _arc(b - g)
    # RLR
    c = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0
    if abs(c) <= 1.0 + EPS:
        p = TWO_PI - math.acos(min(1.0, max(-1.0, c)))
        t = _arc(a - math.atan2(ca - cb, d - sa + sb) + 0.5 * p)
        out[4, 0], out[4, 1], out[4, 2] = t, p, _arc(a - b - t + p)
    # LRL
    c = (6.0 - d * d + 2.0 * cab - 2.0 * d * (sa - sb)) / 8.0
    if abs(c) <= 1.0 + EPS:
        p = TWO_PI - math.acos(min(1.0, max(-1.0, c)))
        t = _arc(-a + math.atan2(cb - ca, d + sa - sb) + 0.5 * p)
        out[5, 0], out[5, 1], out[5, 2] = t, p, _arc(b - a - t + p)
    return out


@numba.njit(cache=True)
def dubins_best(x: float, y: float, phi: float):
    """The cheapest of the six words to the local goal (x, y, phi), in turning radii: (word, lengths, cost)."""
    w = dubins_words(x, y, phi)
    best, cost = 0, math.inf
    for i in range(6):
        c = w[i, 0] + w[i, 1] + w[i, 2]
        if c < cost:  # NaN rows never win
            best, cost = i, c
    return best, w[best], cost


@numba.njit(cache=True, parallel=True)
def _distance_many(q0: np.ndarray, q1: np.ndarray, r: float) -> np.ndarray:
    out = np.empty(q0.shape[0])
    for i in numba.prange(q0.shape[0]):
        x, y, phi = to_local(q0[i, 0], q0[i, 1], q0[i, 2], q1[i, 0], q1[i, 1], q1[i, 2], r)
        out[i] = dubins_best(x, y, phi)[2] * r
    return out


@numba.njit(cache=True)
def _distance_few(q0: np.ndarray, q1: np.ndarray, r: float) -> np.ndarray:
    out = np.empty(q0.shape[0])
    for i in range(q0.shape[0]):
        x, y, phi = to_local(q0[i, 0], q0[i, 1], q0[i, 2], q1[i, 0], q1[i, 1], q1[i, 2], r)
        out[i] = dubins_best(x, y, phi)[2] * r
    return out


class Dubins(CarSteering):
    """Shortest forward-only paths of a car with ``turning_radius`` (m), driven at ``speed`` (m/s).

    ``cost`` and ``length`` are the path length (m).  Not symmetric.
    """

    symmetric = False
    name = "dubins"
    reverses = False
    kernel_code = KERNEL_DUBINS

    def kernel_params(self) -> np.ndarray:
        return np.array([self.turning_radius, 1.0, 0.0, 1.0])

    def path(self, q0, q1) -> Path:
        q0, (x, y, phi) = self._local(q0, q1)
        i, lengths, cost = dubins_best(x, y, phi)
        return self._build(q0, 3, KAPPA[i], lengths, cost * self.turning_radius, signed=False)

    def distance_many(self, Q0, Q1) -> np.ndarray:
        a, b = pose_pairs(Q0, Q1)
        kernel = _distance_many if len(a) >= PARALLEL_MIN else _distance_few  # threads cost more than a few pairs
        return kernel(a, b, self.turning_radius)

    def distance(self, q0, q1) -> float:
        _, (x, y, phi) = self._local(q0, q1)
        return float(dubins_best(x, y, phi)[2] * self.turning_radius)

    def __repr__(self) -> str:
        return f"Dubins(turning_radius={self.turning_radius})"


register(Model("dubins", lambda turning_radius, speed, wheelbase: Dubins(turning_radius, speed=speed, wheelbase=wheelbase),
               CAR_PARAMETERS, "a car that drives forward only (Dubins): shortest paths, cost in m"))
