"""Mobile manipulation (13.5): the SE(3) pieces against the book's own code library (modern_robotics), the
Jacobian against finite differences of the forward kinematics, tracking by (13.37)."""

import math

import modern_robotics as mr
import numpy as np
import pytest

from wheelplan.execution import ExecutionError
from wheelplan.execution.manipulator import MobileManipulator, adjoint, exp6, log6, track


@pytest.fixture
def rng():
    return np.random.default_rng(135)


def test_exp_log_adjoint_and_the_arm_against_modern_robotics(rng):
    robot = MobileManipulator.youbot()
    for _ in range(20):
        v = rng.normal(size=6) * rng.uniform(0.1, 2.5)
        t = exp6(v)
        np.testing.assert_allclose(t, mr.MatrixExp6(mr.VecTose3(v)), atol=1e-12)
        np.testing.assert_allclose(mr.VecTose3(log6(t)), mr.MatrixLog6(t), atol=1e-9)
        np.testing.assert_allclose(adjoint(t), mr.Adjoint(t), atol=1e-12)
        theta = rng.uniform(-2, 2, 5)
        np.testing.assert_allclose(robot.arm(theta), mr.FKinBody(robot.m_0e, robot.blist, theta), atol=1e-12)
        np.testing.assert_allclose(robot.arm_jacobian(theta), mr.JacobianBody(robot.blist, theta), atol=1e-12)


@pytest.mark.parametrize("make", [MobileManipulator.youbot, MobileManipulator.diff_drive_1r], ids=["youbot", "dd-1R"])
def test_the_mobile_manipulator_jacobian_is_the_derivative_of_the_forward_kinematics(make, rng):
    """Each column of J_e against the end effector's twist when only that wheel or joint turns, by central
    differences of X(q, theta) (the base moved by exactly integrating its wheels' twist)."""
    robot = make()
    h = 1e-5
    for _ in range(5):
        q = tuple(rng.uniform(-3, 3, 3))
        theta = rng.uniform(-1.5, 1.5, robot.joints)
        x = robot.forward(q, theta)
        j = robot.jacobian(theta)
        for i in range(robot.wheels + robot.joints):
            e = np.zeros(robot.wheels + robot.joints)
            e[i] = 1.0
            ends = []
            for sgn in (1, -1):
                q1, th1 = robot.move(q, theta, sgn * e[:robot.wheels], sgn * e[robot.wheels:], h)
                ends.append(log6(np.linalg.inv(x) @ robot.forward(q1, th1)))
            np.testing.assert_allclose(j[:, i], (ends[0] - ends[1]) / (2 * h), atol=1e-6)


def constant_twist_trajectory(x0, twist):
    return lambda t: x0 @ exp6(np.asarray(twist) * t)


def test_the_youbot_tracks_its_end_effector_trajectory_by_13_37():
    robot = MobileManipulator.youbot()
    q0, theta0 = (0.0, 0.0, 0.0), np.array([0.0, -0.4, -0.8, -0.6, 0.0])
    x0 = robot.forward(q0, theta0)
    x_d = constant_twist_trajectory(x0, [0.0, 0.0, 0.2, 0.1, 0.05, 0.02])  # a slow screw motion, in {e}
    exact = track(robot, x_d, q0, theta0, 5.0, rate=100, k_p=1.0)
    assert np.abs(exact.error).max() < 1e-3  # the feedforward alone keeps it on
    off = track(robot, x_d, (0.1, -0.05, 0.1), theta0, 5.0, rate=100, k_p=2.0, k_i=0.1)
    e = np.linalg.norm(off.error, axis=1)
    assert e[0] > 0.1 and e[-1] < e[0] / 10


def test_a_diff_drive_with_a_1r_arm_follows_a_planar_arc():
    """Figure 13.24's kind of robot on a planar arc of the end effector, from an offset start."""
    robot = MobileManipulator.diff_drive_1r()
    theta0 = np.array([0.8])
    x0 = robot.forward((0.0, 0.0, 0.0), theta0)
    x_d = constant_twist_trajectory(x0, [0.0, 0.0, 0.3, 0.4, 0.0, 0.0])
    run = track(robot, x_d, (0.1, 0.1, 0.1), theta0, 8.0, rate=100, k_p=1.5)
    e = np.linalg.norm(run.error, axis=1)
    assert e[-1] < e[0] / 10
    assert np.abs(run.error[:, [0, 1, 5]]).max() < 1e-9  # it stays in the plane


def test_bad_manipulators_and_tracking_are_named():
    with pytest.raises(ExecutionError, match="F must be 3 x m"):
        MobileManipulator(np.zeros((2, 4)), np.eye(4), np.eye(4), np.zeros((6, 1)))
    with pytest.raises(ExecutionError, match="blist"):
        MobileManipulator(np.zeros((3, 4)), np.eye(4), np.eye(4), np.zeros((5, 1)))
    robot = MobileManipulator.youbot()
    with pytest.raises(ExecutionError, match="theta0"):
        track(robot, lambda t: np.eye(4), (0, 0, 0), [0.0, 0.0], 1.0)
    with pytest.raises(ExecutionError, match="rate"):
        track(robot, lambda t: np.eye(4), (0, 0, 0), np.zeros(5), 1.0, rate=0)
    with pytest.raises(ExecutionError, match="duration"):
        track(robot, lambda t: np.eye(4), (0, 0, 0), np.zeros(5), math.inf)


def test_an_arm_on_the_axle_of_a_diff_drive_is_singular_everywhere(rng):
    """Exercise 13.30's point: J_e must have full rank for an arbitrary X_d to be feasible."""
    for mount, rank in ((0.0, 2), (0.5, 3)):
        robot = MobileManipulator.diff_drive_1r(mount=mount)
        for theta in rng.uniform(-3, 3, 5):
            planar = robot.jacobian(np.array([theta]))[[2, 3, 4]]
            assert np.linalg.matrix_rank(planar, tol=1e-9) == rank
