"""Mobile manipulation (13.5): a wheeled base carrying an arm, its Jacobian and task-space tracking (13.37).

Frames (Figure 13.23): {s} the space frame, {b} the chassis (height ``z``
above the floor), {0} the arm's base (``t_b0`` from {b}), {e} the end
effector (``m_0e`` from {0} at the arm's home, screw axes ``blist`` in {e},
the body form of the product of exponentials).  Twists are the book's
6-vectors (omega, v) and planar chassis twists (omega, v_x, v_y), also the
book's order, in this module only; the chassis pose q is our (x, y, theta).

``jacobian(theta)`` is J_e = [J_base J_arm] with J_base = [Ad_{T_0e^-1 T_b0^-1}]
F6 and F6 the odometry matrix F (13.33) padded to six rows; J_arm is the body
Jacobian of chapter 5.  ``track`` runs the feedforward + PI law (13.37) turned
into wheel and joint speeds by the pseudo-inverse of J_e.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from wheelplan.execution.errors import ExecutionError
from wheelplan.steering.kinematics import odometry_matrix, odometry_matrix_diff_drive
from wheelplan.steering.twist import twist_pose


def _skew(w) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def exp6(twist) -> np.ndarray:
    """The 4 x 4 transform e^[V] of a 6-vector V = (omega, v) (Rodrigues, Proposition 3.25)."""
    w, v = np.asarray(twist[:3], float), np.asarray(twist[3:], float)
    th = float(np.linalg.norm(w))
    t = np.eye(4)
    if th < 1e-12:
        t[:3, 3] = v
        return t
    k = _skew(w / th)
    t[:3, :3] = np.eye(3) + math.sin(th) * k + (1 - math.cos(th)) * k @ k
    g = np.eye(3) * th + (1 - math.cos(th)) * k + (th - math.sin(th)) * k @ k
    t[:3, 3] = g @ (v / th)
    return t


def log6(t: np.ndarray) -> np.ndarray:
    """The 6-vector V with e^[V] = T (Algorithm 3.2 of chapter 3's matrix logarithm)."""
    r, p = t[:3, :3], t[:3, 3]
    c = max(-1.0, min(1.0, (np.trace(r) - 1.0) / 2.0))
    th = math.acos(c)
    if th < 1e-9:
        return np.concatenate([np.zeros(3), p])
    if math.pi - th < 1e-6:  # near pi: the axis from the symmetric part
        m = (r + np.eye(3)) / 2.0
        axis = np.sqrt(np.maximum(np.diag(m), 0.0))
        i = int(np.argmax(axis))
        axis = m[:, i] / math.sqrt(m[i, i])
        w = axis * th
    else:
        w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) * th / (2 * math.sin(th))
    k = _skew(w / th)
    ginv = np.eye(3) / th - k / 2.0 + (1.0 / th - 0.5 / math.tan(th / 2.0)) * k @ k
    return np.concatenate([w, ginv @ p * th])


def adjoint(t: np.ndarray) -> np.ndarray:
    """[Ad_T], 6 x 6, for twists (omega, v)."""
    r, p = t[:3, :3], t[:3, 3]
    out = np.zeros((6, 6))
    out[:3, :3] = r
    out[3:, 3:] = r
    out[3:, :3] = _skew(p) @ r
    return out


def inverse(t: np.ndarray) -> np.ndarray:
    r, p = t[:3, :3], t[:3, 3]
    out = np.eye(4)
    out[:3, :3] = r.T
    out[:3, 3] = -r.T @ p
    return out


@dataclass(frozen=True)
class MobileManipulator:
    """A base whose chassis twist is V_b = F u (``f``: 3 x m, book order (omega, v_x, v_y) per wheel speed,
    rad/s) with an arm of screw axes ``blist`` (6 x n, in {e}) and home ``m_0e``, mounted at ``t_b0``;
    ``z`` (m) the height of {b}; ``joint_limits`` (n x 2, rad) optional."""

    f: np.ndarray
    t_b0: np.ndarray
    m_0e: np.ndarray
    blist: np.ndarray
    z: float = 0.0
    joint_limits: np.ndarray | None = field(default=None)

    def __post_init__(self):
        f = np.asarray(self.f, float)
        if f.ndim != 2 or f.shape[0] != 3:
            raise ExecutionError(f"F must be 3 x m (omega, v_x, v_y per wheel speed), got shape {f.shape}")
        b = np.asarray(self.blist, float)
        if b.ndim != 2 or b.shape[0] != 6:
            raise ExecutionError(f"blist must be 6 x n (a screw axis a column), got shape {b.shape}")
        for name in ("t_b0", "m_0e"):
            if np.asarray(getattr(self, name)).shape != (4, 4):
                raise ExecutionError(f"{name} must be a 4 x 4 transform")

    @classmethod
    def youbot(cls, wheel_radius: float = 0.0475, half_length: float = 0.235, half_width: float = 0.15,
               z: float = 0.0963, t_b0=None, m_0e=None, blist=None) -> "MobileManipulator":
        """The book's kind of mobile manipulator (its capstone's KUKA youBot): four mecanum wheels of radius r
        at (+-l, +-w), a 5-joint arm; dimensions in m, every one a parameter."""
        from wheelplan.steering.omni import Omni

        base = Omni.four_mecanum(wheel_radius, half_length, half_width, 1.0)
        t_b0 = np.array([[1, 0, 0, 0.1662], [0, 1, 0, 0], [0, 0, 1, 0.0026], [0, 0, 0, 1]], float) if t_b0 is None else t_b0
        m_0e = np.array([[1, 0, 0, 0.033], [0, 1, 0, 0], [0, 0, 1, 0.6546], [0, 0, 0, 1]], float) if m_0e is None else m_0e
        if blist is None:
            blist = np.array([[0, 0, 1, 0, 0.033, 0], [0, -1, 0, -0.5076, 0, 0], [0, -1, 0, -0.3526, 0, 0],
                              [0, -1, 0, -0.2176, 0, 0], [0, 0, 1, 0, 0, 0]], float).T
        return cls(odometry_matrix(base.wheels), t_b0, m_0e, blist, z)

    @classmethod
    def diff_drive_1r(cls, wheel_radius: float = 0.2, half_track: float = 0.5, arm: float = 1.0,
                      mount: float = 0.5) -> "MobileManipulator":
        """Figure 13.24's kind: a diff drive carrying a planar 1R arm of length ``arm`` (m) at ``mount`` m ahead
        of the axle (on the axle, mount 0, turning the base and turning the joint move the end effector alike:
        J_e is singular everywhere)."""
        t_b0 = np.eye(4)
        t_b0[0, 3] = mount
        m_0e = np.eye(4)
        m_0e[0, 3] = arm
        blist = np.array([[0, 0, 1, 0, arm, 0]], float).T
        return cls(odometry_matrix_diff_drive(wheel_radius, half_track), t_b0, m_0e, blist)

    @property
    def wheels(self) -> int:
        return self.f.shape[1]

    @property
    def joints(self) -> int:
        return self.blist.shape[1]

    def chassis(self, q) -> np.ndarray:
        """T_sb(q) for q = (x, y, theta)."""
        x, y, th = q
        c, s = math.cos(th), math.sin(th)
        return np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, self.z], [0, 0, 0, 1]])

    def arm(self, theta) -> np.ndarray:
        """T_0e(theta) = M e^[B1 th1] ... e^[Bn thn] (body product of exponentials)."""
        t = np.array(self.m_0e, float)
        for b, th in zip(np.asarray(self.blist, float).T, theta):
            t = t @ exp6(b * th)
        return t

    def forward(self, q, theta) -> np.ndarray:
        """X = T_sb(q) T_b0 T_0e(theta): the end effector in {s}."""
        return self.chassis(q) @ self.t_b0 @ self.arm(theta)

    def arm_jacobian(self, theta) -> np.ndarray:
        """The arm's body Jacobian J_b(theta) (6 x n), chapter 5."""
        b = np.asarray(self.blist, float)
        n = b.shape[1]
        j = np.zeros((6, n))
        t = np.eye(4)
        for i in range(n - 1, -1, -1):
            j[:, i] = adjoint(t) @ b[:, i]
            t = t @ exp6(-b[:, i] * theta[i])
        return j

    def jacobian(self, theta) -> np.ndarray:
        """J_e(theta) = [J_base J_arm] (6 x (m + n)): the end-effector twist in {e} per (u, theta_dot)."""
        f6 = np.zeros((6, self.wheels))
        f6[2:5] = self.f
        t_eb = inverse(self.arm(theta)) @ inverse(self.t_b0)
        return np.hstack([adjoint(t_eb) @ f6, self.arm_jacobian(theta)])

    def move(self, q, theta, u, theta_dot, dt: float) -> tuple[tuple[float, float, float], np.ndarray]:
        """The chassis and the joints after wheel speeds u and joint speeds theta_dot held for dt s (the chassis
        twist F u integrated exactly)."""
        w, vx, vy = np.asarray(self.f, float) @ np.asarray(u, float)
        return twist_pose(*q, vx, vy, w, dt), np.asarray(theta, float) + np.asarray(theta_dot, float) * dt


@dataclass
class Tracking:
    """``t`` (N + 1,); the end effector's errors ``error`` (N + 1, 6): log(X^-1 X_d) (rad, m); the base poses
    ``q`` (N + 1, 3), the joints ``theta`` (N + 1, n) and the commands ``speeds`` (N, m + n): wheels then joints."""

    t: np.ndarray
    error: np.ndarray
    q: np.ndarray
    theta: np.ndarray
    speeds: np.ndarray


def track(robot: MobileManipulator, x_d: Callable[[float], np.ndarray], q0, theta0, duration: float,
          rate: float = 100.0, k_p: float = 1.0, k_i: float = 0.0) -> Tracking:
    """Follow the end-effector trajectory ``x_d(t)`` (4 x 4 in {s}) for ``duration`` s from the base pose q0 and
    joints theta0 with (13.37): V = [Ad_{X^-1 X_d}] V_d + K_p X_err + K_i int X_err, V_d from X_d over the control
    period, [u; theta_dot] = pinv(J_e) V."""
    if not (isinstance(rate, (int, float)) and 1.0 <= rate <= 1e4):
        raise ExecutionError(f"rate must be between 1 and 10000 Hz, got {rate!r}")
    if not (isinstance(duration, (int, float)) and 0.0 < duration * rate <= 2_000_000):
        raise ExecutionError(f"duration must be > 0 s and at most 2 million control periods, got {duration!r}")
    n = max(1, math.ceil(duration * rate - 1e-9))
    ts = np.linspace(0.0, duration, n + 1)
    q, theta = tuple(float(v) for v in q0), np.asarray(theta0, float)
    if theta.shape != (robot.joints,):
        raise ExecutionError(f"theta0 must have {robot.joints} joint angles, got {theta.shape}")
    integral = np.zeros(6)
    errs, qs, ths, speeds = [], [q], [theta], []
    for k in range(n):
        dt = ts[k + 1] - ts[k]
        x = robot.forward(q, theta)
        xd, xd_next = x_d(ts[k]), x_d(ts[k + 1])
        v_d = log6(inverse(xd) @ xd_next) / dt
        err = log6(inverse(x) @ xd)
        integral += err * dt
        v = adjoint(inverse(x) @ xd) @ v_d + k_p * err + k_i * integral
        s = np.linalg.pinv(robot.jacobian(theta)) @ v
        q, theta = robot.move(q, theta, s[:robot.wheels], s[robot.wheels:], dt)
        errs.append(err)
        qs.append(tuple(float(c) for c in q))
        ths.append(theta)
        speeds.append(s)
    errs.append(log6(inverse(robot.forward(q, theta)) @ x_d(ts[-1])))
    return Tracking(ts, np.array(errs), np.array(qs), np.array(ths), np.array(speeds))
