"""Wheel commands and odometry (13.15, 13.17, 13.32 - 13.36)."""

import math

import numpy as np
import pytest

from conftest import pose_error, random_poses
from wheelplan.steering import DiffDrive, Dubins, Omni, ReedsShepp, SteeringError
from wheelplan.steering.kinematics import (car_steering, diff_drive_wheel_speeds, odometry, odometry_matrix,
                                 odometry_matrix_diff_drive, odometry_step)


def wheel_increments_along(path, wheel_speeds, dt):
    """Wheel-angle increments every dt seconds, never straddling a segment boundary, and the times."""
    incs, times = [], [0.0]
    t = 0.0
    for seg, u in zip(path.segments, wheel_speeds):
        n = max(1, math.ceil(seg.duration / dt))
        for _ in range(n):
            incs.append(u * seg.duration / n)
            t += seg.duration / n
            times.append(t)
    return np.array(incs), times


def test_diff_drive_wheel_speeds_13_15():
    u = diff_drive_wheel_speeds([1.0, 0.0], [0.0, 2.0], wheel_radius=0.1, half_track=0.25)
    assert np.allclose(u, [[10, 10], [-5, 5]])


def test_diff_drive_odometry_reproduces_path(rng):
    r, d = 0.05, 0.2
    dd = DiffDrive.from_wheels(r, d, 8.0)
    F = odometry_matrix_diff_drive(r, d)
    for a, b in zip(random_poses(rng, 20, 2.0), random_poses(rng, 20, 2.0)):
        p = dd.path(a, b)
        incs, times = wheel_increments_along(p, dd.wheel_speeds(p), 0.05)
        est = odometry(a, incs, F)
        ref = np.array([p.pose_at(t) for t in times])
        assert pose_error(est, ref) < 1e-9
        assert pose_error(est[-1], b) < 1e-9


@pytest.mark.parametrize("model", [ReedsShepp(0.6, wheelbase=0.4), Dubins(0.6, wheelbase=0.4)])
def test_car_rear_wheel_odometry_reproduces_path(rng, model):
    # rear wheels of radius 0.1 m, 0.5 m apart, roll like a diff drive's (13.34)
    r, d = 0.1, 0.25
    F = odometry_matrix_diff_drive(r, d)
    for a, b in zip(random_poses(rng, 20, 2.0), random_poses(rng, 20, 2.0)):
        p = model.path(a, b)
        c = p.controls()
        u = diff_drive_wheel_speeds(c[:, 0], c[:, 2], r, d)
        incs, times = wheel_increments_along(p, u, 0.03)
        est = odometry(a, incs, F)
        assert pose_error(est, np.array([p.pose_at(t) for t in times])) < 1e-9


def test_omni_odometry_reproduces_path(rng):
    for o in (Omni.three_omniwheel(0.05, 0.2, 10.0), Omni.four_mecanum(0.05, 0.3, 0.2, 10.0)):
        F = odometry_matrix(o.wheels)
        for a, b in zip(random_poses(rng, 20, 2.0), random_poses(rng, 20, 2.0)):
            p = o.path(a, b)
            incs, times = wheel_increments_along(p, o.wheel_speeds(p), 0.1)
            est = odometry(a, incs, F)
            assert pose_error(est, np.array([p.pose_at(t) for t in times])) < 1e-9


def test_odometry_step_by_hand():
    F = odometry_matrix_diff_drive(1.0, 1.0)
    # both wheels turn 1 rad: 1 m straight ahead
    assert odometry_step((0, 0, math.pi / 2), [1.0, 1.0], F) == pytest.approx((0.0, 1.0, math.pi / 2))
    # wheels opposite by pi/2: spin in place by pi/2
    assert odometry_step((0, 0, 0), [-math.pi / 2, math.pi / 2], F) == pytest.approx((0.0, 0.0, math.pi / 2))


def test_car_steering_13_17():
    rs = ReedsShepp.from_car(wheelbase=2.5, max_steering_angle=math.radians(30))
    assert rs.turning_radius == pytest.approx(2.5 / math.tan(math.radians(30)))
    p = rs.path((0, 0, 0), (3, 4, 2.0))
    cmd = rs.steering_commands(p)
    for (v, psi), seg in zip(cmd, p.segments):
        assert abs(v) == pytest.approx(1.0)
        assert math.copysign(1, v) == seg.direction
        expect = {"L": math.radians(30), "R": -math.radians(30), "S": 0.0}[seg.kind]
        assert psi == pytest.approx(expect)
    with pytest.raises(SteeringError, match="wheelbase"):
        ReedsShepp(1.0).steering_commands(p)
    with pytest.raises(SteeringError, match="turn in place"):
        car_steering([0.0], [1.0], 2.5)
    with pytest.raises(SteeringError, match="max_steering_angle"):
        ReedsShepp.from_car(2.5, math.pi / 2)
