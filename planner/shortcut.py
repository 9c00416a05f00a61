"""Shortcutting a sequence of poses with a steering function: join non-adjacent poses where that is free and cheaper."""

from __future__ import annotations

import time

import numpy as np

from maps.collision import CollisionWorld
from planner.sampled import SampledRefusal
from steering import Path, SteeringFunction


def shortcut(states: list[tuple], legs: list[Path], sf: SteeringFunction, world: CollisionWorld,
             deadline: float = float("inf"), rng: np.random.Generator | None = None) -> tuple[list[tuple], list[Path], int]:
    """Fewer, cheaper waypoints: the same start and goal, never a costlier path.

    Deterministic (rng None): from each kept pose, jump to the farthest later
    pose whose direct steering path is collision-free and cheaper than the way
    through the poses between, and repeat passes until one improves nothing.
    With an rng: random pairs instead, as many as time allows.  Stops at
    ``deadline`` (time.perf_counter seconds).  ``legs``: the path between each
    pair of consecutive poses (the steering function's own, or a lattice
    primitive).  Returns the poses, the legs and the number of exact motion
    checks made (a join that sampled poses prove colliding takes none).
    """
    states, legs = list(states), list(legs)
    sampled = SampledRefusal(sf, world)
    checks = 0
    improved = True
    while improved and len(states) > 2 and time.perf_counter() < deadline:
        improved = False
        prefix = np.concatenate([[0.0], np.cumsum([p.cost for p in legs])])
        if rng is None:
            out, out_legs = [states[0]], []
            i = 0
            n = len(states)
            arr = np.array(states)
            while i < n - 1:
                nxt = i + 1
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
                        improved = True
                        break
                out.append(states[nxt])
                out_legs.append(path if nxt > i + 1 else legs[i])
                i = nxt
            states, legs = out, out_legs
        else:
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
