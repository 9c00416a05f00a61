"""Wheel-level kinematics: wheel commands from chassis controls, feasible twists, odometry.

Body twists are (v_x, v_y, omega) in m/s and rad/s, the order of our poses;
the book writes V_b = (omega_bz, v_bx, v_by) and the conversion happens here only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wheelplan.steering.base import SteeringError, as_pose, positive, wrap_angle


@dataclass(frozen=True)
class Wheel:
    """One omniwheel or mecanum wheel in the chassis frame {b} (Figure 13.4).

    beta: driving direction (rad); x, y: wheel centre (m); radius (m);
    gamma: sliding direction of the rollers (rad; 0 omniwheel, +-pi/4 mecanum);
    u_max: driving speed limit (rad/s).
    """

    beta: float
    x: float
    y: float
    radius: float
    gamma: float
    u_max: float

    def __post_init__(self):
        for f in ("beta", "x", "y", "gamma"):
            if not math.isfinite(getattr(self, f)):
                raise SteeringError(f"wheel {f} must be finite, got {getattr(self, f)!r}")
        positive(self.radius, "wheel radius")
        positive(self.u_max, "wheel u_max")
        if abs(math.cos(self.gamma)) < 1e-9:
            raise SteeringError(f"wheel gamma must not be +-pi/2 (rollers along the drive), got {self.gamma!r}")


def h_row(w: Wheel, phi: float = 0.0) -> np.ndarray:
    """h_i(phi) of (13.6): wheel speed (rad/s) per chassis velocity (phi_dot, x_dot, y_dot), book order."""
    bg = w.beta + w.gamma
    return np.array(
        [w.x * math.sin(bg) - w.y * math.cos(bg), math.cos(bg + phi), math.sin(bg + phi)]
    ) / (w.radius * math.cos(w.gamma))


def h_matrix(wheels, phi: float = 0.0) -> np.ndarray:
    """H(phi) (m x 3) of (13.7), columns in the book's order (phi_dot, x_dot, y_dot); H(0) maps V_b (13.8)."""
    return np.array([h_row(w, phi) for w in wheels])


class TwistPolyhedron:
    """The convex set of body twists the wheels allow: |h_i(0) V_b| <= u_max_i (section 13.2.1).

    It has 2m faces, planes with normals +-h_i(0) at offsets u_max_i.  Twists are
    given as (v_x, v_y, omega).
    """

    def __init__(self, wheels):
        self.wheels = tuple(wheels)
        self.h0 = h_matrix(self.wheels)
        self.u_max = np.array([w.u_max for w in self.wheels])
        # columns reordered to our (v_x, v_y, omega)
        self._a = self.h0[:, [1, 2, 0]]

    def faces(self) -> tuple[np.ndarray, np.ndarray]:
        """(2m, 3) outward normals n and (2m,) offsets b: a twist V is feasible iff n @ V <= b."""
        return np.vstack([self._a, -self._a]), np.concatenate([self.u_max, self.u_max])

    def wheel_speeds(self, twist) -> np.ndarray:
        """Wheel speeds u = H(0) V_b (rad/s) for twists (..., 3) as (v_x, v_y, omega)."""
        return np.asarray(twist, dtype=np.float64) @ self._a.T

    def usage(self, twist) -> np.ndarray:
        """max_i |u_i| / u_max_i for twists (..., 3): <= 1 exactly when feasible."""
        return np.max(np.abs(self.wheel_speeds(twist)) / self.u_max, axis=-1)

    def contains(self, twist, tol: float = 1e-12) -> bool | np.ndarray:
        """Whether the twist(s) respect every wheel's speed limit."""
        return self.usage(twist) <= 1.0 + tol

    def vertices(self) -> np.ndarray:
        """(K, 3) corners of the polyhedron, as (v_x, v_y, omega): every feasible point of three face planes."""
        import itertools

        n, b = self.faces()
        out = []
        for i, j, k in itertools.combinations(range(len(b)), 3):
            a = n[[i, j, k]]
            if abs(np.linalg.det(a)) < 1e-12:
                continue
            v = np.linalg.solve(a, b[[i, j, k]])
            if np.all(n @ v <= b + 1e-9 * np.maximum(1.0, np.abs(b))):
                out.append(v)
        return np.unique(np.round(np.array(out), 12), axis=0)

    def max_scale(self, twist) -> float | np.ndarray:
        """The largest s with s * twist feasible (inf for the zero twist)."""
        u = self.usage(twist)
        with np.errstate(divide="ignore"):
            return 1.0 / u


def diff_drive_wheel_speeds(v, omega, wheel_radius: float, half_track: float) -> np.ndarray:
    """(..., 2) wheel speeds (u_L, u_R) in rad/s for chassis speed v (m/s) and rate omega (rad/s).

    u_L = (v - omega d) / r, u_R = (v + omega d) / r (below 13.21 of the book).
    """
    r, d = positive(wheel_radius, "wheel_radius"), positive(half_track, "half_track")
    v, omega = np.asarray(v, dtype=np.float64), np.asarray(omega, dtype=np.float64)
    return np.stack([(v - omega * d) / r, (v + omega * d) / r], axis=-1)


def car_steering(v, omega, wheelbase: float) -> np.ndarray:
    """(..., 2) car commands (v, psi): speed (m/s) and steering angle psi = atan(l omega / v) (rad) (13.17)."""
    l = positive(wheelbase, "wheelbase")
    v, omega = np.asarray(v, dtype=np.float64), np.asarray(omega, dtype=np.float64)
    if np.any((v == 0.0) & (omega != 0.0)):
        raise SteeringError("a car cannot turn in place: omega != 0 with v == 0")
    with np.errstate(divide="ignore", invalid="ignore"):
        psi = np.where(v == 0.0, 0.0, np.arctan(l * omega / np.where(v == 0.0, 1.0, v)))
    return np.stack([v, psi], axis=-1)


def odometry_matrix_diff_drive(wheel_radius: float, half_track: float) -> np.ndarray:
    """F of (13.34): V_b (book order omega, v_x, v_y) per wheel-angle increments (dtheta_L, dtheta_R)."""
    r, d = positive(wheel_radius, "wheel_radius"), positive(half_track, "half_track")
    return r * np.array([[-1.0 / (2.0 * d), 1.0 / (2.0 * d)], [0.5, 0.5], [0.0, 0.0]])


def odometry_matrix(wheels) -> np.ndarray:
    """F = pinv(H(0)) of (13.32, 13.33): V_b (book order) per wheel-angle increments of omni wheels."""
    return np.linalg.pinv(h_matrix(wheels))


def odometry_step(q, dtheta, F: np.ndarray) -> tuple[float, float, float]:
    """The new chassis pose (x, y, theta) after wheel-angle increments ``dtheta`` (rad), by (13.35, 13.36).

    The wheel speeds are taken constant over the interval, so the body twist
    V_b = F dtheta is too and its exponential is exact.
    """
    x, y, th = as_pose(q, "q")
    w, vx, vy = (np.asarray(F, dtype=np.float64) @ np.asarray(dtheta, dtype=np.float64)).tolist()
    if w == 0.0:
        dxb, dyb = vx, vy
    else:
        dxb = (vx * math.sin(w) + vy * (math.cos(w) - 1.0)) / w
        dyb = (vy * math.sin(w) + vx * (1.0 - math.cos(w))) / w
    c, s = math.cos(th), math.sin(th)
    return (x + c * dxb - s * dyb, y + s * dxb + c * dyb, wrap_angle(th + w))


def odometry(q0, increments, F: np.ndarray) -> np.ndarray:
    """(K + 1, 3) poses from q0 through K successive wheel-angle increments (K, m)."""
    out = [as_pose(q0, "q0")]
    for dth in np.asarray(increments, dtype=np.float64):
        out.append(odometry_step(out[-1], dth, F))
    return np.array(out)
