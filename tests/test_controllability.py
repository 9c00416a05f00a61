"""Lie brackets and the controllability test (13.3.2) against the book's examples and the flows themselves."""

import math

import numpy as np
import pytest

from wheelplan.steering import SteeringError, model
from wheelplan.steering.controllability import controllability, lie_algebra_rank, lie_bracket, lie_products
from wheelplan.steering.twist import twist_pose


def forward(q):  # the book's g1 of Example 13.5, in our order (x, y, theta)
    return np.array([math.cos(q[2]), math.sin(q[2]), 0.0])


def spin(q):  # g2
    return np.array([0.0, 0.0, 1.0])


@pytest.mark.parametrize("theta", [0.0, 0.7, -2.4])
def test_the_bracket_of_forward_and_spin_is_sideways_as_in_example_13_5(theta):
    q = np.array([0.3, -1.2, theta])
    # the book: [g1, g2] = (0, sin phi, -cos phi) in (phi, x, y)
    np.testing.assert_allclose(lie_bracket(forward, spin)(q), [math.sin(theta), -math.cos(theta), 0.0], atol=1e-8)
    np.testing.assert_allclose(lie_bracket(spin, forward)(q), [-math.sin(theta), math.cos(theta), 0.0], atol=1e-8)
    np.testing.assert_allclose(lie_bracket(forward, forward)(q), 0.0, atol=1e-9)


@pytest.mark.parametrize("twists", [((1, 0, 0), (0, 0, 1)), ((1, 0, 2.0), (1, 0, -2.0)), ((0.3, -0.5, 0.2), (1, 1, -1))])
def test_brackets_are_the_commutators_of_the_flows_13_27(twists):
    """(13.27): following g_i then g_j for eps, against g_j then g_i, differs by eps^2 [g_i, g_j] + O(eps^3); the
    flows of constant twists integrated exactly."""
    from wheelplan.steering.controllability import twist_field

    a, b = twists
    q = (0.4, 0.1, 0.9)
    gi, gj = twist_field(a), twist_field(b)
    for eps in (1e-2, 1e-3):
        ij = twist_pose(*twist_pose(*q, *a, eps), *b, eps)
        ji = twist_pose(*twist_pose(*q, *b, eps), *a, eps)
        dq = (np.array(ij) - np.array(ji)) / eps ** 2
        np.testing.assert_allclose(dq, lie_bracket(gi, gj)(np.array(q)), atol=5 * eps)


def test_the_full_unicycle_and_diff_drive_of_examples_13_9_and_13_10():
    r, d = 0.2, 0.3

    def g1(q):  # (phi, x, y, theta): rolling
        return np.array([0.0, r * math.cos(q[0]), r * math.sin(q[0]), 1.0])

    def g2(q):
        return np.array([1.0, 0.0, 0.0, 0.0])

    q = np.array([0.5, 1.0, 2.0, 0.3])
    g3 = lie_bracket(g1, g2)
    g4 = lie_bracket(g2, g3)
    np.testing.assert_allclose(g3(q), [0, r * math.sin(0.5), -r * math.cos(0.5), 0], atol=1e-8)
    np.testing.assert_allclose(g4(q), [0, r * math.cos(0.5), r * math.sin(0.5), 0], atol=1e-6)
    assert np.linalg.det(np.column_stack([g1(q), g2(q), g3(q), g4(q)])) == pytest.approx(-r * r, rel=1e-5)
    assert lie_algebra_rank({"g1": g1, "g2": g2}, q) == (4, 3)

    def left(q):  # (13.14), (phi, x, y, theta_L, theta_R)
        return np.array([-r / (2 * d), r / 2 * math.cos(q[0]), r / 2 * math.sin(q[0]), 1.0, 0.0])

    def right(q):
        return np.array([r / (2 * d), r / 2 * math.cos(q[0]), r / 2 * math.sin(q[0]), 0.0, 1.0])

    rank, _ = lie_algebra_rank({"L": left, "R": right}, np.array([0.2, 0.0, 0.0, 0.0, 0.0]), max_degree=5)
    assert rank == 4  # never more than four: nowhere STLA in five dimensions


@pytest.mark.parametrize("name,params,stla,stlc", [
    ("diff-drive", {}, True, True), ("reeds-shepp", {"turning_radius": 0.5}, True, True),
    ("dubins", {"turning_radius": 0.5}, True, False), ("omni", {}, True, True)])
def test_the_models_as_the_book_classifies_them(name, params, stla, stlc):
    c = controllability(model(name).steering(params), (1.0, -2.0, 0.4))
    assert (c.stla, c.stlc) == (stla, stlc)
    assert c.rank == 3 and c.degree == (1 if name == "omni" else 2)


def test_lie_products_by_degree():
    p = lie_products({"g1": forward, "g2": spin}, 3)
    assert set(p) == {"g1", "g2", "[g1, g2]", "[g1, [g1, g2]]", "[g2, [g1, g2]]"}  # the book's list
    assert len(lie_products({"g1": forward, "g2": spin}, 4)) == 5 + 4
    with pytest.raises(SteeringError, match="degree"):
        lie_products({"g1": forward}, 0)
