"""A robot following its trajectory: controller, wheels with noise and slip, odometry (13.4).

Each control period the controller turns the pose it is given (the odometry
estimate, or the truth with ``feedback="truth"``) into a body twist; the
twist becomes actuator speeds u = M V (``SteeringFunction.actuators``: wheel
speeds, or a car's speed and yaw rate).  The wheels turn at u (1 + e_w),
e_w ~ N(0, wheel^2) per wheel and period, which the encoders read; the ground
moves as if they turned at u (1 + e_w)(1 + e_s), e_s ~ N(0, slip^2), which
they do not.  The true chassis moves by the twist F u_ground (F = pinv(M),
13.33) held over the period, integrated exactly; odometry integrates F times
the encoder increments by (13.35, 13.36).  With no noise both are the same
motion, computed by two different formulas.

The control periods are at ``rate`` Hz and also at the trajectory's
breakpoints, where its nominal controls jump.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wheelplan.execution.control import Controller, ReferencePoint, controller, default_controller
from wheelplan.execution.errors import ExecutionError
from wheelplan.execution.trajectory import TimeScaling, Trajectory, time_scale
from wheelplan.steering.base import as_pose, wrap_angles
from wheelplan.steering.kinematics import odometry_step
from wheelplan.steering.path import Path, Segment
from wheelplan.steering.twist import twist_pose


@dataclass(frozen=True)
class Noise:
    """Relative standard deviations per wheel and control period: ``wheel`` (the wheels' speed against the
    command; the encoders see it) and ``slip`` (the ground's motion against the wheels; they do not)."""

    wheel: float = 0.0
    slip: float = 0.0

    def __post_init__(self):
        for name in ("wheel", "slip"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v <= 1.0):
                raise ExecutionError(f"noise {name} must be between 0 and 1 (a share of the wheel speed), got {v!r}",
                                     "noise")


@dataclass
class Simulation:
    """The outcome of :func:`simulate`: times ``t`` (N + 1,); poses ``desired``, ``true``, ``estimate``
    (N + 1, 3); per period the commanded body twists ``controls`` (N, 3), the actuator speeds
    ``wheel_commands`` (N, k) named ``actuator_names`` in ``actuator_unit``, and the true twists ``true_twists``
    (N, 3); ``collision_free``: whether the true motion's swept footprint stayed free (None without a world);
    ``settings``: what it ran with (controller, gains, rate, margin, initial offset, noise, seed, feedback, the
    trajectory's duration), as sim.json gives them."""

    t: np.ndarray
    desired: np.ndarray
    true: np.ndarray
    estimate: np.ndarray
    controls: np.ndarray
    wheel_commands: np.ndarray
    true_twists: np.ndarray
    actuator_names: tuple[str, ...]
    actuator_unit: str
    settings: dict
    collision_free: bool | None = None
    #: the first contact of the true motion: (t s, pose), or None
    first_contact: tuple[float, tuple[float, float, float]] | None = None

    @property
    def controller(self) -> str:
        return self.settings["controller"]

    def errors(self) -> dict[str, np.ndarray]:
        """(N + 1,) at each time: ``position`` (m) and ``heading`` (rad) of the truth against the desired pose,
        ``drift`` (m) of the estimate against the truth."""
        return {"position": np.hypot(*(self.true[:, :2] - self.desired[:, :2]).T),
                "heading": np.abs(wrap_angles(self.true[:, 2] - self.desired[:, 2])),
                "drift": np.hypot(*(self.estimate[:, :2] - self.true[:, :2]).T)}

    def tracking_error(self) -> dict[str, dict[str, float]]:
        """True against desired: ``position`` (m) and ``heading`` (rad), each {max, rms, final}."""
        errors = self.errors()
        return {k: {"max": float(errors[k].max()), "rms": float(math.sqrt(np.mean(errors[k] ** 2))),
                    "final": float(errors[k][-1])} for k in ("position", "heading")}

    def odometry_drift(self) -> dict[str, float]:
        """Estimate against truth (m): {max, final}."""
        d = self.errors()["drift"]
        return {"max": float(d.max()), "final": float(d[-1])}

    def document(self) -> dict:
        """JSON-ready (sim.json): the settings, then the motion and its figures."""
        return {**self.settings, "t": self.t.tolist(), "desired": self.desired.tolist(),
                "true": self.true.tolist(), "estimate": self.estimate.tolist(), "controls": self.controls.tolist(),
                "wheel_commands": {"names": list(self.actuator_names), "unit": self.actuator_unit,
                                   "values": self.wheel_commands.tolist()},
                "tracking_error": self.tracking_error(), "odometry_drift": self.odometry_drift(),
                "collision_free": self.collision_free,
                "first_contact": None if self.first_contact is None else
                {"t": self.first_contact[0], "pose": list(self.first_contact[1])}}


def offset_pose(q, offset) -> tuple[float, float, float]:
    """The pose ``offset`` (dx, dy, dtheta; m, rad, in q's frame) away from ``q``."""
    x, y, th = q
    dx, dy, dth = as_pose(offset, "initial offset")
    c, s = math.cos(th), math.sin(th)
    return as_pose((x + c * dx - s * dy, y + s * dx + c * dy, th + dth))


#: the most control periods one simulation runs (a bound on its work and on its answer's size)
MAX_PERIODS = 2_000_000


def check_periods(trajectory: Trajectory, rate: float, max_periods: int = MAX_PERIODS) -> None:
    """ExecutionError (field ``rate``) when following ``trajectory`` at ``rate`` Hz takes more than
    ``max_periods`` control periods: checked before any work."""
    if trajectory.duration * float(rate) > max_periods:
        raise ExecutionError(f"{trajectory.duration:.6g} s at {rate:g} Hz is more than {max_periods} control "
                             "periods: lower the rate", "rate")


def simulate(ctrl: Controller, rate: float = 50.0, initial_offset=(0.0, 0.0, 0.0), noise: Noise | None = None,
             seed: int = 0, feedback: str = "estimate", world=None, max_periods: int = MAX_PERIODS) -> Simulation:
    """Simulate the robot following ``ctrl.trajectory`` under ``ctrl`` at ``rate`` Hz, from the trajectory's
    start moved by ``initial_offset`` (in the start's frame), the estimate starting at the true pose.
    ``world``: a ``maps.CollisionWorld`` to check the true motion on; more than ``max_periods`` control periods
    are refused before any work."""
    if feedback not in ("estimate", "truth"):
        raise ExecutionError(f"feedback must be estimate or truth, got {feedback!r}", "feedback")
    noise = noise or Noise()
    traj, sf = ctrl.trajectory, ctrl.steering
    check_periods(traj, rate, max_periods)
    ts = traj.times(rate, breakpoints=True)
    if len(ts) < 2:
        raise ExecutionError("the trajectory has no motion to follow (its path is empty)")
    m, names, unit = sf.actuators()
    f = np.linalg.pinv(m)  # body twist (v_x, v_y, omega) per actuator speeds
    f_book = f[[2, 0, 1]]  # odometry_step takes the book's order (omega, v_x, v_y)
    rng = np.random.default_rng(seed)
    n = len(ts) - 1
    desired = np.array([traj.pose_at(float(t)) for t in ts])
    true = np.empty((n + 1, 3))
    est = np.empty((n + 1, 3))
    true[0] = est[0] = offset_pose(desired[0], initial_offset)
    controls, commands, twists = np.empty((n, 3)), np.empty((n, len(names))), np.empty((n, 3))
    for k in range(n):
        t, t1 = float(ts[k]), float(ts[k + 1])
        dt = t1 - t
        seen = est[k] if feedback == "estimate" else true[k]
        v = ctrl.control(t, t1, seen)
        u = m @ v
        u_wheel = u * (1.0 + noise.wheel * rng.standard_normal(len(u))) if noise.wheel else u
        u_ground = u_wheel * (1.0 + noise.slip * rng.standard_normal(len(u))) if noise.slip else u_wheel
        vt = f @ u_ground
        true[k + 1] = twist_pose(*true[k], *vt, dt)
        est[k + 1] = odometry_step(est[k], u_wheel * dt, f_book)
        controls[k], commands[k], twists[k] = v, u, vt
    settings = {"controller": ctrl.name, "gains": list(ctrl.gains), "rate": rate, "margin": traj.scaling.margin,
                "initial_offset": [float(v) for v in initial_offset], "noise": {"wheel": noise.wheel, "slip": noise.slip},
                "seed": seed, "feedback": feedback, "trajectory_duration": traj.duration}
    sim = Simulation(ts, desired, true, est, controls, commands, twists, names, unit, settings)
    if world is not None:
        contact = world.first_collision(true_path(sim))
        sim.collision_free = contact is None
        if contact is not None:
            k = max(contact.segment, 0)
            sim.first_contact = (float(ts[k] + contact.fraction * (ts[k + 1] - ts[k])), contact.pose)
    return sim


def true_path(sim: Simulation) -> Path:
    """The simulated true motion as a steering Path: one constant-twist segment a control period."""
    segs = []
    for k in range(len(sim.t) - 1):
        dt = float(sim.t[k + 1] - sim.t[k])
        vx, vy, w = (float(v) for v in sim.true_twists[k])
        start, end = tuple(float(v) for v in sim.true[k]), tuple(float(v) for v in sim.true[k + 1])
        segs.append(Segment("twist", 1 if vx >= 0.0 else -1, math.hypot(vx, vy) * dt, w * dt, dt, start, end,
                            (vx, vy, w)))
    return Path(tuple(segs), math.nan, "", segs[0].start, segs[-1].end)


def tracker(path: Path, steering, scaling: TimeScaling | None = None, law: str | None = None, gains=None,
            point=None, zones=None, footprint=None) -> Controller:
    """The controller that follows ``path`` time-scaled for ``steering`` (within the speed ``zones`` for the
    robot's ``footprint``, when given): the law ``law`` (the model's default when None) with ``gains`` and, for
    the reference-point law, ``point`` (x_r, y_r) m."""
    traj = time_scale(path, steering, scaling or TimeScaling(), zones, footprint)
    name = law or default_controller(traj)
    if point is not None and name != ReferencePoint.name:
        raise ExecutionError("a reference point is for the reference-point controller", "reference_point")
    return controller(name, traj, gains, **({} if point is None else {"point": tuple(point)}))
