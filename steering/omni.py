"""Omnidirectional robots (omniwheels, mecanum wheels): any chassis velocity is allowed (13.7).

Steering joins two poses with the constant body twist whose exponential is
their relative pose (the SE(2) logarithm, heading change in [-pi, pi)), driven
as fast as the wheel speed limits allow: the twist is scaled to the boundary of
the feasible-twist polyhedron.  This is the fastest motion along that screw,
not a proven minimum-time motion between the poses.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from wheelplan.steering.base import KERNEL_OMNI, SteeringError, SteeringFunction, as_pose, pose_pairs
from wheelplan.steering.kinematics import TwistPolyhedron, Wheel
from wheelplan.steering.models import Model, Parameter, register
from wheelplan.steering.path import Path, Segment
from wheelplan.steering.twist import relative_pose, twist_between, twist_pose


@numba.njit(cache=True)
def _unit_twists(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    out = np.empty((q0.shape[0], 3))
    for i in range(q0.shape[0]):
        dx, dy, dth = relative_pose(q0[i, 0], q0[i, 1], q0[i, 2], q1[i, 0], q1[i, 1], q1[i, 2])
        out[i, 0], out[i, 1], out[i, 2] = twist_between(dx, dy, dth)
    return out


class Omni(SteeringFunction):
    """Constant-twist motions of a robot with m >= 3 omni or mecanum wheels.

    ``cost`` and ``duration`` are the time (s) at the wheel speed limits;
    ``length`` is the distance driven by the chassis origin (m).  Symmetric.
    """

    name = "omni"
    holonomic = True
    nav2_motion_model = "omni"
    kernel_code = KERNEL_OMNI

    def __init__(self, wheels):
        wheels = tuple(w if isinstance(w, Wheel) else Wheel(*w) for w in wheels)
        if len(wheels) < 3:
            raise SteeringError(f"an omnidirectional robot needs at least 3 wheels, got {len(wheels)}")
        self.wheels = wheels
        self.polyhedron = TwistPolyhedron(wheels)
        rank = np.linalg.matrix_rank(self.polyhedron.h0)
        if rank < 3:
            raise SteeringError(f"the wheels' H(0) has rank {rank} < 3: some chassis velocities cannot be driven")

    @classmethod
    def three_omniwheel(cls, r: float, d: float, u_max: float) -> "Omni":
        """Three omniwheels of radius r (m) at distance d (m) from the centre, 120 degrees apart (13.9)."""
        return cls([Wheel(a - math.pi / 2, d * math.cos(a), d * math.sin(a), r, 0.0, u_max)
                    for a in (math.pi / 2, -math.pi / 6, 7 * math.pi / 6)])

    @classmethod
    def four_mecanum(cls, r: float, l: float, w: float, u_max: float) -> "Omni":
        """Four mecanum wheels of radius r (m) at (+-l, +-w) (m), rollers at +-45 degrees (13.10)."""
        q = math.pi / 4
        return cls([Wheel(0.0, l, w, r, -q, u_max), Wheel(0.0, l, -w, r, q, u_max),
                    Wheel(0.0, -l, -w, r, -q, u_max), Wheel(0.0, -l, w, r, q, u_max)])

    def path(self, q0, q1) -> Path:
        q0, q1 = as_pose(q0, "q0"), as_pose(q1, "q1")
        v = _unit_twists(np.array([q0]), np.array([q1]))[0]
        t = float(self.polyhedron.usage(v))
        if t == 0.0:
            return Path((), 0.0, "", q0, q0)
        twist = (float(v[0] / t), float(v[1] / t), float(v[2] / t))
        end = twist_pose(*q0, *twist, t)
        seg = Segment("twist", 1, math.hypot(v[0], v[1]), float(v[2]), t, q0, end, twist)
        return Path((seg,), t, "T", q0, end)

    def distance_many(self, Q0, Q1) -> np.ndarray:
        a, b = pose_pairs(Q0, Q1)
        return self.polyhedron.usage(_unit_twists(a, b))

    def limits(self) -> tuple[float, float]:
        """The fastest speed (m/s) and turn rate (rad/s) the wheels allow at all: the largest over the corners
        of the feasible-twist polyhedron (a convex function's maximum over a polytope is at a corner)."""
        corners = self.polyhedron.vertices()
        return float(np.max(np.hypot(corners[:, 0], corners[:, 1]))), float(np.max(np.abs(corners[:, 2])))

    def kernel_params(self) -> np.ndarray:
        return np.array([*self.limits(), 0.0, 0.0])

    def cost_per_metre(self) -> float:
        return 1.0 / self.limits()[0]

    def lower_bound(self):
        """The constant twist is not a proven optimum: the bound is the time at the fastest speed and turn rate."""
        speed, turn = self.limits()

        def omni_bound(q0, q1):
            dth = abs((q1[2] - q0[2] + math.pi) % (2 * math.pi) - math.pi)
            return max(math.hypot(q1[0] - q0[0], q1[1] - q0[1]) / speed, dth / turn)

        return omni_bound

    def twist_usage(self, twists) -> np.ndarray:
        return np.atleast_1d(self.polyhedron.usage(np.array(twists, dtype=np.float64, ndmin=2)))

    def actuators(self) -> tuple[np.ndarray, tuple[str, ...], str]:
        """The wheels' driving speeds u = H(0) V_b (13.8), rad/s."""
        return self.polyhedron.wheel_speeds(np.eye(3)).T, tuple(f"u{i + 1}" for i in range(len(self.wheels))), "rad/s"

    def wheel_commands(self, path: Path) -> dict | None:
        """u_i rad/s per wheel and segment."""
        return {"wheel_speeds": self.wheel_speeds(path).tolist()} if path.segments else None

    def wheel_speeds(self, path: Path) -> np.ndarray:
        """(K, m) wheel driving speeds u = H(0) V_b (rad/s) per segment (13.8)."""
        return self.polyhedron.wheel_speeds(path.controls()[:, :3]).reshape(-1, len(self.wheels))

    def __repr__(self) -> str:
        return f"Omni({len(self.wheels)} wheels)"


def _omni(wheels, wheel_radius, half_length, half_width, wheel_speed_max) -> Omni:
    if wheels == "mecanum":
        return Omni.four_mecanum(wheel_radius, half_length, half_width, wheel_speed_max)
    return Omni.three_omniwheel(wheel_radius, half_length, wheel_speed_max)


register(Model("omni", _omni,
               (Parameter("wheels", "mecanum", "mecanum | three-omniwheel", "the wheel arrangement",
                          ("mecanum", "three-omniwheel")),
                Parameter("wheel_radius", 0.05, "m", "wheel radius"),
                Parameter("half_length", 0.3, "m", "l of (13.10), d of (13.9)"),
                Parameter("half_width", 0.2, "m", "w of (13.10)"),
                Parameter("wheel_speed_max", 10.0, "rad/s", "wheel speed limit")),
               "an omnidirectional robot (mecanum or omni wheels): constant-twist motions, cost in s"))
