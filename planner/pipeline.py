"""One planning pipeline for every search: check, search, join, smooth, shortcut, certify.

A search (OMPL's planners in planner.ompl_backend, the subdivision planner in
planner.subdivision, the lattice planners in planner.lattice.search) returns
waypoints, start first, why when it has none, and the exact path of each leg
between waypoints when that is not the steering function's own (lattice
primitives).  Everything else is here, the same for all of them: the start
and goal are checked, the direct steering path is tried first, the waypoints
are joined by exact steering paths, optionally smoothed by recursive subdivision, shortcut (never worse),
the anytime lattice's plan made cheaper by via poses (planner.via_poses), and the whole path is certified by
the exact continuous check before it is returned.  Runs in a worker process (wheelplan.planner.pool_client), or in the caller's.
"""

from __future__ import annotations

import importlib
import threading
import time

import numpy as np

from wheelplan.maps.collision import CollisionWorld
from wheelplan.planner.collector import collector_held
from wheelplan.planner.context import Context, Found
from wheelplan.planner.metrics import CLEARANCE_STEP, clearance_profile, path_metrics
from wheelplan.planner.outcome import Outcome
from wheelplan.planner.problem import Problem, Result, Stats, goal_reached
from wheelplan.planner.registry import OMPL_PLANNERS
from wheelplan.planner.shortcut import leg_costs, shortcut
from wheelplan.planner.subdivision import subdivide
from wheelplan.planner.termination import Termination
from wheelplan.planner.via_poses import via_poses
from wheelplan.steering.base import wrap_angles
from wheelplan.steering.path import Path, concatenate

#: the module holding each planner's ``search`` (imported when first asked for: OMPL loads in a second)
SEARCH_MODULE = {"subdivision": "wheelplan.planner.subdivision", "lattice": "wheelplan.planner.lattice.search",
                 **{name: "wheelplan.planner.ompl_backend" for name in OMPL_PLANNERS}}


def search_of(planner: str):
    """The search function of a planner (canonical name): ``search(problem, ctx) -> Found``."""
    return importlib.import_module(SEARCH_MODULE[planner]).search


def outside_map(problem: Problem) -> tuple[Outcome, str] | None:
    """(START_OUTSIDE_MAP or GOAL_OUTSIDE_MAP, reason) when an end of the problem lies outside its map, else None."""
    xmin, ymin, xmax, ymax = problem.map.bounds
    for name, q, outcome in (("start", problem.start, Outcome.START_OUTSIDE_MAP),
                             ("goal", problem.goal, Outcome.GOAL_OUTSIDE_MAP)):
        if not (xmin <= q[0] <= xmax and ymin <= q[1] <= ymax):
            return outcome, f"the {name} {q} is outside the map {problem.map.bounds}"
    return None


def occupied_end(problem: Problem, world: CollisionWorld) -> tuple[Outcome, str] | None:
    """(INVALID_START or INVALID_GOAL, reason) when the footprint collides at the start or the goal, else None
    (after :func:`outside_map`, as nav2 orders them)."""
    for name, q, outcome in (("start", problem.start, Outcome.INVALID_START),
                             ("goal", problem.goal, Outcome.INVALID_GOAL)):
        if not world.is_free(q):
            return outcome, f"the robot's footprint at the {name} {q} collides with an obstacle or the map's edge"
    return None


def plan(problem: Problem, world: CollisionWorld | None = None, setup_time: float = 0.0,
         cancel: threading.Event | None = None, started: float | None = None) -> Result:
    """Solve ``problem`` in this process; the time limit counts from this call, or from ``started``.

    world: the collision world of the problem's map and footprint when the caller has it built already
    (wheelplan.planner.pool_server keeps them); setup_time: seconds the caller spent building it for this
    plan, counted in stats.planning_time; cancel: when set, the search stops with Outcome.CANCELLED;
    started: the time.perf_counter() second (the system's monotonic clock, the same in every process) the
    plan's time counts from when that is before this call and its caller's set-up (a worker's job counts from
    its client's call: the hand-over of the map to the worker is part of the plan's time).
    """
    with collector_held():  # a full collection took 60 - 100 ms: 0.5 s plans ended 50 - 80 ms past their limit
        return _plan(problem, world, setup_time, cancel, started)


def _plan(problem: Problem, world: CollisionWorld | None, setup_time: float, cancel: threading.Event | None,
          started: float | None) -> Result:
    t0 = time.perf_counter()
    origin = t0 - setup_time if started is None else min(started, t0 - setup_time)
    robot = problem.robot
    sf = robot.steering
    stats = Stats()

    def done(status: Outcome, reason="", path=None):
        r = Result(status, reason, path, problem.planner, stats)
        if path is not None:
            if world is not None:
                r.clearance = clearance_profile(path, world)
            r.metrics = path_metrics(path, world, r.clearance)
        stats.planning_time = time.perf_counter() - origin  # the answer complete, its figures included
        return r

    outside = outside_map(problem)  # before the world is built: an end off the map needs none
    if outside is not None:
        return done(*outside)
    if world is None:
        world = CollisionWorld(problem.map, robot.footprint)
        setup_time += time.perf_counter() - t0
    stats.setup_time = setup_time
    term = Termination(origin + problem.time_limit, problem.max_iterations, cancel)  # set-up counts
    ctx = Context(sf, world, stats, term, started=origin)
    bad = occupied_end(problem, world)
    if bad is not None:
        return done(*bad)
    direct = sf.path(problem.start, problem.goal)
    stats.motion_checks += 1
    if world.path_free(direct):  # the obstacle-free optimum is free: nothing beats it
        return done(Outcome.EXACT, path=direct)

    found: Found = search_of(problem.planner)(problem, ctx)
    if not found.states:
        return done(found.outcome or Outcome.FAILED, found.reason)
    # the polish ends a little before the limit: its last exact check, and the certification of a path it made,
    # take time it cannot cut, and so do the answer's figures (the path's clearance every few centimetres: tens of
    # milliseconds on a long path), estimated on the search's waypoints
    polish_deadline = ctx.deadline - min(CERTIFY_RESERVE * problem.time_limit, CERTIFY_RESERVE_MAX) - \
        figures_seconds(found.states, world)
    exact, path, legs, before = _polished(found.states, found.legs, problem, sf, world, stats, polish_deadline)
    # other plans the search found on the way (the anytime lattice's earlier ones) can shortcut to a cheaper path
    # than its best: each is polished the same way while time is left, and the cheapest kept
    for other_states, other_legs in found.alternatives[:ALTERNATIVES]:
        if time.perf_counter() >= polish_deadline:
            break
        other = _polished(other_states, other_legs, problem, sf, world, stats, polish_deadline)
        if other[0] >= exact and other[1].cost < path.cost - 1e-9 * max(1.0, path.cost):
            exact, path, legs = other[0], other[1], other[2]
    if _anytime(problem) and sf.gear_change_penalty == 0 and time.perf_counter() < polish_deadline:
        # the lattice's discretization shows in its plan after shortcutting too (its gears, cusps and where it
        # turns): poses off the path, sampled until they stop gaining or the limit comes (the anytime contract)
        states = [legs[0].start] + [leg.end for leg in legs]
        _, via_legs = via_poses(states, legs, sf, world, np.random.default_rng(problem.seed), polish_deadline,
                                cancel=cancel)
        via = concatenate(via_legs)
        if via.cost < path.cost - 1e-9 * max(1.0, path.cost):
            path = via
    stats.shortcut_gain = max(0.0, before - path.cost)
    contact = world.first_collision(path)
    if contact is not None:
        return done(Outcome.FAILED, f"the solution failed certification at segment {contact.segment} ({contact.pose})")
    if exact:
        return done(Outcome.EXACT, path=path)
    return done(Outcome.APPROXIMATE, f"{problem.planner} reached {tuple(round(v, 3) for v in path.end)}, "
                                     f"not the goal, in {problem.time_limit:g} s", path)


#: the answer's figures' time over that of the clearances alone (the poses' sampling, the curvature and smoothness:
#: about a third more on maze512's paths), with a margin for a path the polish makes longer in turns
FIGURES_MARGIN, FIGURES_PROBE = 1.6, 128


def figures_seconds(states: list, world: CollisionWorld) -> float:
    """Seconds the answer's figures (clearance profile and metrics) of a path through ``states`` should take on this machine
    now: the clearances of FIGURES_PROBE of the states, timed, for each pose the profile will take along the
    path (its length and turns through the states, every CLEARANCE_STEP)."""
    q = np.asarray(states, dtype=np.float64)
    if len(q) < 2:
        return 0.0
    turn = np.abs(wrap_angles(np.diff(q[:, 2])))
    poses = 1 + (np.hypot(*np.diff(q[:, :2], axis=0).T) + turn).sum() / CLEARANCE_STEP
    probe = q[np.linspace(0, len(q) - 1, min(len(q), FIGURES_PROBE)).astype(np.int64)]
    world.clearances(probe[:1])  # a process's first call loads the kernel: not the figures' time
    t0 = time.perf_counter()
    world.clearances(probe)
    return FIGURES_MARGIN * (time.perf_counter() - t0) / len(probe) * poses


#: the share of the time limit (at most CERTIFY_RESERVE_MAX s) the polish leaves before it, for its last exact
#: check's overrun, the certification (0.1 - 5 ms on tb3_sandbox's and maze512's paths) and the answer's way
#: back to a caller of planner.solve (at 2 %, at most 20 ms, a 0.5 s plan through solve on tb3_sandbox ended
#: 35 ms past its limit by the caller's clock)
CERTIFY_RESERVE, CERTIFY_RESERVE_MAX = 0.05, 0.05

#: the search's other plans polished besides its best, most recent first (all of the anytime lattice's, as a rule: on
#: tb3_sandbox they brought the plans at or below BITstar's from 6 to 11 of 18 for the diff drive and from 10 to 11
#: of 13 for the car, median 0.9986 and 0.9998 of its cost, in about three times the time; bench/lattice.py)
ALTERNATIVES = 8


def _polished(states: list, legs, problem: Problem, sf, world: CollisionWorld, stats: Stats,
              deadline: float) -> tuple[bool, Path, list[Path], float]:
    """A search's waypoints (and legs) made one path: joined to the goal if they end short of it, optionally
    smoothed, shortcut, and through the last subdivision pass; (whether it reaches the goal, the path, its legs, the
    cost before shortcutting)."""
    states = list(states)
    legs = list(legs) if legs is not None and not hasattr(legs, "place") else legs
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
        sub = subdivide(np.array(states), sf, world, deadline=deadline)
        stats.motion_checks += sub.checks
        if sub.ok:
            states, legs = sub.states, None
    if legs is None:
        legs = [sf.path(a, b) for a, b in zip(states, states[1:])]
    before = float(sum(leg_costs(legs)))
    states, legs, checks = shortcut(states, legs, sf, world, deadline,
                                    rng=np.random.default_rng(problem.seed) if problem.shortcut == "random" else None)
    stats.motion_checks += checks
    legs = list(legs) if legs else [sf.path(states[0], states[0])]
    if LAST_SUBDIVISION and problem.smooth is None and problem.planner != "subdivision":
        legs = _subdivided_if_cheaper(legs, sf, world, stats, deadline)
    return exact, concatenate(legs), legs, before


#: the via-pose search on the anytime lattice's best path at the end (planner.via_poses; a sampling planner's
#: users and a fixed weight's want the plan at once; the cars' gear-change penalty is charged in the legs, not
#: at the poses joining them)
VIA_POSES = True


def _anytime(problem: Problem) -> bool:
    return VIA_POSES and problem.planner == "lattice" and problem.heuristic_weight == 1.0


#: poses every SUBDIVISION_STEP m along the shortcut path are the last pass's reference
LAST_SUBDIVISION, SUBDIVISION_STEP = True, 0.05


def _subdivided_if_cheaper(legs: list[Path], sf, world, stats: Stats, deadline: float) -> list[Path]:
    """The last pass: the subdivision smoother along the shortcut path, shortcut again; the legs of the path
    kept, the new ones only if cheaper."""
    path = concatenate(legs)
    if time.perf_counter() >= deadline or len(path.segments) < 2:
        return legs
    sub = subdivide(path.sample(SUBDIVISION_STEP), sf, world, path.start, path.end, deadline=deadline)
    stats.motion_checks += sub.checks
    if not sub.ok or len(sub.states) < 3:
        return legs
    new = [sf.path(a, b) for a, b in zip(sub.states, sub.states[1:])]
    _, new, checks = shortcut(sub.states, new, sf, world, deadline)
    stats.motion_checks += checks
    return list(new) if concatenate(new).cost < path.cost - 1e-9 * max(1.0, path.cost) else legs


def preload(problem: Problem, world: CollisionWorld) -> bool:
    """Make in this process what the problem's search keeps from plan to plan for its robot and map
    (wheelplan.planner.pool_server's workers keep it with the world); whether the search keeps anything."""
    if problem.planner == "lattice":
        from wheelplan.planner.lattice.search import preload as lattice_preload

        lattice_preload(problem, world)
        return True
    return False
