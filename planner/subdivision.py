"""Recursive subdivision (Modern Robotics 13.3.3.2): feasible paths from any reference path.

Connect q(0) to q(1) with the steering function's optimal path; if it collides,
split the reference at s = 1/2 and connect q(0)-q(1/2) and q(1/2)-q(1);
recurse where a piece collides (Figure 13.18).  A small-time locally
controllable robot (Reeds-Shepp, diff drive, omni) following a reference that
is collision-free with margin always gets there; a Dubins car need not, so the
recursion is bounded by a minimum piece length and a maximum depth, and the
result says where it stopped.

The reference q(s) is the polyline through the given poses parametrised by arc
length s in [0, 1].  Its heading at s is the pose's own where given ((N, 3)
input: the heading of the pose starting the polyline segment that holds s),
or the segment's direction for an (N, 2) polyline; the exact start and goal
poses are always the ends.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from wheelplan.maps.collision import CollisionWorld
from wheelplan.planner.context import Context, Found
from wheelplan.planner.errors import PlannerError
from wheelplan.planner.outcome import Outcome
from wheelplan.steering import SteeringFunction

MIN_PIECE = 0.02  # m of reference length
LATTICE_STEP = 0.05  # m between the poses of a lattice reference
LEAD = (0.6, 0.3, 0.15)  # m of straight drive tried at a wedged end of a car's reference
MAX_DEPTH = 14


@dataclass
class Subdivision:
    """``ok``: every piece connected; ``states``: the poses joined (start first); when not ok, ``failed_piece``
    is the reference interval (s0, s1) that could not be connected and ``reason`` says why."""

    ok: bool
    states: list = field(default_factory=list)
    failed_piece: tuple | None = None
    reason: str = ""
    checks: int = 0


class Reference:
    """q(s), s in [0, 1], by arc length along a polyline of poses."""

    def __init__(self, poses: np.ndarray, start=None, goal=None):
        p = np.asarray(poses, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] not in (2, 3) or len(p) < 2 or not np.isfinite(p).all():
            raise PlannerError("a reference path is at least 2 finite poses (x, y[, theta])")
        xy = p[:, :2]
        seg = np.hypot(*np.diff(xy, axis=0).T)
        self.cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.total = float(self.cum[-1])
        direction = np.arctan2(*np.diff(xy, axis=0).T[::-1])
        self.heading = p[:-1, 2] if p.shape[1] == 3 else direction
        self.xy = xy
        self.start = tuple(start) if start is not None else (*xy[0], float(p[0, 2] if p.shape[1] == 3 else direction[0]))
        self.goal = tuple(goal) if goal is not None else (*xy[-1], float(p[-1, 2] if p.shape[1] == 3 else direction[-1]))

    def __call__(self, s: float) -> tuple[float, float, float]:
        if s <= 0.0:
            return self.start
        if s >= 1.0:
            return self.goal
        d = s * self.total
        i = int(np.clip(np.searchsorted(self.cum, d, side="right") - 1, 0, len(self.heading) - 1))
        seg = self.cum[i + 1] - self.cum[i]
        t = 0.0 if seg == 0 else (d - self.cum[i]) / seg
        x, y = self.xy[i] + t * (self.xy[i + 1] - self.xy[i])
        return (float(x), float(y), float(self.heading[i]))


def subdivide(poses, sf: SteeringFunction, world: CollisionWorld, start=None, goal=None,
              min_piece: float = MIN_PIECE, max_depth: int = MAX_DEPTH, deadline: float = math.inf) -> Subdivision:
    """Exact steering paths joining poses of the reference, where each is collision-free."""
    q = Reference(poses, start, goal)
    out = Subdivision(True, [q(0.0)])
    stack = [(0.0, 1.0, 0)]  # depth first, left piece first: the states come out in order
    while stack:
        a, b, depth = stack.pop()
        qa, qb = q(a), q(b)
        out.checks += 1
        if world.path_free(sf.path(qa, qb)):
            out.states.append(qb)
            continue
        if time.perf_counter() > deadline:
            return Subdivision(False, out.states, (a, b), "ran out of time", out.checks)
        if depth >= max_depth or (b - a) * q.total / 2 < min_piece:
            why = f"depth {max_depth}" if depth >= max_depth else f"pieces of {min_piece:g} m"
            return Subdivision(False, out.states, (a, b), f"no collision-free steering path from {tuple(round(v, 3) for v in qa)} "
                               f"to {tuple(round(v, 3) for v in qb)} after subdividing to {why}", out.checks)
        m = 0.5 * (a + b)
        stack.append((m, b, depth + 1))
        stack.append((a, m, depth + 1))
    return out


def se2_reference(problem, ctx, budget: float) -> np.ndarray | None:
    """A reference that ignores the motion constraints but not the footprint: OMPL RRTConnect in plain SE(2),
    every state and every interpolated state (1/4 cell apart) checked with the real footprint."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.RNG.setSeed(int(problem.seed) % (2 ** 31 - 1) or 1)
    space = ob.SE2StateSpace()
    xmin, ymin, xmax, ymax = problem.map.bounds
    b = ob.RealVectorBounds(2)
    b.setLow(0, xmin); b.setHigh(0, xmax); b.setLow(1, ymin); b.setHigh(1, ymax)
    space.setBounds(b)
    ss = og.SimpleSetup(space)
    world = ctx.world
    ss.setStateValidityChecker(lambda s: world.is_free((s.getX(), s.getY(), s.getYaw())))
    res = problem.map.resolution if problem.map.is_grid else 0.05
    ss.getSpaceInformation().setStateValidityCheckingResolution(0.25 * res / space.getMaximumExtent())
    s, g = space.allocState(), space.allocState()
    for st, q in ((s, problem.start), (g, problem.goal)):
        st.setX(q[0]); st.setY(q[1]); st.setYaw(q[2])
    ss.setStartAndGoalStates(s, g, 1e-9)
    ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
    if not (ss.solve(max(0.05, budget)) and ss.haveExactSolutionPath()):
        return None
    ss.simplifySolution(max(0.02, 0.25 * budget))  # OMPL's shortcutting: RRTConnect's paths wander
    sol = ss.getSolutionPath()
    sol.interpolate()  # states along the SE(2) segments, so the reference follows what was checked
    return np.array([(sol.getState(i).getX(), sol.getState(i).getY(), sol.getState(i).getYaw())
                     for i in range(sol.getStateCount())])


def lead(q, ctx, robot, sense: int):
    """The first pose a straight drive along ``q``'s heading (forward or back, up to LEAD m) reaches freely,
    for a car whose reference would start (sense +1) or end (-1) at ``q``; None if no such drive is free."""
    sf, world = ctx.sf, ctx.world
    gears = (1, -1) if sf.reverses else (sense,)  # a Dubins car drives forward only
    for d in LEAD:
        for gear in gears:
            p = (q[0] + gear * d * math.cos(q[2]), q[1] + gear * d * math.sin(q[2]), q[2])
            path = sf.path(q, p) if sense > 0 else sf.path(p, q)
            ctx.stats.motion_checks += 1
            if world.path_free(path) and len(path.segments) == 1:
                return p
    return None


def lattice_reference(problem, ctx) -> np.ndarray | None:
    """A reference that keeps the motion constraints: the anytime lattice planner's first plan (with half the
    time left), poses every LATTICE_STEP m, for where no grid route subdivides."""
    import dataclasses

    from wheelplan.planner.lattice.search import search as lattice_search
    from wheelplan.steering.path import concatenate

    sub = dataclasses.replace(problem, planner="lattice")
    found = lattice_search(sub, ctx.with_deadline(time.perf_counter() + 0.5 * ctx.term.left()), first=True)
    if not found.states:
        return None
    return concatenate(found.legs).sample(LATTICE_STEP)


def search(problem, ctx: Context) -> Found:
    """The subdivision planner: a grid reference path (A* and line of sight on the map inflated by the
    footprint's circumscribed radius), then subdivision; for a car where that stops, the grid reference
    from the end of a straight drive along the start's heading to the start of one into the goal's; where
    that fails too (grid maps), the lattice planner's path as the reference; then a reference from
    RRTConnect in plain SE(2) with the real footprint, then subdivision again."""
    from wheelplan.planner.grid_route import reference_path

    fp = problem.robot.footprint

    def follow(ref):
        out = subdivide(ref, ctx.sf, ctx.world, problem.start, problem.goal, deadline=ctx.deadline)
        ctx.stats.motion_checks += out.checks
        ctx.stats.states = len(ref)
        return out

    ref = reference_path(problem.map, problem.start, problem.goal, fp.circumscribed_radius)
    sub = None if ref is None else follow(ref)
    if ref is not None and not sub.ok and ctx.sf.turning_radius > 0:
        # a car wedged in at an end must first drive along its heading: the reference gets a lead-in / lead-out
        a, b = lead(problem.start, ctx, problem.robot, +1), lead(problem.goal, ctx, problem.robot, -1)
        if a is not None or b is not None:
            inner = reference_path(problem.map, a or problem.start, b or problem.goal, fp.circumscribed_radius)
            if inner is not None:
                sub = follow(np.vstack([[problem.start[:2]]] * (a is not None) + [inner]
                                       + [[problem.goal[:2]]] * (b is not None)))
    if (sub is None or not sub.ok) and problem.map.is_grid:
        lat = lattice_reference(problem, ctx)
        if lat is not None:
            sub = follow(lat)
    if sub is None or not sub.ok:
        se2 = se2_reference(problem, ctx, 0.5 * ctx.search_budget())
        if se2 is not None:
            sub = follow(se2)
    if sub is not None and sub.ok:
        return Found(sub.states)
    ended = ctx.term.stop() or Outcome.NO_VALID_PATH
    if sub is None:
        return Found.none(ended, "no reference path: neither the grid nor RRTConnect in SE(2) joins start and goal "
                                 "for this footprint")
    return Found.none(ended, f"subdivision stopped at reference piece s = {sub.failed_piece[0]:.4f} .. "
                             f"{sub.failed_piece[1]:.4f}: {sub.reason}")
