"""Load (or compile, on a first run) every compiled kernel a plan uses, so that planning time is planning.

Apart from the pipeline it exercises: nothing the pipeline imports imports this.
"""

from __future__ import annotations

import numpy as np

from wheelplan.maps import Map
from wheelplan.maps.collision import CollisionWorld
from wheelplan.maps.collision import warm_up as collision_warm_up
from wheelplan.maps.footprint import Footprint
from wheelplan.maps.gridcheck import pack_pieces
from wheelplan.maps.refusal import SampledRefusal
from wheelplan.planner.lattice import open_list as Q
from wheelplan.planner.lattice.swept import _sweep
from wheelplan.planner.pipeline import plan
from wheelplan.planner.problem import Problem
from wheelplan.planner.grid_route import reference_path
from wheelplan.planner.robot import Robot
from wheelplan.planner.via_poses import via_poses
from wheelplan.steering import MODELS


def warm_up() -> None:
    """Load every compiled kernel: each model's steering and refusal, the collision checks, the lattice's."""
    m = Map.from_grid(np.zeros((20, 20), dtype=bool), 0.1)
    for name in MODELS:
        robot = Robot(name)
        sf = robot.steering
        world = CollisionWorld(m, Footprint.box(0.2, 0.1))
        a, b = (0.5, 0.5, 0.0), (1.5, 1.2, 1.0)
        world.path_free(sf.path(a, b))
        world.first_collision(sf.path(a, b))
        refusal = SampledRefusal(sf, world)
        refusal.refuses(a, b)
        refusal.last_unrefused(a, np.array([b]), np.ones(1, dtype=bool), 0, 1)
        for n in (1, 1024):  # the few-pairs kernels, and the cars' threaded ones (from 256 pairs)
            sf.distance_many(np.tile(a, (n, 1)), np.tile(b, (n, 1)))
        sf.distance(a, b)
    CollisionWorld(m, Footprint.circle(0.1)).are_free(np.array([(0.5, 0.5, 0.0)]))
    collision_warm_up()
    reference_path(Map.from_grid(np.zeros((10, 10), dtype=bool), 0.1), (0.2, 0.2, 0.0), (0.8, 0.7, 0.0), 0.05)
    _lattice_warm_up()


def _lattice_warm_up() -> None:
    """The lattice planner's kernels: a tiny plan, a sweep, a table growth."""
    occ = np.zeros((24, 24), dtype=bool)
    occ[8:16, 12] = True
    m = Map.from_grid(occ, 0.1)
    robot = Robot("reeds-shepp", {"turning_radius": 0.3}, Footprint.box(0.3, 0.2))
    # a fixed weight: the same kernels as the anytime search, without the via poses' second of rounds (a warm
    # process that takes it keeps the first command waiting); those rounds' few, after it
    plan(Problem(m, robot, (0.5, 1.2, 0.0), (2.0, 1.2, 0.0), planner="lattice", time_limit=5.0, headings=8,
                 heuristic_weight=1.5))
    sf, states = robot.steering, [(0.5, 0.5, 0.0), (1.2, 2.0, 1.0), (2.0, 0.5, 0.0)]
    via_poses(states, [sf.path(a, b) for a, b in zip(states, states[1:])], sf, CollisionWorld(m, robot.footprint),
              np.random.default_rng(1), stall=5)
    pieces, counts = pack_pieces(Footprint.box(0.3, 0.2))
    _sweep(np.zeros((2, 3)), 0.01, pieces, counts, -1.0, 0.1, 4)
    keys = np.full(4, -1, np.int64)
    keys[1] = 7
    Q.rehash(keys, np.zeros(4), np.zeros(4, np.int64), np.zeros(4, np.int64), np.zeros(4), np.zeros(4, np.int64),
             np.full(8, -1, np.int64), np.zeros(8), np.zeros(8, np.int64), np.zeros(8, np.int64), np.zeros(8),
             np.zeros(8, np.int64))
