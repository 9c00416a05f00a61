"""One planning pipeline for every search: check, search, join, smooth, shortcut, certify.

A search (OMPL's planners in planner.ompl_backend, the subdivision planner in
planner.subdivision, the lattice planners in planner.lattice.search) returns
waypoints, start first, why when it has none, and the exact path of each leg
between waypoints when that is not the steering function's own (lattice
primitives).  Everything else is here, the same for all of them: the start
and goal are checked, the direct steering path is tried first, the waypoints
are joined by exact steering paths, optionally smoothed by recursive subdivision, shortcut (never worse),
and the whole path is certified by the exact continuous check before it is
returned.  Runs in a worker process (planner.pool_client).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from wheelplan.maps.collision import CollisionWorld
from wheelplan.maps.collision import warm_up as collision_warm_up
from wheelplan.planner.metrics import path_metrics
from wheelplan.planner.problem import Problem, Result, Stats, goal_reached
from wheelplan.maps.refusal import SampledRefusal
from wheelplan.planner.shortcut import leg_costs, shortcut
from wheelplan.steering import SteeringFunction
from wheelplan.steering.path import concatenate

#: part of the time limit kept for joining, smoothing, shortcutting and certifying
POST_FRACTION = 0.15


@dataclass
class Context:
    """What a search gets: the steering function, the collision world, the clock and the counters."""

    sf: SteeringFunction
    world: CollisionWorld
    stats: Stats
    t0: float
    deadline: float

    def search_budget(self) -> float:
        """Seconds the search may take, keeping POST_FRACTION of what is left for the rest."""
        return (self.deadline - time.perf_counter()) * (1.0 - POST_FRACTION)


def _search(problem: Problem):
    if problem.planner == "subdivision":
        from wheelplan.planner.subdivision import search
    elif problem.planner in ("lattice", "lattice-anytime"):
        from wheelplan.planner.lattice.search import search
    else:
        from wheelplan.planner.ompl_backend import search
    return search


def plan(problem: Problem, world: CollisionWorld | None = None, setup_time: float = 0.0) -> Result:
    """Solve ``problem`` in this process; the time limit counts from this call.

    world: the collision world of the problem's map and footprint when the caller has it built already
    (planner.pool_server keeps them); setup_time: seconds the caller spent building it for this plan, counted
    in stats.planning_time.
    """
    t0 = time.perf_counter()
    robot = problem.robot
    sf = robot.steering
    if world is None:
        world = CollisionWorld(problem.map, robot.footprint)
    stats = Stats()
    ctx = Context(sf, world, stats, t0, t0 + problem.time_limit)

    def done(status, reason="", path=None):
        stats.planning_time = time.perf_counter() - t0 + setup_time
        r = Result(status, reason, path, problem.planner, stats)
        if path is not None:
            r.metrics = path_metrics(path, world)
        return r

    xmin, ymin, xmax, ymax = problem.map.bounds
    for name, q in (("start", problem.start), ("goal", problem.goal)):
        if not (xmin <= q[0] <= xmax and ymin <= q[1] <= ymax):
            return done(f"invalid_{name}", f"the {name} {q} is outside the map {problem.map.bounds}")
        if not world.is_free(q):
            return done(f"invalid_{name}", f"the robot's footprint at the {name} {q} collides with an obstacle "
                                           "or the map's edge")
    direct = sf.path(problem.start, problem.goal)
    stats.motion_checks += 1
    if world.path_free(direct):  # the obstacle-free optimum is free: nothing beats it
        return done("exact", path=direct)

    states, why, legs = _search(problem)(problem, ctx)
    if not states:
        return done("timeout" if time.perf_counter() >= ctx.deadline - 1e-3 or "found no path" in why else "failed", why)
    exact = goal_reached(states[-1], problem.goal, problem.goal_tolerance)
    if not exact:
        stats.motion_checks += 1
        join = sf.path(states[-1], problem.goal)
        if world.path_free(join):
            states.append(problem.goal)
            if legs is not None:
                legs.append(join)
            exact = True
    if problem.smooth == "subdivision" and problem.planner != "subdivision":
        from wheelplan.planner.subdivision import subdivide

        sub = subdivide(np.array(states), sf, world, deadline=ctx.deadline)
        stats.motion_checks += sub.checks
        if sub.ok:
            states, legs = sub.states, None
    if legs is None:
        legs = [sf.path(a, b) for a, b in zip(states, states[1:])]
    before = float(sum(leg_costs(legs)))
    states, legs, checks = shortcut(states, legs, sf, world, ctx.deadline,
                                    rng=np.random.default_rng(problem.seed) if problem.shortcut == "random" else None)
    stats.motion_checks += checks
    path = concatenate(legs) if legs else sf.path(states[0], states[0])
    stats.shortcut_gain = max(0.0, before - path.cost)
    contact = world.first_collision(path)
    if contact is not None:
        return done("failed", f"the solution failed certification at segment {contact.segment} ({contact.pose})")
    if exact:
        return done("exact", path=path)
    return done("approximate", f"{problem.planner} reached {tuple(round(v, 3) for v in path.end)}, "
                               f"not the goal, in {problem.time_limit:g} s", path)


def preload(problem: Problem, world: CollisionWorld) -> None:
    """Make in this process what the problem's search keeps from plan to plan for its robot and map
    (planner.pool_server calls this before it forks a plan's child, so the child inherits it)."""
    if problem.planner in ("lattice", "lattice-anytime"):
        from wheelplan.planner.lattice.search import preload as lattice_preload

        lattice_preload(problem, world)


def warm_up() -> None:
    """Load (or compile, on a first run) every compiled kernel a plan uses, so planning time is planning."""
    from wheelplan.maps import Map
    from wheelplan.maps.footprint import Footprint
    from wheelplan.planner.reference import reference_path
    from wheelplan.planner.robot import Robot

    m = Map.from_grid(np.zeros((20, 20), dtype=bool), 0.1)
    for robot in (Robot("dubins"), Robot("reeds-shepp"), Robot("diff-drive"), Robot("omni")):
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
    from wheelplan.planner import metrics, subdivision  # noqa: F401  (imported now, not in the first plan's time)
    from wheelplan.planner.lattice.search import warm_up as lattice_warm_up

    lattice_warm_up()
