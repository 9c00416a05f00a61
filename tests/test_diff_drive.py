"""Time-optimal diff drive against the book's example and an independent brute-force search."""

import math

import numpy as np
import pytest

from conftest import pose_error, random_poses
from wheelplan.steering import DiffDrive, SteeringError

TAU = 2 * math.pi
KS = (-2, -1, 0, 1, 2)


def _golden(f, lo, hi, iters=90):
    g = (math.sqrt(5) - 1) / 2
    a, b = lo, hi
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iters):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    return min(fc, fd)


def brute_force_time(goal, v, w):
    """Minimum time over spin/straight sequences of up to four segments (TST, STS, TSTS, STST).

    The goal is relative to a start at the origin with heading 0.  Three-segment
    families are solved in closed form for every branch; the four-segment ones
    are minimised over their free spin angle on a dense grid refined by golden
    sections.  Shares nothing with steering.diff_drive.
    """
    gx, gy, gp = goal
    dist = math.hypot(gx, gy)
    best = math.inf
    # TST: spin a, straight s, spin b
    if dist == 0.0:
        best = min(abs((gp + math.pi) % TAU - math.pi) / w, best)
    else:
        base = math.atan2(gy, gx)
        for k in KS:
            a = base + k * math.pi
            s = dist if k % 2 == 0 else -dist
            for m in KS:
                b = gp - a + m * TAU
                best = min(best, (abs(a) + abs(b)) / w + abs(s) / v)
    # STS: straight s1, spin a, straight s2
    for k in KS:
        a = gp + k * TAU
        if abs(math.sin(a)) > 1e-12:
            s2 = gy / math.sin(a)
            s1 = gx - s2 * math.cos(a)
            best = min(best, abs(a) / w + (abs(s1) + abs(s2)) / v)
        elif abs(gy) < 1e-15:
            best = min(best, abs(a) / w + abs(gx) / v)

    def tsts(a, c):
        # spin a, straight s1, spin to heading c, straight s2
        det = math.sin(c - a)
        if abs(det) < 1e-12:
            return math.inf
        s1 = (gx * math.sin(c) - gy * math.cos(c)) / det
        s2 = (gy * math.cos(a) - gx * math.sin(a)) / det
        return (abs(a) + abs(c - a)) / w + (abs(s1) + abs(s2)) / v

    def stst(a, k):
        # straight s1, spin a, straight s2, spin b = gp + 2 pi k - a
        if abs(math.sin(a)) < 1e-12:
            return math.inf
        s2 = gy / math.sin(a)
        s1 = gx - s2 * math.cos(a)
        return (abs(a) + abs(gp + k * TAU - a)) / w + (abs(s1) + abs(s2)) / v

    grid = np.linspace(-TAU, TAU, 4001)
    h = grid[1] - grid[0]
    for k in (-1, 0, 1):
        for fam in (lambda a, k=k: tsts(a, gp + k * TAU), lambda a, k=k: stst(a, k)):
            vals = np.array([fam(a) for a in grid])
            for i in np.argsort(vals)[:6]:
                best = min(best, vals[i], _golden(fam, grid[i] - h, grid[i] + h))
    return best


def test_book_example():
    dd = DiffDrive(1.0, 1.0)
    p = dd.path((0, 0, 0), (1.924, 0.383, -7 * math.pi / 8))
    assert p.word == "FRB"
    assert p.cost == pytest.approx(4.749, abs=5e-4)
    assert p.cost == pytest.approx(4.74908, abs=1e-5)
    # via point: forward about 1, spin right 7 pi / 8, back about 1
    f, r, b = p.segments
    assert f.length == pytest.approx(1.0, abs=1e-3) and r.angle == pytest.approx(-7 * math.pi / 8)
    assert b.direction == -1 and b.length == pytest.approx(1.0, abs=1e-3)
    # the book's non-optimal LFR: pi/16 + 1.962 + 15 pi/16 = 5.103
    lfr = math.pi / 16 + math.hypot(1.924, 0.383) + 15 * math.pi / 16
    assert lfr == pytest.approx(5.103, abs=1e-3) and p.cost < lfr
    assert brute_force_time((1.924, 0.383, -7 * math.pi / 8), 1.0, 1.0) == pytest.approx(p.cost, abs=1e-6)


@pytest.mark.parametrize("v,w", [(1.0, 1.0), (0.5, 2.0), (1.5, 0.4), (0.26, 1.82)])
def test_equals_brute_force(rng, v, w):
    dd = DiffDrive(v, w)
    goals = random_poses(rng, 80, 3.0 * v / w)
    for g in goals:
        p = dd.path((0, 0, 0), g)
        assert p.cost == pytest.approx(brute_force_time(g, v, w), abs=1e-6), g
        assert pose_error(p.sample(0.05)[-1], g) < 1e-9
        assert len(p.segments) <= 4


def test_special_cases():
    dd = DiffDrive(0.5, 2.0)
    assert dd.path((1, 1, 1), (1, 1, 1)).segments == ()
    p = dd.path((0, 0, 0), (0, 0, 1.0))
    assert p.word == "L" and p.cost == pytest.approx(0.5)
    assert dd.path((0, 0, 0), (0, 0, -math.pi)).cost == pytest.approx(math.pi / 2)
    p = dd.path((0, 0, 0), (2, 0, 0))
    assert p.word == "F" and p.cost == pytest.approx(4.0)
    assert dd.path((0, 0, 0), (-2, 0, 0)).word == "B"
    assert dd.distance((0, 0, 0), (0, 3, 0)) == pytest.approx(brute_force_time((0, 3, 0), 0.5, 2.0), abs=1e-6)


def test_from_wheels():
    dd = DiffDrive.from_wheels(wheel_radius=0.05, half_track=0.2, wheel_speed_max=10.0)
    assert dd.v_max == pytest.approx(0.5) and dd.omega_max == pytest.approx(2.5)
    p = dd.path((0, 0, 0), (1.0, 0.5, 2.0))
    u = dd.wheel_speeds(p)
    # every segment runs at a vertex of the diamond: both wheels at the limit
    assert np.allclose(np.abs(u), 10.0)
    with pytest.raises(SteeringError, match="wheel radius"):
        DiffDrive(1, 1).wheel_speeds(p)


def test_ends_at_the_goal_when_the_headings_are_nearly_opposite(rng):
    # the closed forms divide by sin(phi), phi the heading change: near a half turn they had missed the goal
    # by up to a millimetre (hypothesis found (0, 0, 1e-9) -> (1, 0, 3.1415926535897922), 6e-8 m off)
    sf = DiffDrive(0.4, 1.3)
    cases = [((0.0, 0.0, 1e-9), (1.0, 0.0, 3.1415926535897922))]
    for _ in range(3000):
        q0 = rng.uniform((-3, -3, -math.pi), (3, 3, math.pi))
        eps = 10.0 ** rng.uniform(-15, -5) * rng.choice([-1.0, 1.0])
        lateral = 10.0 ** rng.uniform(-16, -6) * rng.choice([-1.0, 1.0])
        d = rng.uniform(0.01, 4.0)
        # the goal on the line of the start's heading, facing back at it (up to eps), a hair off the line
        ahead = np.array([math.cos(q0[2]), math.sin(q0[2])])
        side = np.array([-ahead[1], ahead[0]])
        goal = q0[:2] + d * rng.choice([-1.0, 1.0]) * ahead + lateral * side
        cases.append((tuple(q0), (*goal, q0[2] + math.pi + eps)))
    for q0, q1 in cases:
        p = sf.path(q0, q1)
        assert pose_error(p.sample(0.05)[-1], q1) < 1e-9 and pose_error(p.end, q1) < 1e-9, (q0, q1)
        assert p.cost == pytest.approx(sf.distance(q0, q1), abs=1e-12)
        assert sf.distance(q1, q0) == pytest.approx(p.cost, abs=1e-9)  # symmetric
