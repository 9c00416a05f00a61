"""Steering paths: a sequence of segments, each a constant body twist for a duration."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from wheelplan.steering.base import SteeringError, positive
from wheelplan.steering.twist import segment_poses, twist_poses

Pose = tuple[float, float, float]


class Segment(NamedTuple):
    """One piece of a steering path, at the model's speed limits.

    kind: 'L' or 'R' (arc at the turning radius, left = counter-clockwise), 'S'
    (straight), 'spin' (rotation in place), 'twist' (any constant body twist, omni).
    direction: +1 forward gear, -1 reverse; spins and twists have +1.
    length: distance travelled by the reference point (m, >= 0).
    angle: signed heading change (rad, counter-clockwise positive).
    duration: time at the model's limits (s).
    start, end: world poses (x, y, theta).
    twist: the constant body twist (v_x, v_y, omega) in m/s and rad/s.
    """

    kind: str
    direction: int
    length: float
    angle: float
    duration: float
    start: Pose
    end: Pose
    twist: tuple[float, float, float]


class Path:
    """An exact obstacle-free motion between two poses.

    ``cost`` is what the steering function minimised (length in m for the cars,
    time in s for diff drive and omni); ``length`` (m) and ``duration`` (s) are
    always available.  A zero-length path (start == goal) has no segments.
    """

    __slots__ = ("segments", "cost", "word", "start", "end", "length", "duration")

    def __init__(self, segments: tuple[Segment, ...], cost: float, word: str, start: Pose, end: Pose):
        self.segments = segments
        self.cost = cost
        self.word = word
        self.start = start
        self.end = end
        self.length = math.fsum(s.length for s in segments)
        self.duration = math.fsum(s.duration for s in segments)

    def __repr__(self) -> str:
        return f"Path({self.word or 'empty'}, cost={self.cost:.6g}, length={self.length:.6g} m, duration={self.duration:.6g} s)"

    @property
    def cusps(self) -> int:
        """Number of gear changes between consecutive translating segments."""
        dirs = [s.direction for s in self.segments if s.length > 0.0]
        return sum(1 for a, b in zip(dirs, dirs[1:]) if a != b)

    @property
    def gear(self) -> int:
        """The gear the path ends in: the direction of its last translating segment, 0 if none translates."""
        return next((s.direction for s in reversed(self.segments) if s.length > 1e-12), 0)

    def sample(self, step: float) -> np.ndarray:
        """(N, 3) poses along the path, both ends included.

        Consecutive samples are at most ``step`` metres apart, and at most
        ``step`` radians apart in heading while spinning or twisting.  Arcs are
        integrated exactly.
        """
        counts = self._sample_counts(step)
        if not self.segments:
            return np.array([self.start], dtype=np.float64)
        segs = self.segments
        body = segment_poses(np.array([s.start for s in segs], dtype=np.float64),
                             np.array([s.twist for s in segs], dtype=np.float64), counts,
                             np.array([s.duration for s in segs], dtype=np.float64))
        return np.concatenate([np.array([self.start], dtype=np.float64), body])

    def sample_count(self, step: float) -> int:
        """How many poses :meth:`sample` returns for ``step``, without making them."""
        return 1 + int(self._sample_counts(step).sum())

    def _sample_counts(self, step: float) -> np.ndarray:
        # per segment, the samples after its start: its length (or turn, in place) over the step, rounded up
        step = positive(step, "step")
        extent = np.array([max(s.length, abs(s.angle)) if s.kind in ("spin", "twist") else s.length
                           for s in self.segments], dtype=np.float64)
        return np.maximum(1, np.ceil(extent / step - 1e-12)).astype(np.int64)

    def controls(self) -> np.ndarray:
        """(K, 4) per segment: body twist (v_x, v_y, omega) and duration, in m/s, rad/s, s.

        For the nonholonomic models v_y is 0 and (v_x, omega) are the book's (v, omega).
        """
        if not self.segments:
            return np.zeros((0, 4))
        return np.array([(*s.twist, s.duration) for s in self.segments], dtype=np.float64)

    def pose_at(self, t: float) -> Pose:
        """The pose at time ``t`` (s) from the start, clamped to [0, duration]."""
        if not math.isfinite(t):
            raise SteeringError(f"t must be finite, got {t!r}")
        for seg in self.segments:
            if t <= seg.duration:
                x, y, th = seg.start
                p = twist_poses(x, y, th, *seg.twist, np.array([max(t, 0.0)]))[0]
                return (float(p[0]), float(p[1]), float(p[2]))
            t -= seg.duration
        return self.end


def concatenate(paths) -> Path:
    """One path from consecutive paths (each starting where the previous ends); costs add up."""
    paths = list(paths)
    if not paths:
        raise SteeringError("concatenate needs at least one path")
    segments = tuple(seg for p in paths for seg in p.segments)
    words = [p.word for p in paths if p.word]
    return Path(segments, math.fsum(p.cost for p in paths), " ".join(words), paths[0].start, paths[-1].end)
