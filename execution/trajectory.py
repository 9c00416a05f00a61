"""Trajectories: a plan's path in time, its nominal controls strictly inside the control set (13.3.4).

A steering path drives every segment at the model's limits (an optimal motion
saturates its controls).  A tracking controller needs control effort left over
to correct errors, so a trajectory scales each segment's body twist to
``1 - margin`` of the speed limits (``SteeringFunction.twist_usage``) and, with
acceleration limits, ramps it up and down: along a segment the twist is
``u(t) * T``, ``T`` the segment's scaled twist and ``u`` in [0, 1], so the
robot stays on the path's geometry while its speed changes.

The linear velocity carries over a junction where both segments move the same
way (a car's arc into a straight in the same gear: the steering angle changes
at once, as the kinematic model allows); at a cusp, before and after a spin in
place and at both ends the robot is at rest.  Within these rules the profile
is time-optimal: each segment accelerates at its limit, cruises at its cap or
brakes at its limit (a forward and a backward pass over the junctions).

A car's arcs at the turning radius stay at its steering limit at any speed:
for steering authority, plan with the radius enlarged by the margin.

Frames and units: poses (x, y, theta) in the map frame (m, rad), body twists
(v_x, v_y, omega) in m/s and rad/s, times in s from the start of the path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from wheelplan.execution.errors import ExecutionError
from wheelplan.steering import SteeringFunction
from wheelplan.steering.path import Path, Segment
from wheelplan.steering.twist import twist_pose

#: the share of the speed limits a trajectory leaves free by default (13.3.4 asks for controls in int(U))
DEFAULT_MARGIN = 0.1


@dataclass(frozen=True)
class TimeScaling:
    """``margin``: share of the speed limits kept free, in [0, 1); ``accel`` (m/s^2) and ``alpha`` (rad/s^2):
    optional limits on the linear and the angular acceleration (None: speed changes at once)."""

    margin: float = DEFAULT_MARGIN
    accel: float | None = None
    alpha: float | None = None

    def __post_init__(self):
        if not (isinstance(self.margin, (int, float)) and 0.0 <= self.margin < 1.0):
            raise ExecutionError(f"margin must be in [0, 1), got {self.margin!r}", "margin")
        for name in ("accel", "alpha"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and 1e-6 <= v <= 1e6):
                raise ExecutionError(f"{name} must be between 1e-06 and 1e+06 (SI units) or unset, got {v!r}", name)


@dataclass(frozen=True)
class _Piece:
    """One segment in time: from ``start`` along the twist ``twist`` (at the capped speed) for ``extent`` s of
    progress; speed share ``ua`` -> ``peak`` -> ``ub`` at ``rate`` (1/s), phases of ``t1``, ``t2``, ``t3`` s
    beginning at time ``t0``."""

    start: tuple[float, float, float]
    twist: tuple[float, float, float]
    extent: float
    ua: float
    peak: float
    ub: float
    rate: float
    t0: float
    t1: float
    t2: float
    t3: float

    @property
    def duration(self) -> float:
        return self.t1 + self.t2 + self.t3

    def progress(self, tau: float) -> tuple[float, float, float]:
        """(progress s, speed share, its rate of change 1/s) at ``tau`` s into the piece."""
        a = self.rate
        if tau < self.t1:
            return self.ua * tau + 0.5 * a * tau * tau, self.ua + a * tau, a
        p1 = self.ua * self.t1 + 0.5 * a * self.t1 * self.t1
        if tau < self.t1 + self.t2 or self.t3 == 0.0:
            return min(self.extent, p1 + self.peak * (tau - self.t1)), self.peak, 0.0
        s = min(tau - self.t1 - self.t2, self.t3)
        p = p1 + self.peak * self.t2 + self.peak * s - 0.5 * a * s * s
        return min(self.extent, p), max(0.0, self.peak - a * s), -a


def _carries(a: tuple, b: tuple) -> bool:
    """Whether the linear velocity can carry over from twist a to twist b: both move, the same way."""
    na, nb = math.hypot(a[0], a[1]), math.hypot(b[0], b[1])
    return na > 0.0 and nb > 0.0 and (a[0] * b[0] + a[1] * b[1]) / (na * nb) > 1.0 - 1e-9


class Trajectory:
    """A path in time for one robot model: ``pose_at``, ``twist_at``, ``sample``; ``duration`` (s).

    Build it with :func:`time_scale`.  ``breakpoints`` are the times where the nominal controls may jump (the
    segments' ends)."""

    def __init__(self, path: Path, steering: SteeringFunction, scaling: TimeScaling, pieces: list[_Piece]):
        self.path, self.steering, self.scaling = path, steering, scaling
        self._pieces = pieces
        self.duration = math.fsum(p.duration for p in pieces)
        self.breakpoints = np.array([p.t0 for p in pieces] + [self.duration])
        self._starts = np.array([p.t0 for p in pieces])

    def __repr__(self) -> str:
        return f"Trajectory({len(self._pieces)} segments, {self.duration:.6g} s, margin {self.scaling.margin:g})"

    def _locate(self, t: float) -> tuple[_Piece | None, float]:
        if not self._pieces:
            return None, 0.0
        t = min(max(t, 0.0), self.duration)
        k = max(0, int(np.searchsorted(self._starts, t, side="right")) - 1)
        return self._pieces[k], t - self._pieces[k].t0

    def state_at(self, t: float) -> tuple[tuple[float, float, float], np.ndarray, np.ndarray]:
        """(pose, body twist, its time derivative) at time ``t`` (s, clamped to [0, duration])."""
        piece, tau = self._locate(t)
        if piece is None:
            return self.path.start, np.zeros(3), np.zeros(3)
        p, u, du = piece.progress(tau)
        pose = twist_pose(*piece.start, *piece.twist, p)
        tw = np.asarray(piece.twist)
        return (float(pose[0]), float(pose[1]), float(pose[2])), u * tw, du * tw

    def pose_at(self, t: float) -> tuple[float, float, float]:
        """The desired pose q_d(t) (m, rad)."""
        return self.state_at(t)[0]

    def twist_at(self, t: float) -> np.ndarray:
        """The nominal body twist (v_x, v_y, omega) at ``t``: (v_d, omega_d) of 13.3.4 for a nonholonomic robot."""
        return self.state_at(t)[1]

    def times(self, rate: float, breakpoints: bool = False) -> np.ndarray:
        """Sample times at ``rate`` Hz from 0, the end included (and the breakpoints, when asked)."""
        if not (isinstance(rate, (int, float)) and 1e-3 <= rate <= 1e4):
            raise ExecutionError(f"rate must be between 0.001 and 10000 Hz, got {rate!r}", "rate")
        n = math.floor(self.duration * rate + 1e-9)
        if n + 2 > 10_000_000:
            raise ExecutionError(f"{n} samples at {rate:g} Hz over {self.duration:.6g} s is more than 10 million",
                                 "rate")
        ts = np.arange(n + 1) / rate
        ts = np.append(ts[ts < self.duration - 1e-12], self.duration)
        if breakpoints:
            ts = np.unique(np.concatenate([ts, self.breakpoints]))
        return ts

    def sample(self, rate: float) -> dict[str, np.ndarray]:
        """At ``rate`` Hz: ``t`` (N,), ``poses`` (N, 3), ``twists`` (N, 3), ``accelerations`` (N, 3), ``commands``
        (N, k): the actuator speeds of ``SteeringFunction.actuators``."""
        ts = self.times(rate)
        states = [self.state_at(float(t)) for t in ts]
        twists = np.array([s[1] for s in states]).reshape(-1, 3)
        m = self.steering.actuators()[0]
        return {"t": ts, "poses": np.array([s[0] for s in states]).reshape(-1, 3), "twists": twists,
                "accelerations": np.array([s[2] for s in states]).reshape(-1, 3), "commands": twists @ m.T}

    def document(self, rate: float) -> dict:
        """JSON-ready samples at ``rate`` Hz (plan.json's ``trajectory``)."""
        s = self.sample(rate)
        _, names, unit = self.steering.actuators()
        return {"rate": float(rate), "margin": self.scaling.margin, "accel": self.scaling.accel,
                "alpha": self.scaling.alpha, "duration": self.duration, "t": s["t"].tolist(),
                "poses": s["poses"].tolist(), "controls": s["twists"].tolist(),
                "commands": {"names": list(names), "unit": unit, "values": s["commands"].tolist()}}


#: how far (m) any point of the footprint moves between the poses at which the speed zones are looked up; the
#: footprint is grown by it there, so that no pose between two of them is in a zone unseen
ZONE_STEP = 0.02


def _zoned(segs: list[Segment], zones, footprint) -> tuple[list[Segment], list[float]]:
    """``segs`` cut where the share of the top speed that ``zones`` (maps.zones.SpeedZones) allow ``footprint``
    changes, and each piece's share: the least over the footprint grown by ZONE_STEP at poses ZONE_STEP apart."""
    reach = max(float(np.hypot(*np.asarray(footprint.shape.exterior.coords).T).max()), 1e-9)
    base = np.asarray(footprint.shape.buffer(ZONE_STEP, quad_segs=4).exterior.coords)
    out, shares = [], []
    for seg in segs:
        vx, vy, w = seg.twist
        dt = ZONE_STEP / max(math.hypot(vx, vy) + reach * abs(w), 1e-12)
        n = max(1, math.ceil(seg.duration / dt))
        ts = np.linspace(0.0, seg.duration, n + 1)
        poses = np.array([twist_pose(*seg.start, vx, vy, w, float(t)) for t in ts[:-1]])
        c, sn = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        xs = poses[:, 0:1] + c * base[:, 0] - sn * base[:, 1]
        ys = poses[:, 1:2] + sn * base[:, 0] + c * base[:, 1]
        limit = zones.limits(shapely.polygons(np.stack([xs, ys], axis=-1)))
        cuts = [0] + [k for k in range(1, n) if limit[k] != limit[k - 1]] + [n]
        for a, b in zip(cuts[:-1], cuts[1:]):
            t0, t1 = float(ts[a]), float(ts[b])
            start = tuple(float(v) for v in poses[a])
            end = seg.end if b == n else tuple(float(v) for v in poses[b])
            share = (t1 - t0) / seg.duration
            out.append(Segment(seg.kind, seg.direction, seg.length * share, seg.angle * share, t1 - t0, start, end,
                               seg.twist))
            shares.append(float(limit[a:b].min()))
    return out, shares


def time_scale(path: Path, steering: SteeringFunction, scaling: TimeScaling | None = None, zones=None,
               footprint=None) -> Trajectory:
    """The time-optimal trajectory along ``path`` whose controls keep ``scaling.margin`` of the limits free and
    respect its acceleration limits (module docstring).  ``zones`` (maps.zones.SpeedZones) with the robot's
    ``footprint``: where any part of the footprint is in a zone, the controls use at most the zone's share of the
    limits (so the speed is at most that share of the top speed)."""
    scaling = scaling or TimeScaling()
    segs = [s for s in path.segments if s.duration > 0.0]
    shares = [1.0] * len(segs)
    if zones is not None:
        if footprint is None:
            raise ExecutionError("speed zones need the robot's footprint", "footprint")
        segs, shares = _zoned(segs, zones, footprint)
    cap = 1.0 - scaling.margin
    twists, extents = [], []
    usages = steering.twist_usage(np.array([s.twist for s in segs]).reshape(-1, 3)) if segs else []
    for s, usage, share in zip(segs, usages, shares):
        usage = float(usage)
        if not usage > 0.0:
            raise ExecutionError(f"a segment of kind {s.kind!r} has no motion but lasts {s.duration:g} s")
        f = cap * share / usage
        twists.append(tuple(float(v) * f for v in s.twist))
        extents.append(s.duration / f)
    speeds = [math.hypot(t[0], t[1]) for t in twists]

    def rate(k: int) -> float:
        """The largest rate of change of piece k's speed share (1/s)."""
        r = math.inf
        if scaling.accel is not None and speeds[k] > 0.0:
            r = scaling.accel / speeds[k]
        if scaling.alpha is not None and twists[k][2] != 0.0:
            r = min(r, scaling.alpha / abs(twists[k][2]))
        return r

    rates = [rate(k) for k in range(len(segs))]
    n = len(segs)
    # j[k]: the linear speed (m/s) at junction k (before piece k); the ends and the junctions that cannot carry
    # a velocity are 0 (without acceleration limits no piece reads it: speed changes at once)
    j = [0.0] * (n + 1)
    caps = [0.0] + [min(speeds[k - 1], speeds[k]) if _carries(twists[k - 1], twists[k]) else 0.0
                    for k in range(1, n)] + [0.0]
    if any(math.isfinite(r) for r in rates):
        for k in range(n):  # forward: as fast as accelerating from the junction before allows
            if speeds[k] > 0.0:
                ua = j[k] / speeds[k]
                j[k + 1] = min(caps[k + 1], math.sqrt(ua * ua + 2.0 * rates[k] * extents[k]) * speeds[k])
        for k in range(n - 1, -1, -1):  # backward: slow enough to brake for the junction after
            if speeds[k] > 0.0:
                ub = j[k + 1] / speeds[k]
                j[k] = min(j[k], math.sqrt(ub * ub + 2.0 * rates[k] * extents[k]) * speeds[k])
    pieces, t0 = [], 0.0
    for k, s in enumerate(segs):
        a, d = rates[k], extents[k]
        if math.isinf(a):
            piece = _Piece(s.start, twists[k], d, 1.0, 1.0, 1.0, 0.0, t0, 0.0, d, 0.0)
        else:
            ua = j[k] / speeds[k] if speeds[k] > 0.0 else 0.0
            ub = j[k + 1] / speeds[k] if speeds[k] > 0.0 else 0.0
            ua, ub = min(ua, 1.0), min(ub, 1.0)
            peak = min(1.0, math.sqrt(0.5 * (ua * ua + ub * ub) + a * d))
            p1, p3 = (peak * peak - ua * ua) / (2.0 * a), (peak * peak - ub * ub) / (2.0 * a)
            cruise = max(0.0, d - p1 - p3)
            piece = _Piece(s.start, twists[k], d, ua, peak, ub, a, t0, (peak - ua) / a,
                           cruise / peak if peak > 0.0 else 0.0, (peak - ub) / a)
        pieces.append(piece)
        t0 += piece.duration
    return Trajectory(path, steering, scaling, pieces)
