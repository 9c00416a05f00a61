"""Minimum-time motions of a differential drive with bounded wheel speeds (Theorem 13.13).

With |u_L|, |u_R| <= u_max the controls form the diamond |v|/v_max +
|omega|/omega_max <= 1 (Figure 13.11); time-optimal motions use its vertices
only: straights at +-v_max (F, B) and spins in place at +-omega_max (L, R), at
most four of them alternating (Table 13.1; Balkcom and Mason, IJRR 2002).

The decision procedure is the closed-form one of Balkcom and Mason as restated
in ``reference/diff-drive-time-optimal.md``: after reducing the problem by its
symmetries it picks one of the families TST, STS and TSTS from the geometry
and solves it exactly.  It works in units where v_max = 1 and omega_max = 2
and scales: T(p, phi) = (2 / omega_max) T1(p / (2 b), phi), b = v_max / omega_max.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from wheelplan.steering.base import (KERNEL_DIFF_DRIVE, SteeringError, SteeringFunction, as_pose, pose_pairs,
                                     positive)
from wheelplan.steering.kinematics import diff_drive_wheel_speeds
from wheelplan.steering.models import Model, Parameter, register
from wheelplan.steering.path import Path, Segment
from wheelplan.steering.twist import relative_pose, twist_pose

HALF_PI = 0.5 * math.pi
#: segments shorter than this (s in the unit problem) are dropped: they are round-off
ZERO_TIME = 1e-12


@numba.njit(cache=True)
def dd_unit(x: float, y: float, phi: float, spin: np.ndarray, val: np.ndarray) -> int:
    """The unit problem (v_max = 1, omega_max = 2) from the start (x, y, phi), given in the goal's frame, to the goal.

    Writes the segments in driving order: ``spin[i]`` true for a spin of
    ``val[i]`` seconds (an angle of 2 val[i] rad), else a straight of signed
    length ``val[i]``.  Returns the number of segments (3 or 4, some possibly 0).
    """
    x0, y0, phi0 = x, y, phi
    mirror = phi < 0.0
    if mirror:
        phi, y = -phi, -y
    c, s = math.cos(0.5 * phi), math.sin(0.5 * phi)
    xr, yr = c * x + s * y, -s * x + c * y
    neg = xr < 0.0
    rev = (xr < 0.0) != (yr < 0.0)
    ax, ay = abs(xr), abs(yr)
    bx, by = c * ax - s * ay, s * ax + c * ay
    d = math.hypot(bx, by)
    th = math.atan2(by, bx)
    if th <= phi or (by > 1.0 - math.cos(phi) and d >= math.tan(0.5 * th)):
        n = 3
        spin[0], val[0] = True, 0.5 * (th - phi)
        spin[1], val[1] = False, -d
        spin[2], val[2] = True, -0.5 * th
    elif by <= 1.0 - math.cos(phi):
        n = 3
        spin[0], val[0] = False, -by / math.sin(phi)
        spin[1], val[1] = True, -0.5 * phi
        spin[2], val[2] = False, by * math.tan(HALF_PI - phi) - bx
    else:
        n = 4
        # theta* = acos(1 - Y), Y / sin(theta*) and Y tan(pi/2 - theta*) in forms that stay
        # exact as Y goes to 0 (a tiny sideways offset), where acos and the quotients lose it
        ts = 2.0 * math.asin(math.sqrt(0.5 * by))
        q = math.sqrt(by / (2.0 - by))
        spin[0], val[0] = True, 0.5 * (ts - phi)
        spin[1], val[1] = False, -q
        spin[2], val[2] = True, -0.5 * ts
        spin[3], val[3] = False, (1.0 - by) * q - bx
    for i in range(n):
        if (spin[i] and mirror) or (not spin[i] and neg):
            val[i] = -val[i]
    if rev:
        for i in range(n // 2):
            j = n - 1 - i
            spin[i], spin[j] = spin[j], spin[i]
            val[i], val[j] = val[j], val[i]
    # the last segment ends exactly at the goal from where the others end: near phi = +-pi the closed forms
    # divide small differences by sin(phi), and the rest would miss the goal by up to a millimetre
    px, py, pt = x0, y0, phi0
    for i in range(n - 1):
        if spin[i]:
            pt += 2.0 * val[i]
        else:
            px += val[i] * math.cos(pt)
            py += val[i] * math.sin(pt)
    if spin[n - 1]:
        turn = (-pt + math.pi) % (2.0 * math.pi) - math.pi
        if abs(abs(turn) - math.pi) < 1e-9 and (turn > 0.0) != (val[n - 1] > 0.0):
            turn = -turn  # a half turn either way: the closed form's way
        val[n - 1] = 0.5 * turn
    else:
        val[n - 1] = -(px * math.cos(pt) + py * math.sin(pt))
    return n


@numba.njit(cache=True)
def dd_unit_args(q0x, q0y, q0t, q1x, q1y, q1t, two_b):
    """The start in the goal's frame, lengths in units of 2 b: :func:`dd_unit`'s arguments."""
    dx, dy, dth = relative_pose(q1x, q1y, q1t, q0x, q0y, q0t)
    return dx / two_b, dy / two_b, dth


@numba.njit(cache=True)
def _time(q0x, q0y, q0t, q1x, q1y, q1t, two_b, omega_max, spin, val) -> float:
    x, y, phi = dd_unit_args(q0x, q0y, q0t, q1x, q1y, q1t, two_b)
    n = dd_unit(x, y, phi, spin, val)
    t = 0.0
    for k in range(n):
        if abs(val[k]) > ZERO_TIME:  # as path() drops them
            t += abs(val[k])
    return t * 2.0 / omega_max


@numba.njit(cache=True)
def _distance_one(q0x, q0y, q0t, q1x, q1y, q1t, two_b, omega_max) -> float:
    return _time(q0x, q0y, q0t, q1x, q1y, q1t, two_b, omega_max, np.zeros(4, dtype=np.bool_), np.zeros(4))


@numba.njit(cache=True)
def _distance_many(q0: np.ndarray, q1: np.ndarray, two_b: float, omega_max: float) -> np.ndarray:
    out = np.empty(q0.shape[0])
    spin = np.zeros(4, dtype=np.bool_)
    val = np.zeros(4)
    for i in range(q0.shape[0]):
        out[i] = _time(q0[i, 0], q0[i, 1], q0[i, 2], q1[i, 0], q1[i, 1], q1[i, 2], two_b, omega_max, spin, val)
    return out


class DiffDrive(SteeringFunction):
    """Time-optimal motions of a differential drive: spins at omega_max (rad/s) and straights at v_max (m/s).

    ``cost`` and ``duration`` are the time (s); ``length`` is the distance
    driven by the midpoint of the axle (m).  Words use the book's letters
    F, B (straights) and L, R (spins).  Symmetric.
    """

    name = "diff-drive"
    nav2_motion_model = "diff"
    kernel_code = KERNEL_DIFF_DRIVE

    def __init__(self, v_max: float, omega_max: float, wheel_radius: float | None = None):
        self.v_max = positive(v_max, "v_max")
        self.omega_max = positive(omega_max, "omega_max")
        self.wheel_radius = None if wheel_radius is None else positive(wheel_radius, "wheel_radius")

    @classmethod
    def from_wheels(cls, wheel_radius: float, half_track: float, wheel_speed_max: float) -> "DiffDrive":
        """From wheel radius r (m), half the distance between the wheels d (m), wheel speed limit (rad/s).

        v_max = r u_max and omega_max = r u_max / d (13.15).
        """
        r = positive(wheel_radius, "wheel_radius")
        d = positive(half_track, "half_track")
        u = positive(wheel_speed_max, "wheel_speed_max")
        return cls(r * u, r * u / d, wheel_radius=r)

    @property
    def half_track(self) -> float:
        """Half the distance between the wheels (m): v_max / omega_max for the diamond control set."""
        return self.v_max / self.omega_max

    def path(self, q0, q1) -> Path:
        q0, q1 = as_pose(q0, "q0"), as_pose(q1, "q1")
        two_b = 2.0 * self.v_max / self.omega_max
        spin = np.zeros(4, dtype=np.bool_)
        val = np.zeros(4)
        n = dd_unit(*dd_unit_args(*q0, *q1, two_b), spin, val)
        segs, word = [], []
        pose = q0
        total = 0.0
        for i in range(n):
            t = float(val[i])
            if abs(t) <= ZERO_TIME:
                continue
            total += abs(t)
            sign = 1 if t > 0.0 else -1
            if spin[i]:
                angle = 2.0 * t
                twist = (0.0, 0.0, sign * self.omega_max)
                dur = abs(angle) / self.omega_max
                kind, length, direction = "spin", 0.0, 1
                word.append("L" if sign > 0 else "R")
            else:
                length = abs(t) * two_b
                twist = (sign * self.v_max, 0.0, 0.0)
                dur = length / self.v_max
                kind, angle, direction = "S", 0.0, sign
                word.append("F" if sign > 0 else "B")
            end = twist_pose(*pose, *twist, dur)
            segs.append(Segment(kind, direction, length, angle, dur, pose, end, twist))
            pose = end
        return Path(tuple(segs), total * 2.0 / self.omega_max, "".join(word), q0, pose)

    def distance_many(self, Q0, Q1) -> np.ndarray:
        a, b = pose_pairs(Q0, Q1)
        return _distance_many(a, b, 2.0 * self.v_max / self.omega_max, self.omega_max)

    def distance(self, q0, q1) -> float:
        q0, q1 = as_pose(q0, "q0"), as_pose(q1, "q1")
        return float(_distance_one(*q0, *q1, 2.0 * self.v_max / self.omega_max, self.omega_max))

    def kernel_params(self) -> np.ndarray:
        return np.array([2.0 * self.v_max / self.omega_max, self.omega_max, 0.0, 0.0])

    def cost_per_metre(self) -> float:
        return 1.0 / self.v_max

    def step_scale(self, q0, q1) -> float:
        turn = abs((q1[2] - q0[2] + math.pi) % (2 * math.pi) - math.pi)
        return math.hypot(q1[0] - q0[0], q1[1] - q0[1]) / self.v_max + turn / self.omega_max

    def twist_usage(self, twists) -> np.ndarray:
        """|v| / v_max + |omega| / omega_max: the diamond of Figure 13.11."""
        t = np.array(twists, dtype=np.float64, ndmin=2)
        return np.abs(t[:, 0]) / self.v_max + np.abs(t[:, 2]) / self.omega_max

    def actuators(self) -> tuple[np.ndarray, tuple[str, ...], str]:
        """(u_L, u_R) of (13.15): rad/s with the wheel radius, the wheels' rim speeds (m/s) without it."""
        unit = "rad/s" if self.wheel_radius else "m/s (rim speed: no wheel radius given)"
        # the columns: (u_L, u_R) of the unit twists along v_x, v_y and omega
        m = diff_drive_wheel_speeds(np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]), self.wheel_radius or 1.0,
                                    self.half_track).T
        return m, ("u_left", "u_right"), unit

    def wheel_commands(self, path: Path) -> dict | None:
        """(u_L, u_R) rad/s per segment, when the wheel radius is known."""
        return None if self.wheel_radius is None or not path.segments else {
            "u_left_right": self.wheel_speeds(path).tolist()}

    def wheel_speeds(self, path: Path) -> np.ndarray:
        """(K, 2) per segment: left and right wheel speeds (u_L, u_R) in rad/s (13.15).

        u_L = (v - omega d) / r, u_R = (v + omega d) / r; needs the wheel radius.
        """
        if self.wheel_radius is None:
            raise SteeringError("wheel speeds need the wheel radius: build with DiffDrive.from_wheels() or wheel_radius=")
        c = path.controls()
        return diff_drive_wheel_speeds(c[:, 0], c[:, 2], self.wheel_radius, self.half_track)

    def __repr__(self) -> str:
        return f"DiffDrive(v_max={self.v_max}, omega_max={self.omega_max})"


register(Model("diff-drive", lambda v_max, omega_max, wheel_radius: DiffDrive(v_max, omega_max, wheel_radius=wheel_radius),
               (Parameter("v_max", 0.5, "m/s", "top speed"), Parameter("omega_max", 1.0, "rad/s", "top turn rate"),
                Parameter("wheel_radius", None, "m", "for wheel speeds")),
               "a differential drive: time-optimal motions (spins and straights), cost in s"))
