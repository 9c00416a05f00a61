"""Reeds-Shepp car: shortest paths with forward and reverse gears (Theorem 13.12).

Eight closed-form base formulas of Reeds and Shepp (1990, section 8; the
corrected 8.3/8.4 and 8.11 as used by OMPL) give the paths that start with a
forward left arc.  Their images under time-flip (drive the mirror path in the
other gear), reflection (swap left and right) and, for the CCC and CCSC
families, backwards traversal give the 48 path types of the nine classes
(C|C|C, CC|C and C|CC come out of the CCC formula as the signs of its lengths
fall).  44 evaluations cover all 48 types.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from wheelplan.steering.base import KERNEL_REEDS_SHEPP, SteeringError, pose_pairs, positive
from wheelplan.steering.car import CAR_PARAMETERS, ZERO_LENGTH, CarSteering, to_local
from wheelplan.steering.dubins import KAPPA as DUBINS_KAPPA
from wheelplan.steering.dubins import dubins_words
from wheelplan.steering.models import Model, Parameter, register
from wheelplan.steering.path import Path

PI = math.pi
QUARTER_EXCESS = math.pi / 2.0 - math.sqrt(2.0)  # a quarter arc's length less its chord (radius 1)
HALF_PI = 0.5 * math.pi
TWO_PI = 2.0 * math.pi
ZERO = 10.0 * np.finfo(np.float64).eps
#: distance_many runs on threads from this many pairs on; fewer run in the caller's thread
PARALLEL_MIN = 256

# curvature patterns of the base formulas (L = +1, S = 0, R = -1)
_PATTERNS = np.array(
    [
        [1, 0, 1, 0, 0],  # 8.1  L+ S+ L+
        [1, 0, -1, 0, 0],  # 8.2  L+ S+ R+
        [1, -1, 1, 0, 0],  # 8.3  L+ R- L
        [1, -1, 1, -1, 0],  # 8.7  L+ R+ L- R-
        [1, -1, 1, -1, 0],  # 8.8  L+ R- L- R+
        [1, -1, 0, 1, 0],  # 8.9  L+ R-(pi/2) S- L-
        [1, -1, 0, -1, 0],  # 8.10 L+ R-(pi/2) S- R-
        [1, -1, 0, 1, -1],  # 8.11 L+ R-(pi/2) S- L-(pi/2) R+
    ],
    dtype=np.float64,
)
_SIZES = np.array([3, 3, 3, 4, 4, 4, 4, 5], dtype=np.int64)
_HAS_BACKWARDS = np.array([False, False, True, False, False, True, True, False])


@numba.njit(cache=True, inline="always")
def _mod(x: float) -> float:
    # fmod by truncation: numba's np.fmod calls out to a slow x87 routine; this differs by rounding only
    q = x / TWO_PI
    v = x - TWO_PI * (math.floor(q) if q >= 0.0 else math.ceil(q))
    if v < -PI:
        v += TWO_PI
    elif v > PI:
        v -= TWO_PI
    return v


@numba.njit(cache=True, inline="always")
def _norm(a: float, b: float) -> float:
    return math.sqrt(a * a + b * b)  # libm's hypot guards against overflow these lengths never near, slowly


@numba.njit(cache=True, inline="always")
def _tau_omega(u: float, v: float, xi: float, eta: float, phi: float):
    delta = _mod(u - v)
    a = math.sin(u) - math.sin(delta)
    b = math.cos(u) - math.cos(delta) - 1.0
    t1 = math.atan2(eta * a - xi * b, xi * a + eta * b)
    t2 = 2.0 * (math.cos(delta) - math.cos(v) - math.cos(u)) + 3.0
    tau = _mod(t1 + PI) if t2 < 0.0 else _mod(t1)
    return tau, _mod(tau - u + v - phi)


@numba.njit(cache=True)
def _base(k: int, x: float, y: float, phi: float, sp: float, cp: float, out: np.ndarray) -> bool:
    """Base formula k for the local goal (x, y, phi), sp = sin(phi), cp = cos(phi); signed lengths go to ``out``."""
    if k == 0:  # 8.1
        u = _norm(x - sp, y - 1.0 + cp)
        t = math.atan2(y - 1.0 + cp, x - sp)
        v = _mod(phi - t)
        out[0], out[1], out[2] = t, u, v
        return t >= -ZERO and v >= -ZERO
    if k == 1:  # 8.2
        xi, eta = x + sp, y - 1.0 - cp
        u1 = xi * xi + eta * eta
        if u1 < 4.0:
            return False
        u = math.sqrt(u1 - 4.0)
        t = _mod(math.atan2(eta, xi) + math.atan2(2.0, u))
        v = _mod(t - phi)
        out[0], out[1], out[2] = t, u, v
        return t >= -ZERO and v >= -ZERO
    if k == 2:  # 8.3 / 8.4
        xi, eta = x - sp, y - 1.0 + cp
        u1 = _norm(xi, eta)
        if u1 > 4.0:
            return False
        u = -2.0 * math.asin(0.25 * u1)
        t = _mod(math.atan2(eta, xi) + 0.5 * u + PI)
        v = _mod(phi - t + u)
        out[0], out[1], out[2] = t, u, v
        return t >= -ZERO and u <= ZERO
    if k == 3:  # 8.7
        xi, eta = x + sp, y - 1.0 - cp
        rho = 0.25 * (2.0 + _norm(xi, eta))
        if rho > 1.0:
            return False
        u = math.acos(rho)
        t, v = _tau_omega(u, -u, xi, eta, phi)
        out[0], out[1], out[2], out[3] = t, u, -u, v
        return t >= -ZERO and v <= ZERO
    if k == 4:  # 8.8
        xi, eta = x + sp, y - 1.0 - cp
        rho = (20.0 - xi * xi - eta * eta) / 16.0
        if rho < 0.0 or rho > 1.0:
            return False
        u = -math.acos(rho)
        if u < -HALF_PI:
            return False
        t, v = _tau_omega(u, u, xi, eta, phi)
        out[0], out[1], out[2], out[3] = t, u, u, v
        return t >= -ZERO and v >= -ZERO
    if k == 5:  # 8.9
        xi, eta = x - sp, y - 1.0 + cp
        rho = _norm(xi, eta)
        if rho < 2.0:
            return False
        r = math.sqrt(rho * rho - 4.0)
        u = 2.0 - r
        t = _mod(math.atan2(eta, xi) + math.atan2(r, -2.0))
        v = _mod(phi - HALF_PI - t)
        out[0], out[1], out[2], out[3] = t, -HALF_PI, u, v
        return t >= -ZERO and u <= ZERO and v <= ZERO
    if k == 6:  # 8.10
        xi, eta = x + sp, y - 1.0 - cp
        rho = _norm(-eta, xi)
        if rho < 2.0:
            return False
        t = math.atan2(xi, -eta)
        u = 2.0 - rho
        v = _mod(t + HALF_PI - phi)
        out[0], out[1], out[2], out[3] = t, -HALF_PI, u, v
        return t >= -ZERO and u <= ZERO and v <= ZERO
    # 8.11
    xi, eta = x + sp, y - 1.0 - cp
    rho = _norm(xi, eta)
    if rho < 2.0:
        return False
    u = 4.0 - math.sqrt(rho * rho - 4.0)
    if u > ZERO:
        return False
    t = _mod(math.atan2((4.0 - u) * xi - 2.0 * eta, -2.0 * xi + (u - 4.0) * eta))
    v = _mod(t - phi)
    out[0], out[1], out[2], out[3], out[4] = t, -HALF_PI, u, -HALF_PI, v
    return t >= -ZERO and v >= -ZERO


@numba.njit(cache=True, inline="always")
def _cost(lengths: np.ndarray, n: int, reverse_penalty: float, cusp_cost: float) -> float:
    """Penalised cost in turning radii: forward length + penalty * reverse length + cusp_cost per cusp."""
    c = 0.0
    last = 0.0
    for i in range(n):
        l = lengths[i]
        if l >= 0.0:
            c += l
        else:
            c -= reverse_penalty * l
        if abs(l) > ZERO_LENGTH:  # as the path drops it
            if last != 0.0 and (l > 0.0) != (last > 0.0):
                c += cusp_cost
            last = l
    return c


@numba.njit(cache=True)
def rs_best_into(x: float, y: float, phi: float, reverse_penalty: float, cusp_cost: float,
                 raw: np.ndarray, best_k: np.ndarray, best_l: np.ndarray):
    """The cheapest of the 48 path types to the local goal (x, y, phi) in turning radii.

    Writes its curvature signs and signed lengths to ``best_k``, ``best_l`` (5,);
    ``raw`` (5,) is scratch.  Returns (number of segments, cost).
    """
    best_n = 0
    best_c = math.inf
    penalised = reverse_penalty != 1.0 or cusp_cost != 0.0
    # no candidate costs less than this factor times its length
    lower = min(1.0, reverse_penalty)
    sp, cp = math.sin(phi), math.cos(phi)
    xb = x * cp + y * sp
    yb = x * sp - y * cp
    # a path is no shorter than the sum of its pieces' chords, which is at least the distance d to the goal,
    # and an arc of angle a is a - 2 sin(a / 2) longer than its chord: every 8.9 / 8.10 path has a quarter
    # turn, so it is at least max(pi / 2, d + QUARTER_EXCESS) long, and every 8.11 path two
    d = _norm(x, y)
    one_quarter = lower * max(HALF_PI, d + QUARTER_EXCESS)
    two_quarters = lower * max(PI, d + 2.0 * QUARTER_EXCESS)
    for k in range(8):
        if (k in (5, 6) and best_c <= one_quarter) or (k == 7 and best_c <= two_quarters):
            continue
        n = _SIZES[k]
        for back in range(2 if _HAS_BACKWARDS[k] else 1):
            x0, y0 = (xb, yb) if back else (x, y)
            for flip in range(2):
                for refl in range(2):
                    xx = -x0 if flip else x0
                    yy = -y0 if refl else y0
                    neg = flip != refl
                    if not _base(k, xx, yy, -phi if neg else phi, -sp if neg else sp, cp, raw):
                        continue
                    sgn = -1.0 if flip else 1.0
                    if penalised:
                        # the penalised cost of the transformed path, in driving order
                        if back:
                            for i in range(n // 2):
                                raw[i], raw[n - 1 - i] = raw[n - 1 - i], raw[i]
                        for i in range(n):
                            raw[i] *= sgn
                        c = _cost(raw, n, reverse_penalty, cusp_cost)
                        if c < best_c:
                            best_c, best_n = c, n
                            ks = -1.0 if refl else 1.0
                            for i in range(n):
                                j = n - 1 - i if back else i
                                best_l[i] = raw[i]
                                best_k[i] = ks * _PATTERNS[k, j]
                    else:
                        c = 0.0
                        for i in range(n):
                            c += abs(raw[i])
                        if c < best_c:
                            best_c, best_n = c, n
                            ks = -1.0 if refl else 1.0
                            for i in range(n):
                                j = n - 1 - i if back else i
                                best_l[i] = sgn * raw[j]
                                best_k[i] = ks * _PATTERNS[k, j]
    if penalised:
        # The 48 types never hold a forward loop (their arcs are at most pi); when reversing
        # or cusps cost extra, a forward-only Dubins word can be the cheaper way.
        words = dubins_words(x, y, phi)
        for w in range(6):
            c = words[w, 0] + words[w, 1] + words[w, 2]
            if c < best_c:
                best_c, best_n = c, 3
                for i in range(3):
                    best_l[i] = words[w, i]
                    best_k[i] = DUBINS_KAPPA[w, i]
    for i in range(best_n, 5):
        best_l[i] = 0.0
        best_k[i] = 0.0
    return best_n, best_c


@numba.njit(cache=True)
def rs_best(x: float, y: float, phi: float, reverse_penalty: float, cusp_cost: float):
    """:func:`rs_best_into` with fresh arrays: (n, curvature signs (5,), signed lengths (5,), cost)."""
    raw, best_k, best_l = np.zeros(5), np.zeros(5), np.zeros(5)
    n, c = rs_best_into(x, y, phi, reverse_penalty, cusp_cost, raw, best_k, best_l)
    return n, best_k, best_l, c


@numba.njit(cache=True)
def _distance_rows(q0, q1, r, reverse_penalty, cusp_cost, out, lo, hi) -> None:
    raw, bk, bl = np.zeros(5), np.zeros(5), np.zeros(5)
    for i in range(lo, hi):
        x, y, phi = to_local(q0[i, 0], q0[i, 1], q0[i, 2], q1[i, 0], q1[i, 1], q1[i, 2], r)
        out[i] = rs_best_into(x, y, phi, reverse_penalty, cusp_cost, raw, bk, bl)[1] * r


@numba.njit(cache=True, parallel=True)
def _distance_many(q0: np.ndarray, q1: np.ndarray, r: float, reverse_penalty: float, cusp_cost: float) -> np.ndarray:
    n = q0.shape[0]
    out = np.empty(n)
    chunks = min(n, 64)
    for c in numba.prange(chunks):
        _distance_rows(q0, q1, r, reverse_penalty, cusp_cost, out, c * n // chunks, (c + 1) * n // chunks)
    return out


@numba.njit(cache=True)
def _distance_few(q0: np.ndarray, q1: np.ndarray, r: float, reverse_penalty: float, cusp_cost: float) -> np.ndarray:
    out = np.empty(q0.shape[0])
    _distance_rows(q0, q1, r, reverse_penalty, cusp_cost, out, 0, q0.shape[0])
    return out


class ReedsShepp(CarSteering):
    """Shortest paths of a car with forward and reverse gears.

    turning_radius: minimum turning radius (m); speed: m/s in either gear.
    reverse_penalty: cost factor on length driven in reverse (>= 1 usual; 1 = plain length).
    gear_change_penalty: cost in metres added per cusp.

    ``cost`` is forward length + reverse_penalty * reverse length +
    gear_change_penalty * cusps (m).  With the defaults it is the length and the
    path is the proven optimum; with penalties the path is the cheapest, under
    the penalised cost, of the same 48 candidate types and of the six
    forward-only Dubins words (which hold the forward loops the 48 types lack).
    That is not a proven optimum of the penalised problem.
    """

    name = "reeds-shepp"
    kernel_code = KERNEL_REEDS_SHEPP

    def __init__(self, turning_radius: float, reverse_penalty: float = 1.0, gear_change_penalty: float = 0.0,
                 speed: float = 1.0, wheelbase: float | None = None):
        super().__init__(turning_radius, speed=speed, wheelbase=wheelbase)
        self.reverse_penalty = positive(reverse_penalty, "reverse_penalty")
        g = float(gear_change_penalty)
        if not math.isfinite(g) or g < 0.0:
            raise SteeringError(f"gear_change_penalty must be finite and >= 0, got {gear_change_penalty!r}")
        self.gear_change_penalty = g
        self.symmetric = self.reverse_penalty == 1.0

    def path(self, q0, q1) -> Path:
        q0, (x, y, phi) = self._local(q0, q1)
        r = self.turning_radius
        n, kappa, lengths, cost = rs_best(x, y, phi, self.reverse_penalty, self.gear_change_penalty / r)
        return self._build(q0, n, kappa, lengths, cost * r, signed=True)

    def distance_many(self, Q0, Q1) -> np.ndarray:
        a, b = pose_pairs(Q0, Q1)
        r = self.turning_radius
        kernel = _distance_many if len(a) >= PARALLEL_MIN else _distance_few  # threads cost more than a few pairs
        return kernel(a, b, r, self.reverse_penalty, self.gear_change_penalty / r)

    def distance(self, q0, q1) -> float:
        q0, (x, y, phi) = self._local(q0, q1)
        r = self.turning_radius
        return float(rs_best(x, y, phi, self.reverse_penalty, self.gear_change_penalty / r)[3] * r)

    def kernel_params(self) -> np.ndarray:
        return np.array([self.turning_radius, self.reverse_penalty, self.gear_change_penalty / self.turning_radius,
                         min(1.0, self.reverse_penalty)])

    def cost_per_metre(self) -> float:
        return min(1.0, self.reverse_penalty)

    def lower_bound(self):
        """With penalties the cost is at least min(1, reverse_penalty) times the shortest length."""
        if self.reverse_penalty == 1.0 and self.gear_change_penalty == 0.0:
            return self.distance
        plain, factor = ReedsShepp(self.turning_radius, speed=self.speed), min(1.0, self.reverse_penalty)
        return lambda q0, q1: factor * plain.distance(q0, q1)

    def step_scale(self, q0, q1) -> float:
        return math.hypot(q1[0] - q0[0], q1[1] - q0[1]) * max(1.0, self.reverse_penalty)

    def __repr__(self) -> str:
        return (f"ReedsShepp(turning_radius={self.turning_radius}, reverse_penalty={self.reverse_penalty}, "
                f"gear_change_penalty={self.gear_change_penalty})")


register(Model("reeds-shepp", lambda turning_radius, speed, reverse_penalty, gear_change_penalty, wheelbase: ReedsShepp(
    turning_radius, reverse_penalty=reverse_penalty, gear_change_penalty=gear_change_penalty, speed=speed,
    wheelbase=wheelbase),
    CAR_PARAMETERS[:2] + (Parameter("reverse_penalty", 1.0, "factor", "cost factor on length driven in reverse"),
                          Parameter("gear_change_penalty", 0.0, "m", "cost added per cusp")) + CAR_PARAMETERS[2:],
    "a car with forward and reverse gears (Reeds-Shepp): shortest paths, cost in m"))
