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
    through the poses between, in one pass (its result is a fixed point).
    With an rng: random pairs instead, as many as time allows.  Stops at
    ``deadline`` (time.perf_counter seconds).  ``legs``: the path between each
    pair of consecutive poses (the steering function's own, or a lattice
    primitive).  Returns the poses, the legs and the number of exact motion
    checks made (a join that sampled poses prove colliding takes none).
    """
    states = list(states)
    sampled = SampledRefusal(sf, world)
    if rng is None:
        return _farthest_joins(states, legs, sf, world, sampled, deadline)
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


def _farthest_joins(states: list[tuple], legs: Sequence[Path], sf: SteeringFunction, world: CollisionWorld,
                    sampled: SampledRefusal, deadline: float) -> tuple[list[tuple], list[Path], int]:
    """The deterministic pass of :func:`shortcut`.  One pass is all it takes: a pair the pass went by
    (from a kept pose, every later pose beyond the one it jumped to) was refused by samples, failed the
    exact check, or was no cheaper direct than through the poses between, and a second pass would find
    the same of it (the poses between only get cheaper to go through)."""
    n = len(states)
    if n <= 2:
        return states, list(legs), 0
    prefix = np.concatenate([[0.0], np.cumsum(leg_costs(legs))])
    arr = np.array(states)
    out, out_legs = [states[0]], []
    checks = 0
    i = 0
    while i < n - 1:
        nxt, path = i + 1, None
        # the farthest later pose the direct path to which is cheaper and not refused by samples
        wanted = np.zeros(n, dtype=bool)
        if i + 2 < n:
            wanted[i + 2:] = sf.distance_many(arr[i], arr[i + 2:]) < prefix[i + 2:] - prefix[i] - 1e-9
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
