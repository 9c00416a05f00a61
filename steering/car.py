"""What Dubins and Reeds-Shepp share: arcs at the turning radius and straights, at one speed.

A candidate path is up to 5 (curvature sign, signed length) pairs in units of
the turning radius: curvature +1 = L (counter-clockwise), 0 = S, -1 = R; a
negative length is driven in reverse.  The kernels of `dubins` and
`reeds_shepp` choose the best candidate; this module turns it into a Path.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from wheelplan.steering.base import SteeringError, SteeringFunction, as_pose, positive
from wheelplan.steering.models import Parameter
from wheelplan.steering.path import Path, Segment
from wheelplan.steering.twist import relative_pose, twist_pose

#: segments shorter than this (in turning radii) are dropped: they are round-off
ZERO_LENGTH = 1e-12
_LETTER = {1: "L", 0: "S", -1: "R"}


@numba.njit(cache=True)
def car_poses(x0: float, y0: float, t0: float, r: float, kappa: np.ndarray, lengths: np.ndarray, n: int) -> np.ndarray:
    """(n + 1, 3) world poses at the ends of the first n segments, starting at (x0, y0, t0)."""
    out = np.empty((n + 1, 3))
    out[0, 0], out[0, 1], out[0, 2] = x0, y0, t0
    for i in range(n):
        d = 1.0 if lengths[i] >= 0.0 else -1.0
        out[i + 1, 0], out[i + 1, 1], out[i + 1, 2] = twist_pose(
            out[i, 0], out[i, 1], out[i, 2], d, 0.0, kappa[i] * d / r, abs(lengths[i]) * r
        )
    return out


@numba.njit(cache=True)
def to_local(x0: float, y0: float, t0: float, x1: float, y1: float, t1: float, r: float):
    """The goal in the start's frame, scaled to units of the turning radius."""
    dx, dy, dth = relative_pose(x0, y0, t0, x1, y1, t1)
    return dx / r, dy / r, dth


#: the parameters every car model takes (a model may add its own after the second)
CAR_PARAMETERS = (Parameter("turning_radius", 1.0, "m", "least turning radius"),
                  Parameter("speed", 1.0, "m/s", "speed in either gear"),
                  Parameter("wheelbase", None, "m", "for steering angles"))


class CarSteering(SteeringFunction):
    """Base of the car models: arcs at ``turning_radius`` (m) and straights, at ``speed`` (m/s).

    ``wheelbase`` (m, optional) is needed only for steering-angle commands.
    """

    def __init__(self, turning_radius: float, speed: float = 1.0, wheelbase: float | None = None):
        self.turning_radius = positive(turning_radius, "turning_radius")
        self.speed = positive(speed, "speed")
        self.wheelbase = None if wheelbase is None else positive(wheelbase, "wheelbase")

    @classmethod
    def from_car(cls, wheelbase: float, max_steering_angle: float, speed: float = 1.0, **kwargs):
        """The model of a car with ``wheelbase`` (m) and steering limit (rad, in (0, pi/2)).

        The turning radius of the rear-axle midpoint is wheelbase / tan(max_steering_angle).
        """
        wheelbase = positive(wheelbase, "wheelbase")
        psi = positive(max_steering_angle, "max_steering_angle")
        if psi >= math.pi / 2:
            raise SteeringError(f"max_steering_angle must be < pi/2 rad, got {max_steering_angle!r}")
        return cls(wheelbase / math.tan(psi), speed=speed, wheelbase=wheelbase, **kwargs)

    def _build(self, q0, n: int, kappa: np.ndarray, lengths: np.ndarray, cost: float, signed: bool) -> Path:
        r, speed = self.turning_radius, self.speed
        keep = np.abs(lengths[:n]) > ZERO_LENGTH
        kappa, lengths = kappa[:n][keep], lengths[:n][keep]
        m = len(lengths)
        poses = car_poses(q0[0], q0[1], q0[2], r, kappa, lengths, m).tolist()
        segs = []
        word = []
        for i in range(m):
            k, l = int(kappa[i]), float(lengths[i])
            d = 1 if l >= 0.0 else -1
            letter = _LETTER[k]
            word.append(letter + ("+" if d > 0 else "-") if signed else letter)
            segs.append(Segment(letter, d, abs(l) * r, k * l, abs(l) * r / speed,
                                tuple(poses[i]), tuple(poses[i + 1]), (d * speed, 0.0, k * d * speed / r)))
        end = tuple(poses[m]) if m else q0
        return Path(tuple(segs), cost, "".join(word), q0, end)

    def _local(self, q0, q1):
        q0, q1 = as_pose(q0, "q0"), as_pose(q1, "q1")
        return q0, to_local(*q0, *q1, self.turning_radius)

    nav2_motion_model = "ackermann"

    def step_scale(self, q0, q1) -> float:
        return math.hypot(q1[0] - q0[0], q1[1] - q0[1])

    def twist_usage(self, twists) -> np.ndarray:
        return np.abs(np.array(twists, dtype=np.float64, ndmin=2)[:, 0]) / self.speed

    def saturate(self, twists) -> np.ndarray:
        """Speed clipped to the limit (and to forward for a car without reverse), turn rate to the turning radius
        at that speed (the bowtie of Figure 13.11); no sideways motion."""
        t = np.array(twists, dtype=np.float64, ndmin=2)
        v = np.clip(t[:, 0], -self.speed if self.reverses else 0.0, self.speed)
        w = np.clip(t[:, 2], -np.abs(v) / self.turning_radius, np.abs(v) / self.turning_radius)
        return np.stack([v, np.zeros_like(v), w], axis=-1)

    def actuators(self) -> tuple[np.ndarray, tuple[str, ...], str]:
        """The car's encoders: its rear-axle speed (m/s) and its yaw rate (rad/s, from the steering angle)."""
        return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), ("speed", "yaw_rate"), "m/s, rad/s"

    def wheel_commands(self, path: Path) -> dict | None:
        """(speed m/s, steering angle rad) per segment, when the wheelbase is known."""
        return None if self.wheelbase is None or not path.segments else {
            "speed_steering_angle": self.steering_commands(path).tolist()}

    def steering_commands(self, path: Path) -> np.ndarray:
        """(K, 2) per segment: speed v (m/s, negative in reverse) and steering angle psi (rad), by (13.17)."""
        if self.wheelbase is None:
            raise SteeringError("steering angles need the wheelbase: build the model with wheelbase= or from_car()")
        return np.array([(s.twist[0], math.atan(self.wheelbase * s.twist[2] / s.twist[0])) for s in path.segments]).reshape(-1, 2)
