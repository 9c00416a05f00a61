"""Shortcutting a sequence of poses with a steering function: join non-adjacent poses where that is free and cheaper."""

from __future__ import annotations

import time

import numpy as np

from maps.collision import CollisionWorld
from steering import SteeringFunction


def shortcut(states: list[tuple], sf: SteeringFunction, world: CollisionWorld, deadline: float = float("inf"),
             rng: np.random.Generator | None = None) -> tuple[list[tuple], int]:
    """Fewer, cheaper waypoints: the same start and goal, never a costlier path.

    Deterministic (rng None): from each kept pose, jump to the farthest later
    pose whose direct steering path is collision-free and cheaper than the way
    through the poses between, and repeat passes until one improves nothing.
    With an rng: random pairs instead, as many as time allows.  Stops at
    ``deadline`` (time.perf_counter seconds).  Returns the poses and the number
    of exact motion checks made.
    """
    states = list(states)
    checks = 0
    improved = True
    while improved and len(states) > 2 and time.perf_counter() < deadline:
        improved = False
        legs = sf.distance_many(np.array(states[:-1]), np.array(states[1:]))
        prefix = np.concatenate([[0.0], np.cumsum(legs)])
        if rng is None:
            out = [states[0]]
            i = 0
            n = len(states)
            while i < n - 1:
                nxt = i + 1
                for j in range(n - 1, i + 1, -1):
                    if time.perf_counter() >= deadline:
                        break
                    direct = sf.distance(states[i], states[j])
                    if direct < prefix[j] - prefix[i] - 1e-9:
                        checks += 1
                        if world.path_free(sf.path(states[i], states[j])):
                            nxt = j
                            improved = True
                            break
                out.append(states[nxt])
                i = nxt
            states = out
        else:
            for _ in range(4 * len(states)):
                if time.perf_counter() >= deadline or len(states) < 3:
                    break
                i, j = sorted(rng.choice(len(states), 2, replace=False))
                if j - i < 2:
                    continue
                direct = sf.distance(states[i], states[j])
                if direct < prefix[j] - prefix[i] - 1e-9:
                    checks += 1
                    if world.path_free(sf.path(states[i], states[j])):
                        states = states[:i + 1] + states[j:]
                        improved = True
                        break
    return states, checks
