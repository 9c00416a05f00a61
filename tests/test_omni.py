"""Omnidirectional robots: the book's H(0) and F from wheel geometry, wheel limits along paths."""

import math

import numpy as np
import pytest

from conftest import pose_error, random_poses
from wheelplan.steering import Omni, SteeringError, TwistPolyhedron, Wheel
from wheelplan.steering.kinematics import odometry_matrix

S3 = math.sin(math.pi / 3)


def test_three_omniwheel_h0_is_13_9():
    r, d = 0.05, 0.2
    o = Omni.three_omniwheel(r, d, 10.0)
    book = np.array([[-d, 1, 0], [-d, -0.5, -S3], [-d, -0.5, S3]]) / r
    assert np.allclose(o.polyhedron.h0, book, atol=1e-12)
    f_book = r * np.array([[-1 / (3 * d)] * 3, [2 / 3, -1 / 3, -1 / 3], [0, -1 / (2 * S3), 1 / (2 * S3)]])
    assert np.allclose(odometry_matrix(o.wheels), f_book, atol=1e-12)  # (13.32)


def test_four_mecanum_h0_is_13_10():
    r, l, w = 0.05, 0.3, 0.2
    o = Omni.four_mecanum(r, l, w, 10.0)
    book = np.array([[-l - w, 1, -1], [l + w, 1, 1], [l + w, 1, -1], [-l - w, 1, 1]]) / r
    assert np.allclose(o.polyhedron.h0, book, atol=1e-12)
    f_book = r / 4 * np.array([[-1 / (l + w), 1 / (l + w), 1 / (l + w), -1 / (l + w)], [1, 1, 1, 1], [-1, 1, -1, 1]])
    assert np.allclose(odometry_matrix(o.wheels), f_book, atol=1e-12)  # (13.33)


def test_rank_deficient_wheels_are_rejected():
    # three omniwheels all driving along x: nothing can push sideways
    wheels = [Wheel(0.0, 0.0, y, 0.05, 0.0, 10.0) for y in (-0.2, 0.0, 0.2)]
    with pytest.raises(SteeringError, match="rank 2"):
        Omni(wheels)
    with pytest.raises(SteeringError, match="at least 3"):
        Omni(wheels[:2])
    with pytest.raises(SteeringError, match="radius"):
        Wheel(0.0, 0.0, 0.0, -1.0, 0.0, 1.0)


@pytest.mark.parametrize("robot", [Omni.three_omniwheel(0.05, 0.2, 12.0), Omni.four_mecanum(0.04, 0.25, 0.2, 15.0)])
def test_wheel_limits_along_paths(rng, robot):
    q0, q1 = random_poses(rng, 300, 3.0), random_poses(rng, 300, 3.0)
    d = robot.distance_many(q0, q1)
    for a, b, t in zip(q0, q1, d):
        p = robot.path(a, b)
        assert p.cost == pytest.approx(t, rel=1e-12) and p.cost == pytest.approx(p.duration)
        assert pose_error(p.sample(0.05)[-1], b) < 1e-9
        u = np.abs(robot.wheel_speeds(p)) / np.array([w.u_max for w in robot.wheels])
        assert u.max() <= 1 + 1e-12  # no wheel over its limit
        assert u.max() == pytest.approx(1.0, abs=1e-12)  # and at least one at it


def test_constant_twist_is_a_screw(rng):
    o = Omni.four_mecanum(0.05, 0.3, 0.2, 10.0)
    p = o.path((1, 2, 0.3), (2.5, 1.0, -1.2))
    poses = p.sample(0.01)
    # all samples lie on one circle about the screw's fixed point, and the heading changes linearly
    vx, vy, w = p.segments[0].twist
    x0, y0, th = p.start
    cx = x0 - (vy * math.cos(th) + vx * math.sin(th)) / w
    cy = y0 + (vx * math.cos(th) - vy * math.sin(th)) / w
    radii = np.hypot(poses[:, 0] - cx, poses[:, 1] - cy)
    assert np.ptp(radii) < 1e-12
    assert p.length == pytest.approx(math.hypot(vx, vy) * p.duration)


def test_polyhedron():
    poly = TwistPolyhedron(Omni.three_omniwheel(0.05, 0.2, 10.0).wheels)
    n, b = poly.faces()
    assert n.shape == (6, 3) and b.shape == (6,)
    v = np.array([0.3, -0.1, 0.5])
    s = poly.max_scale(v)
    assert poly.contains(s * v) and not poly.contains(1.001 * s * v)
    assert np.max(n @ (s * v) - b) == pytest.approx(0.0, abs=1e-12)
    assert poly.max_scale(np.zeros(3)) == math.inf


def test_polyhedron_corners():
    # the mecanum robot of (13.10) with r = 1, l + w = 1, u_max = 1: |vx| + |vy| + |omega| <= 1 in each wheel
    # combination, an octahedron with corners at the unit axes
    poly = Omni.four_mecanum(1.0, 0.5, 0.5, 1.0).polyhedron
    corners = poly.vertices()
    assert len(corners) == 6
    assert np.allclose(sorted(map(tuple, np.abs(corners).round(12))), sorted([(1, 0, 0)] * 2 + [(0, 1, 0)] * 2 + [(0, 0, 1)] * 2))
    assert np.all(poly.contains(corners))
