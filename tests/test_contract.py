"""The steering contract (DESIGN.md), for every model: properties that hold for any pair of poses."""

import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import pose_error, random_poses
from wheelplan.steering import DiffDrive, Dubins, Omni, ReedsShepp, SteeringError

MODELS = {
    "dubins": Dubins(0.7, speed=2.0),
    "reeds-shepp": ReedsShepp(0.5, speed=1.5),
    "reeds-shepp-penalised": ReedsShepp(0.5, reverse_penalty=2.0, gear_change_penalty=0.3),
    "diff-drive": DiffDrive(0.4, 1.3),
    "omni3": Omni.three_omniwheel(0.05, 0.2, 12.0),
    "mecanum": Omni.four_mecanum(0.05, 0.3, 0.2, 10.0),
}
TIME_COST = {"diff-drive", "omni3", "mecanum"}
coord = st.floats(-6, 6, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False, exclude_max=True)
pose = st.tuples(coord, coord, angle)


@pytest.mark.parametrize("name", MODELS)
@settings(max_examples=int(os.environ.get("WHEELPLAN_EXAMPLES", "150")), deadline=None)
@given(q0=pose, q1=pose, step=st.floats(0.01, 0.5))
def test_path_contract(name, q0, q1, step):
    sf = MODELS[name]
    p = sf.path(q0, q1)
    s = p.sample(step)
    # both ends, exactly integrated
    assert pose_error(s[0], q0) == 0.0
    assert pose_error(s[-1], q1) < 1e-9 and pose_error(p.end, q1) < 1e-9
    # consecutive samples within step in position, and in heading where the robot turns in place
    gaps = np.hypot(*np.diff(s[:, :2], axis=0).T)
    assert gaps.max(initial=0.0) <= step + 1e-12
    if name in TIME_COST:
        dth = np.abs((np.diff(s[:, 2]) + math.pi) % (2 * math.pi) - math.pi)
        assert dth.max(initial=0.0) <= step + 1e-12
    # segments chain, and cost is the sum over segments of what the model minimises
    for a, b in zip(p.segments, p.segments[1:]):
        assert pose_error(a.end, b.start) == 0.0
    if name in TIME_COST:
        assert p.cost == pytest.approx(sum(x.duration for x in p.segments), abs=1e-12)
    elif name != "reeds-shepp-penalised":
        # a car's path drops segments shorter than ZERO_LENGTH turning radii, its cost does not: up to
        # five of them, 0.7e-12 m each here (hypothesis found a path 1.4e-12 m shorter than its cost)
        assert p.cost == pytest.approx(sum(x.length for x in p.segments), abs=1e-11)
    assert p.cost == pytest.approx(sf.distance(q0, q1), abs=1e-12)
    # controls: nonholonomic models never move sideways
    c = p.controls()
    if name not in ("omni3", "mecanum"):
        assert np.all(c[:, 1] == 0.0)
        mid = (s[1:, :2] - s[:-1, :2])
        heading = np.column_stack([np.cos(s[:-1, 2]), np.sin(s[:-1, 2])])
        normal = np.abs(heading[:, 0] * mid[:, 1] - heading[:, 1] * mid[:, 0])
        assert normal.max(initial=0.0) <= 0.5 * step * step / (sf.turning_radius or 1.0) + 1e-9  # arcs only


@pytest.mark.parametrize("name", ["dubins", "reeds-shepp", "diff-drive"])
def test_triangle_inequality(rng, name):
    sf = MODELS[name]
    a, b, c = (random_poses(rng, 3000, 3.0) for _ in range(3))
    assert np.all(sf.distance_many(a, c) <= sf.distance_many(a, b) + sf.distance_many(b, c) + 1e-9)


@pytest.mark.parametrize("name", ["reeds-shepp", "diff-drive", "omni3", "mecanum"])
def test_symmetric(rng, name):
    sf = MODELS[name]
    a, b = random_poses(rng, 3000), random_poses(rng, 3000)
    assert sf.symmetric
    assert np.abs(sf.distance_many(a, b) - sf.distance_many(b, a)).max() < 1e-9


def test_dubins_is_not_symmetric():
    d = MODELS["dubins"]
    assert not d.symmetric
    assert d.distance((0, 0, 0), (1, 0, 0)) == pytest.approx(1.0)
    assert d.distance((1, 0, 0), (0, 0, 0)) > 4.0


@pytest.mark.parametrize("name", MODELS)
def test_distance_many_matches_path_and_broadcasts(rng, name):
    sf = MODELS[name]
    a, b = random_poses(rng, 200), random_poses(rng, 200)
    many = sf.distance_many(a, b)
    assert many.shape == (200,)
    assert np.allclose(many, [sf.path(p, q).cost for p, q in zip(a, b)], atol=1e-12, rtol=0)
    assert np.allclose(sf.distance_many(a[0], b), [sf.distance(a[0], q) for q in b], atol=1e-12, rtol=0)
    assert sf.distance_many(np.zeros((0, 3)), np.zeros((0, 3))).shape == (0,)


@pytest.mark.parametrize("name", MODELS)
def test_bad_input(name):
    sf = MODELS[name]
    for bad in [(0, 0, math.nan), (math.inf, 0, 0), (0, 0), "abc", None]:
        with pytest.raises(SteeringError):
            sf.path(bad, (1, 1, 0))
        with pytest.raises(ValueError):
            sf.distance((1, 1, 0), bad)
    with pytest.raises(SteeringError, match=r"shape \(N, 3\)"):
        sf.distance_many(np.zeros((4, 2)), np.zeros((4, 2)))
    with pytest.raises(SteeringError, match="same length"):
        sf.distance_many(np.zeros((4, 3)), np.zeros((5, 3)))
    with pytest.raises(SteeringError, match="step"):
        sf.path((0, 0, 0), (1, 1, 1)).sample(0.0)


def test_bad_parameters():
    for make, field in [
        (lambda: Dubins(0.0), "turning_radius"),
        (lambda: ReedsShepp(-1.0), "turning_radius"),
        (lambda: ReedsShepp(1.0, reverse_penalty=0.0), "reverse_penalty"),
        (lambda: ReedsShepp(1.0, gear_change_penalty=-1.0), "gear_change_penalty"),
        (lambda: ReedsShepp(math.nan), "turning_radius"),
        (lambda: DiffDrive(1.0, 0.0), "omega_max"),
        (lambda: DiffDrive(math.inf, 1.0), "v_max"),
        (lambda: DiffDrive.from_wheels(0.1, -0.2, 3.0), "half_track"),
        (lambda: Omni.three_omniwheel(0.05, 0.2, 0.0), "u_max"),
    ]:
        with pytest.raises(SteeringError, match=field):
            make()


def test_theta_is_wrapped():
    p = ReedsShepp(1.0).path((0, 0, 3 * math.pi), (1, 0, -3 * math.pi))
    assert p.start[2] == pytest.approx(-math.pi)
    assert -math.pi <= p.sample(0.1)[:, 2].min() and p.sample(0.1)[:, 2].max() < math.pi
