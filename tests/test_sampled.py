"""planner.sampled: a refusal is a proof that the steering function's own path collides."""

import numpy as np
import pytest

import maps
from maps.collision import CollisionWorld
from maps.footprint import Footprint
from planner.sampled import model_of, steer_samples_free
from planner import Robot
from steering import DiffDrive, Dubins, ReedsShepp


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
    occ, res, ox, oy, bounds, pieces, counts, radius, masks, mcounts = world.grid_args()
    model, pp = model_of(sf)
    scratch = (np.zeros(5), np.zeros(5), np.zeros(5), np.zeros(4, dtype=np.bool_), np.zeros(4))
    q = rng.uniform((0.1, 0.1, -3.1), (3.9, 2.9, 3.1), (3000, 3))
    q = q[world.are_free(q)]
    refused = passed = 0
    for a, b in zip(q[0::2], q[1::2]):
        free = steer_samples_free(model, pp, *a, b.copy(), occ, np.ascontiguousarray(world.distance_field), res, ox, oy,
                                  bounds, pieces, counts, radius, masks, mcounts,
                                  world.footprint.circumscribed_radius, *scratch)
        path = sf.path(a, b)
        # the reference: the steering function's own path, sampled every 5 mm, each pose by the exact check
        sampled_free = bool(world.are_free(path.sample(0.005)).all())
        if not free:
            refused += 1
            assert not world.path_free(path) and not sampled_free
        else:
            passed += 1  # free samples prove nothing: the exact check decides
    assert refused > 50 and passed > 50
