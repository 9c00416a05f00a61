"""Dubins against an independent tangent-circle construction and against OMPL."""

import math

import numpy as np
import pytest
from ompl import base as ob

from conftest import ompl_distances, random_poses
from wheelplan.steering import Dubins

TAU = 2 * math.pi


def _mod(a):
    return a % TAU


def _centre(q, r, side):
    # side +1: left circle, -1: right circle
    x, y, th = q
    return np.array([x - side * r * math.sin(th), y + side * r * math.cos(th)])


def dubins_reference(q0, q1, r):
    """Shortest of the six words, built from circle tangents: a construction independent of the formulas."""
    best = math.inf
    th0, th1 = q0[2], q1[2]
    for s0 in (1, -1):
        for s1 in (1, -1):
            c0, c1 = _centre(q0, r, s0), _centre(q1, r, s1)
            v = c1 - c0
            dist = math.hypot(*v)
            phic = math.atan2(v[1], v[0])
            # CSC: a tangent line leaving circle 0 and joining circle 1
            if s0 == s1:
                psi, s = phic, dist  # outer tangent
            else:
                if dist < 2 * r:
                    psi = None
                else:
                    s = math.sqrt(dist * dist - 4 * r * r)
                    psi = phic + s0 * math.atan2(2 * r, s)
            if psi is not None:
                a0 = _mod(s0 * (psi - th0))
                a1 = _mod(s1 * (th1 - psi))
                best = min(best, r * (a0 + a1) + s)
            # CCC: a middle circle of the other hand tangent to both (only with equal hands)
            if s0 == s1 and dist <= 4 * r:
                h = math.sqrt(max(0.0, 4 * r * r - (dist / 2) ** 2))
                mid = (c0 + c1) / 2
                nrm = np.array([-v[1], v[0]]) / dist if dist > 0 else np.array([1.0, 0.0])
                for sign in (1, -1):
                    cm = mid + sign * h * nrm
                    # heading at a point p on a circle of hand s centred at c: p - c = r (sin psi, -cos psi) * s
                    u1 = (cm - c0) / 2
                    psi1 = math.atan2(s0 * u1[0], -s0 * u1[1])
                    u2 = (cm - c1) / 2
                    psi2 = math.atan2(s1 * u2[0], -s1 * u2[1])
                    a0 = _mod(s0 * (psi1 - th0))
                    am = _mod(-s0 * (psi2 - psi1))
                    a1 = _mod(s1 * (th1 - psi2))
                    best = min(best, r * (a0 + am + a1))
    return best


def test_tangent_construction_is_sound():
    # a straight ahead, a U-turn and a quarter turn, by hand
    assert dubins_reference((0, 0, 0), (3, 0, 0), 1.0) == pytest.approx(3.0)
    assert dubins_reference((0, 0, 0), (0, 2, math.pi), 1.0) == pytest.approx(math.pi)
    assert dubins_reference((0, 0, 0), (1, 1, math.pi / 2), 1.0) == pytest.approx(math.pi / 2)


@pytest.mark.parametrize("r", [1.0, 0.37, 2.5])
def test_equals_exhaustive_six_word_construction(rng, r):
    q0, q1 = random_poses(rng, 2000, 6.0), random_poses(rng, 2000, 6.0)
    got = Dubins(r).distance_many(q0, q1)
    ref = np.array([dubins_reference(a, b, r) for a, b in zip(q0, q1)])
    assert np.abs(got - ref).max() < 1e-9


@pytest.mark.parametrize("r", [1.0, 0.5])
def test_equals_ompl(rng, r):
    q0, q1 = random_poses(rng, 10000), random_poses(rng, 10000)
    ompl = ompl_distances(ob.DubinsStateSpace(r, False), q0, q1)
    assert np.abs(Dubins(r).distance_many(q0, q1) - ompl).max() < 1e-6


def test_words_and_special_cases():
    d = Dubins(1.0)
    assert d.path((0, 0, 0), (0, 0, 0)).cost == 0.0
    assert d.path((0, 0, 0), (0, 0, 0)).segments == ()
    p = d.path((0, 0, 0), (4, 0, 0))
    assert p.word == "S" and p.cost == pytest.approx(4.0)
    # a pure reverse is a loop for a forward-only car
    assert d.distance((0, 0, 0), (-1, 0, 0)) > 1 + math.pi
    assert all(s.direction == 1 for s in d.path((0, 0, 0), (-2, 1, 2)).segments)


def test_every_word_occurs(rng):
    d = Dubins(1.0)
    words = {d.path(a, b).word for a, b in zip(random_poses(rng, 3000, 3.0), random_poses(rng, 3000, 3.0))}
    assert {"LSL", "RSR", "LSR", "RSL", "RLR", "LRL"} <= words
