"""The book's trajectory-tracking controllers, each a small class: ``control(t, t_next, q) -> body twist``.

A controller runs once per control period [t, t_next] and holds its command
over it.  Its feedforward is the constant body twist that takes q_d(t) to
q_d(t_next) exactly (the SE(2) logarithm of the step): within a segment of a
trajectory that is the nominal twist (v_d, omega_d), so with no error and no
noise every law reproduces its trajectory at every sample, and the feedback
terms act on the error alone.  Commands are saturated to the model's control
set (``SteeringFunction.saturate``).

- ``feedforward-pi`` (13.11), omnidirectional robots: q_dot = q_dot_d +
  K_p (q_d - q) + K_i int (q_d - q) in the world frame, turned into the body
  twist the wheels drive through H(0) (13.7).  Gains (k_p 1/s, k_i 1/s^2).
- ``reference-point`` (13.29 with 13.21), nonholonomic robots: a point P at
  (x_r, y_r) in the chassis frame (x_r != 0, the distance ahead of the axle)
  tracks its desired trajectory, p_dot_P = p_dot_Pd + k_p (p_Pd - p_P),
  converted to (v, omega) by 13.21.  Gains (k_p 1/s).  Nothing in the law
  keeps the chassis' heading: it may end up reversed (Figure 13.19, right).
  While the trajectory backs up, P is mirrored behind the axle: a point
  ahead of the axle is unstable in reverse.
- ``nonlinear`` (13.30, 13.31), nonholonomic robots: gains (k1 1/m, k2 1/m^2,
  k3 1/m).  As the book states, the law needs v_d != 0 and |phi_e| < pi/2:
  while v_d = 0 (a diff drive's spin in place) the heading is held by
  omega = omega_d - k_hold phi_e and the position along the heading by
  v = -k_hold x_b (k_hold 1/s); phi_e is bounded to +-PHI_E_MAX in the law's
  tan and cos terms.

Frames and units: poses (x, y, theta) in the map frame (m, rad); twists
(v_x, v_y, omega) in the body frame (m/s, rad/s); times in s.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np

from wheelplan.execution.errors import ExecutionError
from wheelplan.execution.trajectory import Trajectory
from wheelplan.steering.base import wrap_angle
from wheelplan.steering.twist import relative_pose, twist_between

#: the bound on |phi_e| in the nonlinear law's tan and cos terms (rad): the law is singular at pi/2
PHI_E_MAX = 1.3


def _gains(name: str, given, names: tuple[str, ...], defaults: tuple[float, ...]) -> tuple[float, ...]:
    if given is None:
        return defaults
    try:
        g = tuple(float(v) for v in given)
    except (TypeError, ValueError):
        raise ExecutionError(f"{name} gains must be numbers ({', '.join(names)}), got {given!r}", "gains") from None
    if len(g) != len(names):
        raise ExecutionError(f"{name} takes {len(names)} gains ({', '.join(names)}), got {len(g)}", "gains")
    for n, v in zip(names, g):
        if not (math.isfinite(v) and 0.0 <= v <= 1e6):
            raise ExecutionError(f"{name} gain {n} must be between 0 and 1e6, got {v!r}", "gains")
    return g


class Controller(ABC):
    """A tracking law for one trajectory: ``control(t, t_next, q)`` is the saturated body twist (3,) to hold
    over [t, t_next] given the pose (estimate) ``q``."""

    #: the name the command line and the service use
    name: str = ""
    #: the gains' names, in the order ``gains`` takes them, and their defaults
    gain_names: tuple[str, ...] = ()
    default_gains: tuple[float, ...] = ()

    def __init__(self, trajectory: Trajectory, gains=None):
        self.trajectory = trajectory
        self.steering = trajectory.steering
        self.gains = _gains(self.name, gains, self.gain_names, self.default_gains)

    def feedforward(self, t: float, t_next: float) -> tuple[tuple[float, float, float], np.ndarray]:
        """(q_d(t), the constant body twist taking q_d(t) to q_d(t_next))."""
        if not t_next > t:
            raise ExecutionError(f"a control period must have t_next > t, got {t!r} and {t_next!r}")
        q0, q1 = self.trajectory.pose_at(t), self.trajectory.pose_at(t_next)
        tw = np.array(twist_between(*relative_pose(*q0, *q1))) / (t_next - t)
        if not self.steering.holonomic:
            tw[1] = 0.0  # round-off: a nonholonomic trajectory has none
        return q0, tw

    def control(self, t: float, t_next: float, q) -> np.ndarray:
        q_d, ff = self.feedforward(t, t_next)
        return self.steering.saturate(self.law(t_next - t, q_d, ff, tuple(float(v) for v in q)))[0]

    @abstractmethod
    def law(self, dt: float, q_d, ff: np.ndarray, q) -> np.ndarray:
        """The unsaturated body twist from the desired pose, the feedforward and the pose."""


class FeedforwardPI(Controller):
    """(13.11) for an omnidirectional robot."""

    name = "feedforward-pi"
    gain_names, default_gains = ("k_p", "k_i"), (1.0, 0.1)

    def __init__(self, trajectory: Trajectory, gains=None):
        super().__init__(trajectory, gains)
        if not self.steering.holonomic:
            raise ExecutionError(f"{self.name} (13.11) is for omnidirectional robots; the {self.steering.name} "
                                 "model is nonholonomic: use nonlinear or reference-point", "controller")
        self._integral = np.zeros(3)

    def law(self, dt, q_d, ff, q):
        kp, ki = self.gains
        e = np.array([q_d[0] - q[0], q_d[1] - q[1], wrap_angle(q_d[2] - q[2])])
        self._integral += e * dt
        cd, sd = math.cos(q_d[2]), math.sin(q_d[2])
        qdot = np.array([cd * ff[0] - sd * ff[1], sd * ff[0] + cd * ff[1], ff[2]]) + kp * e + ki * self._integral
        c, s = math.cos(q[2]), math.sin(q[2])
        return np.array([c * qdot[0] + s * qdot[1], -s * qdot[0] + c * qdot[1], qdot[2]])


class _Nonholonomic(Controller):
    def __init__(self, trajectory: Trajectory, gains=None):
        super().__init__(trajectory, gains)
        if self.steering.holonomic:
            raise ExecutionError(f"{self.name} is for nonholonomic robots; the {self.steering.name} model is "
                                 "omnidirectional: use feedforward-pi", "controller")


class ReferencePoint(_Nonholonomic):
    """(13.29) on a point P at (x_r, y_r) in the chassis frame, converted by (13.21)."""

    name = "reference-point"
    gain_names, default_gains = ("k_p",), (1.0,)

    def __init__(self, trajectory: Trajectory, gains=None, point=(0.3, 0.0)):
        super().__init__(trajectory, gains)
        try:
            self.x_r, self.y_r = (float(v) for v in point)
        except (TypeError, ValueError):
            raise ExecutionError(f"the reference point must be 2 numbers (x_r, y_r) in m, got {point!r}",
                                 "reference_point") from None
        if not (math.isfinite(self.x_r) and math.isfinite(self.y_r)) or abs(self.x_r) < 1e-6:
            raise ExecutionError(f"the reference point's x_r must be finite and not 0 (on the axle 13.21 is "
                                 f"singular), got {point!r}", "reference_point")

    def point(self, q, reverse: bool = False) -> np.ndarray:
        """P's position in the map frame (m) for the chassis pose q (mirrored behind the axle in reverse)."""
        xr = -self.x_r if reverse else self.x_r
        c, s = math.cos(q[2]), math.sin(q[2])
        return np.array([q[0] + c * xr - s * self.y_r, q[1] + s * xr + c * self.y_r])

    def law(self, dt, q_d, ff, q):
        (kp,) = self.gains
        v_d, w_d = ff[0], ff[2]
        # P leads in the direction of travel: a point ahead of the axle is unstable while backing up (the
        # heading's own dynamics diverge), so in reverse it is mirrored behind the axle
        reverse = v_d < 0.0
        xr, yr = (-self.x_r if reverse else self.x_r), self.y_r
        cd, sd = math.cos(q_d[2]), math.sin(q_d[2])
        bx, by = v_d - w_d * yr, w_d * xr  # P's velocity in {d}
        pdot = np.array([cd * bx - sd * by, sd * bx + cd * by]) + kp * (self.point(q_d, reverse) - self.point(q, reverse))
        c, s = math.cos(q[2]), math.sin(q[2])
        v = ((xr * c - yr * s) * pdot[0] + (xr * s + yr * c) * pdot[1]) / xr
        w = (-s * pdot[0] + c * pdot[1]) / xr
        return np.array([v, 0.0, w])


class Nonlinear(_Nonholonomic):
    """(13.30, 13.31), with the hold for v_d = 0 and the bound on phi_e."""

    name = "nonlinear"
    gain_names, default_gains = ("k1", "k2", "k3"), (1.0, 1.0, 1.0)

    def __init__(self, trajectory: Trajectory, gains=None, k_hold: float = 1.0):
        super().__init__(trajectory, gains)
        self.k_hold = _gains(self.name, (k_hold,), ("k_hold",), (1.0,))[0]

    def errors(self, q_d, q) -> tuple[float, float, float]:
        """(phi_e, x_e, y_e) of (13.30)."""
        cd, sd = math.cos(q_d[2]), math.sin(q_d[2])
        dx, dy = q[0] - q_d[0], q[1] - q_d[1]
        return wrap_angle(q[2] - q_d[2]), cd * dx + sd * dy, -sd * dx + cd * dy

    def law(self, dt, q_d, ff, q):
        k1, k2, k3 = self.gains
        v_d, w_d = ff[0], ff[2]
        phi_e, x_e, y_e = self.errors(q_d, q)
        if abs(v_d) < 1e-9:
            c, s = math.cos(q[2]), math.sin(q[2])
            x_b = c * (q[0] - q_d[0]) + s * (q[1] - q_d[1])
            return np.array([-self.k_hold * x_b, 0.0, w_d - self.k_hold * phi_e])
        ph = max(-PHI_E_MAX, min(PHI_E_MAX, phi_e))
        t, c = math.tan(ph), math.cos(ph)
        v = (v_d - k1 * abs(v_d) * (x_e + y_e * t)) / c
        w = w_d - (k2 * v_d * y_e + k3 * abs(v_d) * t) * c * c
        return np.array([v, 0.0, w])


CONTROLLERS: dict[str, type[Controller]] = {c.name: c for c in (Nonlinear, ReferencePoint, FeedforwardPI)}


def controller(name: str, trajectory: Trajectory, gains=None, **options) -> Controller:
    """The controller called ``name`` (CONTROLLERS) for ``trajectory``; ExecutionError naming what is wrong."""
    if name not in CONTROLLERS:
        raise ExecutionError(f"controller must be one of {', '.join(CONTROLLERS)}, got {name!r}", "controller")
    try:
        return CONTROLLERS[name](trajectory, gains, **options)
    except TypeError as e:
        raise ExecutionError(f"bad {name} options: {e}", "controller") from None


def default_controller(trajectory: Trajectory) -> str:
    """The law for the trajectory's model: 13.11 for an omnidirectional robot, 13.31 otherwise."""
    return FeedforwardPI.name if trajectory.steering.holonomic else Nonlinear.name
