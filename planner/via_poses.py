"""Via poses: a path made cheaper by joining two of its poses through a new pose sampled near it.

The shortcut (planner.shortcut) joins poses the path already has; a lattice
plan's poses keep the lattice's headings, gears and cusps, so where the
continuous optimum drives another gear or makes fewer cusps no join of them
finds it.  Here a pose is sampled near the path (its position and heading
perturbed at a random scale, sometimes turned about to the other gear) and the
path between two of its poses replaced by the two steering paths through it
where that is cheaper and collision-free by the exact check; again and again,
until STALL rounds in a row gain nothing or the deadline comes.  One round in
twenty samples about the steering function's own path from the start to the
goal instead, and joins those two: where one obstacle lies across that path,
the optimum is often that path bent round it.  A round whose two poses the
path already joins at the steering function's lower bound between them (to
within STALL_GAIN) samples nothing: no pose could gain there.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from wheelplan.maps.collision import CollisionWorld
from wheelplan.maps.refusal import SampledRefusal
from wheelplan.planner.shortcut import densified, leg_costs, merged
from wheelplan.steering import Path, SteeringFunction
from wheelplan.steering.path import concatenate

#: rounds in a row without a gain that end the search; poses sampled a round; the cheapest of them tried.  On
#: tb3_sandbox, depot and Denver_1_256 (95 problems, bench/lattice.py's) the plans at or below BITstar's (10 s)
#: were 71 without via poses, 78 with perturbations of at least 5 mm and 5 mrad and 82 with 0.5 mm and 0.5 mrad
#: (1,000 rounds, any gain counting), at a median planning time of 0.6 - 2.7 s a map and robot instead of 0.3 -
#: 0.6 s; counting only gains over STALL_GAIN, on Denver_1_256 30 of 33 (31) in 1.1 and 0.6 s (2.7 and 1.6 s).  With
#: 10,000 rounds instead of 1,000 on the three maps at a 5 s limit, 91 of 95 instead of 78, at a median planning time
#: of 1.6 - 4.8 s instead of 0.3 - 1.0 s: the rounds that turn a car's plan to one cusp instead of three, or a diff
#: drive's to drive forward where it backed, are rare draws
STALL, BATCH, TRIED = 10000, 64, 4
#: a round gains (and the count of rounds without a gain starts again) when it lowers the cost by more than this
#: share of it; smaller gains are kept all the same
STALL_GAIN = 1e-6
#: the share of rounds whose join starts at the path's start (or ends at its goal): a start's or goal's turn can
#: only change there
END_SHARE = 0.2
#: the share of sampled poses turned about (the other gear); the scales of the perturbation, log-uniform (m, rad)
TURNED, XY_SCALE, HEADING_SCALE = 0.15, (0.0005, 0.5), (0.0005, 1.0)
#: the share of rounds that join the start to the goal through a pose sampled near the steering function's own
#: path between them (which collides, or the plan would be that path): the optimum among obstacles is often that
#: path bent round the one obstacle on it, on a side or in a gear the lattice's plan does not take, farther from
#: it than its poses are perturbed.  Poses about a path that collides mostly collide too, so in these rounds every
#: cheaper one is asked of the sampled refusal (two batched calls), and the cheapest TRIED it does not refuse are
#: checked exactly.  On depot's diff-drive problem 2 (bench/lattice.py) the plan came from 0.75 % above BITstar's
#: cost to it: backing below the obstacle, as BITstar's does, where the lattice's plan drove forward above it
DIRECT_SHARE = 0.05
#: poses along the path to start from: about this many, evenly spaced (each leg split where its pieces are free)
POSES = 64
#: the share of the cost a via pose must gain to add gear changes: the README's plan once came back with a wiggle of
#: two cusps a fraction of a millimetre long for no gain in its first four digits, which is no better a plan for a robot
CUSP_GAIN = 1e-4


def via_poses(states: list[tuple], legs: list[Path], sf: SteeringFunction, world: CollisionWorld,
              rng: np.random.Generator, deadline: float = math.inf, stall: int | None = None,
              cancel: threading.Event | None = None) -> tuple[list[tuple], list[Path]]:
    """The same start and goal, never a costlier path, its legs the steering paths between its poses (or
    ``legs`` as given, where nothing gained); ``deadline``: time.perf_counter() seconds; ``cancel``: when set, the
    rounds stop (a cancelled plan's worker is free at once, not at its limit)."""
    stall = STALL if stall is None else stall
    given = list(states), list(legs)
    sampled = SampledRefusal(sf, world)
    bound = sf.lower_bound()  # no motion between two poses costs less, so no pair of legs through a third does
    spacing = max(sum(p.length for p in legs) / POSES, 1e-3)
    xy_scale = np.log(XY_SCALE)
    states, legs, _ = densified(*given, sf, world, spacing, deadline)
    costs = list(leg_costs(legs))
    scale = max(1.0, math.fsum(costs))
    least, cusp_gain = STALL_GAIN * scale, CUSP_GAIN * scale
    whole = sf.path(states[0], states[-1])  # the obstacle-free optimum, which an obstacle on it bends
    gained = False
    stale = 0
    while stale < stall and len(states) > 2 and time.perf_counter() < deadline and not (cancel and cancel.is_set()):
        stale += 1
        n = len(states)
        direct = rng.random() < DIRECT_SHARE
        if direct:
            i, j = 0, n - 1
        else:
            i = 0 if rng.random() < END_SHARE else int(rng.integers(0, n - 2))
            j = n - 1 if rng.random() < END_SHARE else int(rng.integers(i + 2, n))
        old = math.fsum(costs[i:j])
        if old - bound(states[i], states[j]) <= least:
            continue  # no pose can gain more than that between these two: the path is about their optimum there
        if direct:
            base = np.asarray(whole.pose_at(rng.random() * whole.duration))
        else:
            base = np.asarray(states[int(rng.integers(i + 1, j))])
        sxy = math.exp(rng.uniform(*xy_scale))
        sth = math.exp(rng.uniform(*np.log(HEADING_SCALE)))
        via = np.empty((BATCH, 3))
        via[:, :2] = base[:2] + rng.normal(0.0, sxy, (BATCH, 2))
        via[:, 2] = base[2] + rng.normal(0.0, sth, BATCH) + math.pi * (rng.random(BATCH) < TURNED)
        via[:, 2] = (via[:, 2] + math.pi) % (2 * math.pi) - math.pi
        qi, qj = np.asarray(states[i]), np.asarray(states[j])
        cost = sf.distance_many(qi, via) + sf.distance_many(via, qj)
        order = np.argsort(cost)
        order = order[cost[order] < old - 1e-9 * max(1.0, old)]
        # about the plan, the cheapest TRIED are the candidates; about the direct path, which collides, most poses
        # collide too: there every cheaper one is put to the refusal, and the cheapest TRIED it passes are tried
        if not direct:
            order = order[:TRIED]
        order = order[~sampled.refused(qi, via[order])]
        order = order[~sampled.refused(via[order], qj)]
        for k in order[:TRIED]:
            if time.perf_counter() >= deadline:
                break
            s = tuple(float(v) for v in via[k])
            a, b = sf.path(states[i], s), sf.path(s, states[j])
            if old - cost[k] <= cusp_gain and _cusps(legs[max(i - 1, 0):i] + [a, b] + legs[j:j + 1]) > \
                    _cusps(legs[max(i - 1, 0):j + 1]):
                continue
            if world.path_free(a) and world.path_free(b):
                new, new_legs, _ = densified([states[i], s, states[j]], [a, b], sf, world, spacing, deadline)
                states = states[:i] + new + states[j + 1:]
                legs = legs[:i] + new_legs + legs[j:]
                costs = costs[:i] + list(leg_costs(new_legs)) + costs[j:]
                if old - cost[k] > least:
                    stale = 0
                gained = True
                break
    # the pieces the poses were taken from, and those the joins were split into, made whole again
    return merged(states, legs, sf, world, deadline) if gained else given


def _cusps(legs: list[Path]) -> int:
    # the gear changes within and between consecutive legs
    return concatenate(legs).cusps
