"""Planning with OMPL's geometric planners, with wheelplan's steering functions and exact collision checks.

OMPL 2.0's Python bindings never call a Python subclass of a state space, so
the state space is OMPL's own: Dubins or Reeds-Shepp (its metric is the true
length for those cars), SE(2) for the diff drive and omni robots.  What OMPL
does call from Python decides everything that matters:
- the StateValidityChecker is the exact footprint check of maps.CollisionWorld;
- the MotionValidator accepts a motion only if our steering path between the
  two states is collision-free by the exact continuous check;
- the OptimizationObjective's motionCost is our steering cost (time for the
  diff drive and omni, penalised length for Reeds-Shepp with penalties), so the
  optimising planners optimise the true cost; its heuristic is a lower bound
  on any motion's cost (the model's SteeringFunction.lower_bound), so it is admissible.
planner.pipeline joins the solution's states by our steering paths, shortcuts them
and certifies the whole path again before it is returned.

Run this in a worker process (planner.pool_client): OMPL holds the GIL while it
plans and can crash on misuse.  This module silences the bindings' reference
leak report at interpreter exit ("nanobind: leaked ..."), which no user should see.
"""

from __future__ import annotations

import atexit
import math
import os
import time

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from wheelplan.planner.context import Context, Found
from wheelplan.planner.outcome import Outcome
from wheelplan.planner.problem import Problem

ou.setLogLevel(ou.LOG_NONE)


def _silence_stderr_at_exit():
    # nanobind prints its leak report during interpreter finalisation, after atexit handlers
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, 2)
    except OSError:
        pass


atexit.register(_silence_stderr_at_exit)

#: FMT and BFMT take a fixed number of samples and do not stop for the clock while they set up;
#: this many samples per second of budget keeps them within it with Python callbacks (measured on depot)
FMT_SAMPLES_PER_SECOND = 120


def _pose(s) -> tuple[float, float, float]:
    return (s.getX(), s.getY(), s.getYaw())


def _state_space(problem: Problem):
    sf = problem.robot.steering
    # a car's own state space gives OMPL's nearest-neighbour queries its own (unpenalised) distance
    if sf.turning_radius > 0 and sf.reverses:
        space = ob.ReedsSheppStateSpace(sf.turning_radius)
    elif sf.turning_radius > 0:
        space = ob.DubinsStateSpace(sf.turning_radius, False)
    else:
        space = ob.SE2StateSpace()
    xmin, ymin, xmax, ymax = problem.map.bounds
    b = ob.RealVectorBounds(2)
    b.setLow(0, xmin); b.setHigh(0, xmax)
    b.setLow(1, ymin); b.setHigh(1, ymax)
    space.setBounds(b)
    return space


class _Counters:
    def __init__(self):
        self.poses = 0
        self.motions = 0


class _MotionValidator(ob.MotionValidator):
    """A motion is valid when our steering path from s1 to s2 is collision-free, exactly."""

    def __init__(self, si, sf, world, counters):
        super().__init__(si)
        self.sf, self.world, self.counters = sf, world, counters

    def checkMotion(self, s1, s2, *last_valid):
        self.counters.motions += 1
        return self.world.path_free(self.sf.path(_pose(s1), _pose(s2)))


class _SteeringCost(ob.OptimizationObjective):
    """The steering function's cost of a motion, and an admissible heuristic; states cost nothing."""

    def __init__(self, si, sf):
        super().__init__(si)
        self.sf = sf
        self.bound = sf.lower_bound()

    def motionCost(self, s1, s2):
        return ob.Cost(self.sf.distance(_pose(s1), _pose(s2)))

    def motionCostHeuristic(self, s1, s2):
        return ob.Cost(self.bound(_pose(s1), _pose(s2)))

    def stateCost(self, s):
        return ob.Cost(0.0)


def _prm_query(planner, si, problem, sf, world, counters, deadline) -> list[tuple] | None:
    """The cheapest roadmap path from start to goal: OMPL's PRM* roadmap, our query.

    OMPL's PRM solve() checks for solutions in a second thread, which cannot run
    Python callbacks while the planning thread holds the GIL: it deadlocks.  So
    the roadmap is grown in this thread (growRoadmap) and queried here: the
    start and goal join their k nearest milestones (k of PRM*), then Dijkstra
    over steering costs; an edge is checked in the direction travelled when
    the path uses it (the roadmap checked each edge in one direction only,
    which for a Dubins car is not the same motion).
    """
    import heapq

    pd = ob.PlannerData(si)
    planner.getPlannerData(pd)
    n = pd.numVertices()
    if n == 0:
        return None
    nodes = [_pose(pd.getVertex(i).getState()) for i in range(n)]
    adj = {i: set(pd.getEdges(i)) for i in range(n)}
    for i in range(n):
        for j in adj[i]:
            adj.setdefault(j, set()).add(i)
    arr = np.array(nodes)
    k = max(5, int(math.ceil(math.e * (1 + 1 / 3) * math.log(n + 2))))
    start, goal = n, n + 1
    nodes += [problem.start, problem.goal]
    adj[start], adj[goal] = set(), set()
    for q, me, forward in ((problem.start, start, True), (problem.goal, goal, False)):
        d = sf.distance_many(np.tile(q, (n, 1)), arr) if forward else sf.distance_many(arr, np.tile(q, (n, 1)))
        for i in np.argsort(d)[:k]:
            a, b = (q, nodes[i]) if forward else (nodes[i], q)
            counters.motions += 1
            if world.path_free(sf.path(a, b)):
                (adj[me].add(int(i)) if forward else adj[int(i)].add(me))
    checked: dict[tuple[int, int], bool] = {}
    while time.perf_counter() < deadline:
        dist, prev = {start: 0.0}, {}
        heap = [(0.0, start)]
        while heap:
            c, u = heapq.heappop(heap)
            if u == goal or c > dist.get(u, math.inf):
                continue
            for v in adj[u]:
                if v == start or checked.get((u, v)) is False:
                    continue
                nc = c + sf.distance(nodes[u], nodes[v])
                if nc < dist.get(v, math.inf):
                    dist[v], prev[v] = nc, u
                    heapq.heappush(heap, (nc, v))
        if goal not in dist:
            return None
        route = [goal]
        while route[-1] != start:
            route.append(prev[route[-1]])
        route.reverse()
        ok = True
        for u, v in zip(route, route[1:]):
            if (u, v) not in checked:
                counters.motions += 1
                checked[(u, v)] = world.path_free(sf.path(nodes[u], nodes[v]))
            if not checked[(u, v)]:
                ok = False
        if ok:
            return [nodes[i] for i in route]
    return None


#: the Outcome of an OMPL PlannerStatus that came with no solution path (others: NO_VALID_PATH)
_OUTCOME_OF_STATUS = {ob.PlannerStatus.TIMEOUT: Outcome.TIMEOUT, ob.PlannerStatus.ABORT: Outcome.FAILED,
                      ob.PlannerStatus.CRASH: Outcome.FAILED}


def search(problem: Problem, ctx: Context) -> Found:
    """OMPL's search for ``problem``: the solution's states (start first), or why there are none."""
    ou.RNG.setSeed(int(problem.seed) % (2 ** 31 - 1) or 1)  # before anything draws from OMPL's RNG
    sf, world, stats = ctx.sf, ctx.world, ctx.stats
    counters = _Counters()
    space = _state_space(problem)
    ss = og.SimpleSetup(space)
    si = ss.getSpaceInformation()

    def valid(s):
        counters.poses += 1
        return world.is_free(_pose(s))

    ss.setStateValidityChecker(valid)
    si.setMotionValidator(_MotionValidator(si, sf, world, counters))
    ss.setOptimizationObjective(_SteeringCost(si, sf))
    start, goal = space.allocState(), space.allocState()
    for s, q in ((start, problem.start), (goal, problem.goal)):
        s.setX(q[0]); s.setY(q[1]); s.setYaw(q[2])
    ss.setStartAndGoalStates(start, goal, 1e-9)
    planner = getattr(og, problem.planner)(si)
    ss.setPlanner(planner)
    budget = ctx.search_budget()
    if budget <= 0:
        return Found.none(Outcome.TIMEOUT, "no time left for planning after set-up")
    if problem.planner in ("FMT", "BFMT"):
        planner.setNumSamples(int(max(100, min(1000, FMT_SAMPLES_PER_SECOND * budget))))
    states = None
    ended = Outcome.TIMEOUT  # the roadmap grew for the whole budget
    if problem.planner == "PRMstar":
        ss.setup()
        planner.growRoadmap(budget)
        states = _prm_query(planner, si, problem, sf, world, counters, ctx.deadline)
        text = "no roadmap path"
    else:
        status = ss.solve(budget)
        text = status.asString()
        ended = _OUTCOME_OF_STATUS.get(status.getStatus(), Outcome.NO_VALID_PATH)
        if ss.haveSolutionPath():
            sol = ss.getSolutionPath()
            states = [_pose(sol.getState(i)) for i in range(sol.getStateCount())]
    pd = ob.PlannerData(si)
    planner.getPlannerData(pd)
    stats.states = pd.numVertices()
    stats.collision_checks += counters.poses
    stats.motion_checks += counters.motions
    if states:
        return Found(states)
    return Found.none(ended, f"{problem.planner} found no path in {budget:.2f} s ({text})")
