"""The plan document (plan.json, and the HTTP API's result): one schema, built here only."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from wheelplan.planner import NAV2_CODE, Outcome, Problem, Result, Stats

SCHEMA_VERSION = 1


def plan_document(problem: Problem, result: Result, step: float = 0.05, max_poses: int | None = None,
                  trajectory_rate: float | None = None, scaling=None, max_samples: int | None = None,
                  zones=None) -> dict:
    """JSON-ready description of a planning result; units SI, poses [x, y, theta] in the map frame, every
    ``step`` m (and rad), the step made coarser where that would give more than ``max_poses`` poses (the
    document's ``step`` says which was used).  With ``trajectory_rate`` (Hz), the path's trajectory
    (``execution.time_scale`` with ``scaling``) sampled at that rate is its ``trajectory``, the rate lowered where
    it would give more than ``max_samples`` samples (``max_poses`` when not given; its ``rate`` says which was
    used); within the speed ``zones`` (maps.zones.SpeedZones) when given."""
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
            "setup_time": result.stats.setup_time,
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
        if result.clearance is not None and len(result.clearance):
            c = result.clearance
            if max_poses is not None and len(c) > max_poses:
                c = c[np.linspace(0, len(c) - 1, max_poses).round().astype(int)]
            doc["clearance"] = {"s": c[:, 0].tolist(), "values": c[:, 1].tolist()}
        if trajectory_rate is not None:
            from wheelplan.execution import time_scale

            traj = time_scale(path, problem.robot.steering, scaling, zones, problem.robot.footprint)
            rate = trajectory_rate
            cap = max_poses if max_samples is None else max_samples
            if cap is not None and traj.duration * rate + 2 > cap:
                rate = max(1e-3, (cap - 2) / max(traj.duration, 1e-9))
            doc["trajectory"] = traj.document(rate)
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


class DocumentError(ValueError):
    """A plan document that cannot be read back, naming the member and what is wrong with it."""


#: the most segments a plan document read back may have (a bound on the work it causes)
MAX_SEGMENTS = 100_000


def _numbers(value, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise DocumentError(f"{where} must be a list of {n} numbers, got {str(value)[:80]}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise DocumentError(f"{where} must be {n} finite numbers, got {str(value)[:80]}")
        out.append(float(v))
    return tuple(out)


def robot_of(doc: dict):
    """The planner.Robot of a plan document's ``robot`` member."""
    from wheelplan.planner import PlannerError, Robot
    from wheelplan.planner.robot import footprint_from

    r = doc.get("robot") if isinstance(doc, dict) else None
    if not isinstance(r, dict) or not isinstance(r.get("model"), str):
        raise DocumentError("the plan document's robot must be an object with a model")
    params = {k: v for k, v in r.items() if k not in ("model", "footprint") and v is not None}
    try:
        fp = footprint_from(r["footprint"]) if isinstance(r.get("footprint"), dict) else None
        return Robot(r["model"], params, fp)
    except (PlannerError, KeyError, TypeError, ValueError) as e:
        raise DocumentError(f"the plan document's robot: {e}") from None


def path_of(doc: dict):
    """The steering Path of a plan document's ``segments`` (None when the plan has no path)."""
    from wheelplan.steering import Path
    from wheelplan.steering.path import Segment

    segs = doc.get("segments") if isinstance(doc, dict) else None
    if not isinstance(segs, list):
        raise DocumentError("the plan document's segments must be a list")
    if len(segs) > MAX_SEGMENTS:
        raise DocumentError(f"the plan document has {len(segs)} segments, more than {MAX_SEGMENTS}")
    if not segs:
        return None
    out = []
    for i, s in enumerate(segs):
        where = f"segments[{i}]"
        if not isinstance(s, dict) or not isinstance(s.get("controls"), dict):
            raise DocumentError(f"{where} must be an object with kind, direction, length, angle, duration, start, "
                                "end and controls")
        length, angle, duration = (_numbers([s.get(k)], 1, f"{where}.{k}")[0] for k in ("length", "angle", "duration"))
        if length < 0 or duration < 0:
            raise DocumentError(f"{where}: length and duration must be >= 0, got {length:g} and {duration:g}")
        c = s["controls"]
        twist = _numbers([c.get("v_x"), c.get("v_y"), c.get("omega")], 3, f"{where}.controls")
        direction = s.get("direction")
        if direction not in (1, -1):
            raise DocumentError(f"{where}.direction must be 1 or -1, got {direction!r}")
        out.append(Segment(str(s.get("kind")), direction, length, angle, duration,
                           _numbers(s.get("start"), 3, f"{where}.start"), _numbers(s.get("end"), 3, f"{where}.end"),
                           twist))
    cost = doc.get("cost")
    cost = float(cost) if isinstance(cost, (int, float)) and not isinstance(cost, bool) else math.nan
    return Path(tuple(out), cost, "", out[0].start, out[-1].end)
