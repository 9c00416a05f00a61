"""Shortcutting a sequence of poses with a steering function: join non-adjacent poses where that is free and cheaper."""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from wheelplan.maps.collision import CollisionWorld
from wheelplan.maps.refusal import SampledRefusal
from wheelplan.steering import Path, SteeringFunction


def leg_costs(legs) -> list[float]:
    """The legs' costs, without making the paths of those made only when asked for (a lattice plan's
    planner.lattice.search.PlacedLegs, which knows them all)."""
    costs = getattr(legs, "costs", None)
    return list(costs) if costs is not None else [p.cost for p in legs]


def shortcut(states: list[tuple], legs: Sequence[Path], sf: SteeringFunction, world: CollisionWorld,
             deadline: float = float("inf"), rng: np.random.Generator | None = None) -> tuple[list[tuple], list[Path], int]:
    """Fewer, cheaper waypoints: the same start and goal, never a costlier path.

    Deterministic (rng None): from each kept pose, jump to the farthest later
    pose whose direct steering path is collision-free and cheaper than the way
    through the poses between, in one pass (its result is a fixed point); then,
    as OMPL's shortcutPath joins points inside its path's motions, again over
    poses taken along the legs (DENSE_POSES[k] of them along the path in
    round k, while the rounds gain, up to ROUNDS of them).
    With an rng: random pairs instead, as many as time allows.  Stops at
    ``deadline`` (time.perf_counter seconds).  ``legs``: the path between each
    pair of consecutive poses (the steering function's own, or a lattice
    primitive).  Returns the poses, the legs and the number of exact motion
    checks made (a join that sampled poses prove colliding takes none).
    """
    states = list(states)
    sampled = SampledRefusal(sf, world)
    if rng is None:
        return _refined(states, legs, sf, world, sampled, deadline)
    legs = list(legs)
    checks = 0
    improved = True
    while improved and len(states) > 2 and time.perf_counter() < deadline:
        improved = False
        prefix = np.concatenate([[0.0], np.cumsum([p.cost for p in legs])])
        for _ in range(4 * len(states)):
            if time.perf_counter() >= deadline or len(states) < 3:
                break
            i, j = sorted(rng.choice(len(states), 2, replace=False))
            if j - i < 2:
                continue
            direct = sf.distance(states[i], states[j])
            if direct < prefix[j] - prefix[i] - 1e-9 and not sampled.refuses(states[i], states[j]):
                checks += 1
                path = sf.path(states[i], states[j])
                if world.path_free(path):
                    states = states[:i + 1] + states[j:]
                    legs = legs[:i] + [path] + legs[j:]
                    improved = True
                    break
    return states, legs, checks


#: poses along the path a refining round takes, round after round in turn (other spacings give other joins), and
#: the rounds at most; it stops when a round of each spacing in a row has gained nothing.  On the same 59 raw
#: RRTConnect paths as OMPL's PathSimplifier it is at or below it on 56, median 0.95 - 0.98 of its cost, in 100 -
#: 170 ms a path to OMPL's 21 - 42 ms (bench/ompl_plan.py --simplify; one spacing and 8 rounds: 0.96 - 0.99 in
#: 25 - 45 ms, and up to 18 % dearer plans of the anytime lattice on tb3_sandbox)
DENSE_POSES, ROUNDS = (48, 67, 96), 30


def _refined(states: list[tuple], legs: Sequence[Path], sf: SteeringFunction, world: CollisionWorld,
             sampled: SampledRefusal, deadline: float) -> tuple[list[tuple], list[Path], int]:
    """Farthest joins over the waypoints, then over poses along the legs while that gains and time is left."""
    states, legs, checks = _farthest_joins(states, legs, sf, world, sampled, deadline)
    cost = sum(leg_costs(legs))
    stale = 0
    for k in range(ROUNDS):
        if time.perf_counter() >= deadline or cost <= 0 or stale == len(DENSE_POSES):
            break
        length = sum(p.length for p in legs)
        dense, dense_legs, made = densified(states, legs, sf, world, max(length / DENSE_POSES[k % len(DENSE_POSES)],
                                                                          1e-3), deadline)
        checks += made
        joined, joined_legs, made = _farthest_joins(dense, dense_legs, sf, world, sampled, deadline)
        checks += made
        new = sum(leg_costs(joined_legs))
        if new > cost - 1e-9 * max(1.0, cost):
            stale += 1
            continue
        states, legs, cost, stale = joined, joined_legs, new, 0
    return states, list(legs), checks


def merged(states: list[tuple], legs: Sequence[Path], sf: SteeringFunction, world: CollisionWorld,
           deadline: float = float("inf")) -> tuple[list[tuple], list[Path]]:
    """The same path (its cost no higher by more than round-off) in as few legs as farthest joins that cost no
    more make of it: pieces of one motion become one leg again."""
    states, legs, _ = _farthest_joins(states, legs, sf, world, SampledRefusal(sf, world), deadline, merge=True)
    return states, legs


def densified(states: list[tuple], legs: Sequence[Path], sf: SteeringFunction, world: CollisionWorld,
               spacing: float, deadline: float) -> tuple[list[tuple], list[Path], int]:
    """The same path with poses every ``spacing`` m or so along each leg as waypoints, each piece the steering
    path between them: a leg is split only where its pieces are collision-free by the exact check and cost no
    more than it (a steering function's optimal path's pieces are optimal too; a lattice primitive's need not be)."""
    out, out_legs, checks = [states[0]], [], 0
    for i, leg in enumerate(legs):
        pieces = None
        # (a leg is not split at a cusp its cost charges: the pieces' costs would not)
        if leg.length > 2 * spacing and time.perf_counter() < deadline and not (
                leg.cusps and sf.gear_change_penalty > 0):
            q = leg.sample(spacing)
            q[0], q[-1] = states[i], states[i + 1]
            pieces = [sf.path(tuple(a), tuple(b)) for a, b in zip(q[:-1], q[1:])]
            checks += len(pieces)
            if sum(p.cost for p in pieces) > leg.cost + 1e-9 * max(1.0, leg.cost) or \
                    not all(time.perf_counter() < deadline and world.path_free(p) for p in pieces):
                pieces = None  # (at the deadline the leg stays whole: a long leg's pieces take many checks)
        if pieces is None:
            out.append(states[i + 1])
            out_legs.append(leg)
        else:
            out.extend(p.end for p in pieces[:-1])
            out.append(states[i + 1])
            out_legs.extend(pieces)
    return out, out_legs, checks


def _farthest_joins(states: list[tuple], legs: Sequence[Path], sf: SteeringFunction, world: CollisionWorld,
                    sampled: SampledRefusal, deadline: float, merge: bool = False) -> tuple[list[tuple], list[Path], int]:
    """The deterministic pass of :func:`shortcut` (``merge``: joins that cost no more, not only those that gain,
    to make one leg of pieces of one motion).  One pass is all it takes: a pair the pass went by
    (from a kept pose, every later pose beyond the one it jumped to) was refused by samples, failed the
    exact check, or was no cheaper direct than through the poses between, and a second pass would find
    the same of it (the poses between only get cheaper to go through)."""
    n = len(states)
    if n <= 2:
        return states, list(legs), 0
    prefix = np.concatenate([[0.0], np.cumsum(leg_costs(legs))])
    # a join must gain, or with ``merge`` cost no more (by round-off): one motion for pieces that make one
    slack = 1e-12 * max(1.0, prefix[-1]) if merge else -1e-9
    arr = np.array(states)
    out, out_legs = [states[0]], []
    checks = 0
    i = 0
    while i < n - 1:
        if time.perf_counter() >= deadline:  # the rest as it is: each pose's look costs O(n) distances
            out.extend(states[i + 1:])
            out_legs.extend(legs[i:])
            break
        nxt, path = i + 1, None
        # the farthest later pose the direct path to which is cheaper and not refused by samples
        wanted = np.zeros(n, dtype=bool)
        if i + 2 < n:
            wanted[i + 2:] = sf.distance_many(arr[i], arr[i + 2:]) < prefix[i + 2:] - prefix[i] + slack
        j = n
        while time.perf_counter() < deadline:
            j = sampled.last_unrefused(arr[i], arr, wanted, i + 2, j)
            if j < 0:
                break
            checks += 1
            path = sf.path(states[i], states[j])
            if world.path_free(path):
                nxt = j
                break
        out.append(states[nxt])
        out_legs.append(path if nxt > i + 1 else legs[i])
        i = nxt
    return out, out_legs, checks
