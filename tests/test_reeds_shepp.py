"""Reeds-Shepp against OMPL's ReedsSheppStateSpace, and the penalised variant against its own definition."""

import math

import numpy as np
import pytest
from ompl import base as ob

from conftest import ompl_distances, pose_error, random_poses
from wheelplan.steering import ReedsShepp


def rs_ompl(r, q0, q1):
    return ompl_distances(ob.ReedsSheppStateSpace(r), q0, q1)


@pytest.mark.parametrize("r,extent", [(1.0, 5.0), (0.5, 3.0), (2.0, 1.0)])
def test_equals_ompl_on_random_pairs(rng, r, extent):
    q0, q1 = random_poses(rng, 10000, extent), random_poses(rng, 10000, extent)
    got = ReedsShepp(r).distance_many(q0, q1)
    assert np.abs(got - rs_ompl(r, q0, q1)).max() < 1e-9


def degenerate_pairs():
    pi = math.pi
    goals = [
        (0, 0, 0), (1, 0, 0), (-1, 0, 0), (3.7, 0, 0), (-3.7, 0, 0),  # same pose, pure forward, pure reverse
        (0, 0, pi / 2), (0, 0, -pi / 2), (0, 0, pi - 1e-12), (0, 0, -pi),  # turns in place
        (0, 2, pi), (0, -2, -pi), (2, 2, pi / 2), (0, 1, pi), (1, 1, pi / 2), (-1, 1, -pi / 2),
        (1e-9, 0, 0), (0, 1e-9, 0), (0, 0, 1e-9), (1e-7, -1e-7, 1e-7), (-1e-10, 1e-10, -1e-10),
        (4, 0, pi), (0, 4, 0), (2, 0, pi), (1e-6, 2, pi),
    ]
    q0 = np.zeros((len(goals), 3))
    return q0, np.array(goals, dtype=float)


@pytest.mark.parametrize("r", [1.0, 0.25])
def test_equals_ompl_on_degenerate_cases(r):
    q0, q1 = degenerate_pairs()
    q1[:, :2] *= r
    got = ReedsShepp(r).distance_many(q0, q1)
    assert np.abs(got - rs_ompl(r, q0, q1)).max() < 1e-9
    # also away from the origin, rotated
    start = np.array([3.0, -2.0, 1.1])
    c, s = math.cos(start[2]), math.sin(start[2])
    w1 = np.column_stack([start[0] + c * q1[:, 0] - s * q1[:, 1], start[1] + s * q1[:, 0] + c * q1[:, 1], q1[:, 2] + start[2]])
    w0 = np.tile(start, (len(q1), 1))
    assert np.abs(ReedsShepp(r).distance_many(w0, w1) - rs_ompl(r, w0, w1)).max() < 1e-9


def test_simple_cases_by_hand():
    rs = ReedsShepp(1.0)
    assert rs.path((0, 0, 0), (2, 0, 0)).word == "S+"
    p = rs.path((0, 0, 0), (-2, 0, 0))
    assert p.word == "S-" and p.cost == pytest.approx(2.0) and p.segments[0].direction == -1
    assert rs.path((0, 0, 0), (0, 0, 0)).segments == ()
    assert rs.distance((0, 0, 0), (1, 1, math.pi / 2)) == pytest.approx(math.pi / 2)


def test_paths_reach_goal_and_cost_is_ompl(rng):
    rs = ReedsShepp(0.8)
    q0, q1 = random_poses(rng, 1000), random_poses(rng, 1000)
    ref = rs_ompl(0.8, q0, q1)
    words = set()
    for a, b, d in zip(q0, q1, ref):
        p = rs.path(a, b)
        assert abs(p.cost - d) < 1e-9
        assert pose_error(p.sample(0.2)[-1], b) < 1e-9
        words.add(len(p.segments))
    assert words >= {3, 4, 5}


def penalised_cost(path, rp, gp):
    fwd = sum(s.length for s in path.segments if s.direction > 0)
    rev = sum(s.length for s in path.segments if s.direction < 0)
    return fwd + rp * rev + gp * path.cusps


@pytest.mark.parametrize("rp,gp", [(2.0, 0.0), (1.0, 1.5), (3.0, 0.7), (0.6, 0.0)])
def test_penalties(rng, rp, gp):
    plain, pen = ReedsShepp(0.5), ReedsShepp(0.5, reverse_penalty=rp, gear_change_penalty=gp)
    q0, q1 = random_poses(rng, 500, 2.0), random_poses(rng, 500, 2.0)
    d = pen.distance_many(q0, q1)
    for a, b, c in zip(q0, q1, d):
        p = pen.path(a, b)
        assert pose_error(p.sample(0.1)[-1], b) < 1e-9
        # its cost is what the penalties say of its segments, and no worse than the shortest path's
        assert p.cost == pytest.approx(penalised_cost(p, rp, gp), abs=1e-9)
        assert p.cost == pytest.approx(c, abs=1e-12)
        assert p.cost <= penalised_cost(plain.path(a, b), rp, gp) + 1e-9
    assert pen.symmetric == (rp == 1.0)


def test_reverse_penalty_avoids_reversing():
    # straight back 1 m: with a heavy reverse penalty the car loops round forwards instead
    assert ReedsShepp(0.5).path((0, 0, 0), (-1, 0, 0)).word == "S-"
    p = ReedsShepp(0.5, reverse_penalty=10.0).path((0, 0, 0), (-1, 0, 0))
    assert all(s.direction == 1 for s in p.segments)
    assert p.cost == pytest.approx(p.length) and p.cost < 10.0
    # and a gear-change penalty trades cusps for length
    q = ((0, 0, 0), (0.3, 0.6, math.pi))
    assert ReedsShepp(0.5).path(*q).cusps > 0
    assert ReedsShepp(0.5, gear_change_penalty=100.0).path(*q).cusps == 0
