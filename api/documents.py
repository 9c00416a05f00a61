"""The plan document (plan.json, and the HTTP API's result): one schema, built here only."""

from __future__ import annotations

import math

import dataclasses

from wheelplan.planner import NAV2_CODE, Outcome, Problem, Result, Stats

SCHEMA_VERSION = 1


def plan_document(problem: Problem, result: Result, step: float = 0.05, max_poses: int | None = None) -> dict:
    """JSON-ready description of a planning result; units SI, poses [x, y, theta] in the map frame, every
    ``step`` m (and rad), the step made coarser where that would give more than ``max_poses`` poses (the
    document's ``step`` says which was used)."""
    path = result.path
    if path is not None and max_poses is not None:
        floor = len(path.segments) + 1  # every segment's ends are poses, whatever the step
        while (n := path.sample_count(step)) > max(max_poses, floor):
            step *= n / max(1, max_poses - floor + 1)  # n falls to about the limit in a round or two
    doc = {
        "version": SCHEMA_VERSION,
        "status": result.status.value,
        "reason": result.reason,
        "error_code": NAV2_CODE[result.status],  # nav2's ComputePathToPose code for the outcome
        "error_msg": "" if result.status == Outcome.EXACT else result.reason,
        "planner": result.planner or problem.planner,
        "robot": problem.robot.describe(),
        "start": list(problem.start),
        "goal": list(problem.goal),
        "goal_tolerance": list(problem.goal_tolerance),
        "time_limit": problem.time_limit,
        "smooth": problem.smooth,
        "shortcut": problem.shortcut,
        "seed": int(problem.seed),
        "step": step,
        "cost": None, "length": None, "duration": None, "cusps": None,
        "segments": [], "poses": [], "wheel_commands": None, "metrics": None,
        "stats": {
            "planning_time": result.stats.planning_time,
            "wall_time": result.stats.wall_time,
            "states": result.stats.states,
            "collision_checks": result.stats.collision_checks,
            "motion_checks": result.stats.motion_checks,
            "expansions": result.stats.expansions,
            # the lattice planner: its plan's proven factor over the lattice optimum, and each better plan it
            # found (OMPL's benchmark calls these progress properties)
            "suboptimality_bound": result.stats.suboptimality_bound,
            "improvements": [dict(p) for p in result.stats.improvements],
        },
    }
    if path is not None:
        doc.update(cost=path.cost, length=path.length, duration=path.duration, cusps=path.cusps,
                   poses=path.sample(step).tolist(), wheel_commands=problem.robot.wheel_commands(path),
                   # JSON has no infinity: a path that turns in place has no maximum curvature (null)
                   metrics={k: (None if isinstance(v, float) and math.isinf(v) else v) for k, v in result.metrics.items()})
        doc["segments"] = segments_document(path)
    return doc


def stats_of(doc: dict) -> Stats:
    """A plan document's stats read back (what it does not have left at the defaults)."""
    given = doc.get("stats") or {}
    return Stats(**{f.name: given[f.name] for f in dataclasses.fields(Stats) if given.get(f.name) is not None})


def failed_document(reason: str, error_msg: str | None = None) -> dict:
    """The document of a plan that has no result of its planner's (it was lost to a stop or to a bug)."""
    return {"status": Outcome.FAILED.value, "reason": reason, "error_code": NAV2_CODE[Outcome.FAILED],
            "error_msg": reason if error_msg is None else error_msg}


def segments_document(path) -> list[dict]:
    """A path's segments as JSON: kind, direction, length (m), angle (rad), duration (s), start and end poses,
    and the body twist as controls (m/s, rad/s)."""
    return [{"kind": s.kind, "direction": s.direction, "length": s.length, "angle": s.angle, "duration": s.duration,
             "start": list(s.start), "end": list(s.end),
             "controls": {"v_x": s.twist[0], "v_y": s.twist[1], "omega": s.twist[2]}}
            for s in path.segments]


def anytime_summary(stats: Stats, lead: str = "; ") -> str:
    """The anytime profile in words, after ``lead``: when the first plan came and when the best, and the best's
    proven bound ("" for a planner without one)."""
    if not stats.improvements:
        return ""
    first, best = stats.improvements[0], stats.improvements[-1]
    bound = stats.suboptimality_bound
    proven = "" if bound is None else (", proven optimal" if bound <= 1.0 else f", within {bound:.3g}x of optimal")
    if len(stats.improvements) == 1:
        return f"{lead}one plan after {first['time'] * 1000:.0f} ms{proven}"
    return (f"{lead}first plan after {first['time'] * 1000:.0f} ms, best of {len(stats.improvements)} after "
            f"{best['time'] * 1000:.0f} ms{proven}")
