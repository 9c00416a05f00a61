"""maps.refusal: a refusal is a proof that the steering function's own path collides."""

import numpy as np
import pytest

from wheelplan import maps
from wheelplan.maps.collision import CollisionWorld
from wheelplan.maps.footprint import Footprint
from wheelplan.maps.refusal import SampledRefusal, steer_samples_free
from wheelplan.steering.compiled import steer_pieces
from wheelplan.planner import Robot
from wheelplan.steering import DiffDrive, Dubins, ReedsShepp


def room():
    occ = np.zeros((60, 80), dtype=bool)
    occ[:, 0] = occ[:, -1] = occ[0, :] = occ[-1, :] = True
    occ[10:45, 30:34] = True
    occ[25:60, 55:58] = True
    return maps.Map.from_grid(occ, 0.05)


@pytest.mark.parametrize("sf", [Dubins(0.4), ReedsShepp(0.4, reverse_penalty=2.0, gear_change_penalty=0.5),
                                DiffDrive(0.5, 1.0), Robot("omni").steering], ids=lambda sf: type(sf).__name__)
def test_a_refusal_is_a_collision_of_the_steering_path(sf, rng):
    m = room()
    world = CollisionWorld(m, Footprint.box(0.3, 0.2))
    refusal = SampledRefusal(sf, world)
    q = rng.uniform((0.1, 0.1, -3.1), (3.9, 2.9, 3.1), (3000, 3))
    q = q[world.are_free(q)]
    refused = passed = 0
    for a, b in zip(q[0::2], q[1::2]):
        free = not refusal.refuses(a, b)
        path = sf.path(a, b)
        # the reference: the steering function's own path, sampled every 5 mm, each pose by the exact check
        sampled_free = bool(world.are_free(path.sample(0.005)).all())
        if not free:
            refused += 1
            assert not world.path_free(path) and not sampled_free
        else:
            passed += 1  # free samples prove nothing: the exact check decides
    assert refused > 50 and passed > 50


@pytest.mark.parametrize("sf", [Dubins(0.4), ReedsShepp(0.4, reverse_penalty=2.0, gear_change_penalty=0.5),
                                DiffDrive(0.5, 1.0), Robot("omni").steering], ids=lambda sf: type(sf).__name__)
def test_the_sampled_pieces_are_the_steering_paths_segments(sf, rng):
    model, pp = sf.kernel_code, sf.kernel_params()
    out = np.zeros((5, 7))
    for a, b in rng.uniform((-3, -3, -3.1), (3, 3, 3.1), (400, 2, 3)):
        segs = [s for s in sf.path(a, b).segments if s.duration > 1e-12]
        n = steer_pieces(model, pp, *map(float, a), b, np.zeros(5), np.zeros(5), np.zeros(5), np.zeros(4, dtype=np.bool_),
                         np.zeros(4), out)
        assert n == len(segs)
        for row, seg in zip(out[:n], segs):
            np.testing.assert_allclose(row[:3], seg.start, atol=1e-9)
            # the same motion; the sampler's time scale is its own (it samples by distance and angle)
            np.testing.assert_allclose(row[3:6] * row[6], np.array(seg.twist) * seg.duration, atol=1e-9)


def test_the_farthest_join_not_refused_is_the_one_a_scan_finds(rng):
    sf = ReedsShepp(0.4)
    world = CollisionWorld(room(), Footprint.box(0.3, 0.2))
    refusal = SampledRefusal(sf, world)
    q = rng.uniform((0.1, 0.1, -3.1), (3.9, 2.9, 3.1), (400, 3))
    q = q[world.are_free(q)]
    wanted = rng.random(len(q)) < 0.7
    found = 0
    for a in q[:30]:
        for lo, hi in ((0, len(q)), (5, 40), (17, 18)):
            expect = next((j for j in range(hi - 1, lo - 1, -1) if wanted[j] and not refusal.refuses(a, q[j])), -1)
            assert refusal.last_unrefused(a, q, wanted, lo, hi) == expect
            found += expect >= 0
        # the batch form (the lattice's start edges) says what the compiled one-pose check says
        assert np.array_equal(refusal.refused(a, q[:40]),
                              [not steer_samples_free(refusal.code, refusal.kp, *map(float, a), b, *refusal.grid,
                                                      *refusal.scratch) for b in q[:40]])
        # and the batch of paths to one pose (the via poses' second legs), and of pairs, the same, path by path
        assert np.array_equal(refusal.refused(q[:40], a), [refusal.refuses(b, a) for b in q[:40]])
        assert np.array_equal(refusal.refused(q[:40], q[40:80]),
                              [refusal.refuses(b, c) for b, c in zip(q[:40], q[40:80])])
    assert found > 10
    assert refusal.refused(q[:40], q[0]).any() and not refusal.refused(q[:40], q[0]).all()
    assert len(refusal.refused(a, q[:0])) == 0
    with pytest.raises(ValueError, match="3 start poses and 2 goal poses"):
        refusal.refused(q[:3], q[:2])


def test_on_a_polygon_map_nothing_is_refused():
    import shapely

    m = maps.Map((0.0, 0.0, 4.0, 3.0), polygons=(shapely.box(1.0, 0.0, 1.2, 3.0),))
    refusal = SampledRefusal(ReedsShepp(0.4), CollisionWorld(m, Footprint.box(0.3, 0.2)))
    a, b = np.array([0.5, 1.5, 0.0]), np.array([3.5, 1.5, 0.0])  # straight through the wall
    assert not refusal.refuses(a, b)
    goals = np.array([b, b, a])
    assert refusal.last_unrefused(a, goals, np.array([True, True, False]), 0, 3) == 1
    assert not refusal.refused(a, goals).any()
    assert not refusal.refused(goals, a).any()
