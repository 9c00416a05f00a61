"""Primitive files of other planners: nav2's lattice JSON (read and write) and SBPL's ``.mprim`` (read).

An imported primitive keeps the file's start heading, end cell and end
heading; its motion is the robot's steering path through the file's
intermediate poses in order (the last one replaced by the exact lattice end),
so it is exact and drivable and passes through every pose the file gives.  A
step the robot cannot drive (a car asked to move sideways, turn in place or,
for Dubins, back up) is an error naming the file and the primitive.

nav2's ackermann files hold forward moves only; nav2 adds the reverse ones
when it plans a Reeds-Shepp car, and so does the import: each forward
primitive's time reversal, driven backwards.
A file written by :func:`write_nav2` keeps nav2's fields and adds a
``wheelplan`` entry (model and parameters); reading it back for the same
robot remakes each primitive as the steering function's own path.
"""

from __future__ import annotations

import datetime
import json
import math
import os

import numpy as np

from wheelplan.maps.files import read_text
from wheelplan.planner.errors import PlannerError
from wheelplan.planner.lattice.primitives import Primitive, PrimitiveSet, lattice_headings, steered
from wheelplan.planner.robot import Robot
from wheelplan.steering.base import wrap_angle, wrap_angles
from wheelplan.steering.path import concatenate

#: a step's steering cost over its lower bound beyond which the robot cannot follow the file
STEP_SLACK = 1.5


def _through(robot, poses: np.ndarray):
    """The steering path through ``poses`` step by step, or (None, why) at the first step the robot cannot drive."""
    sf = robot.steering
    legs = []
    for i in range(len(poses) - 1):
        a, b = poses[i], poses[i + 1]
        leg = sf.path(a, b)
        if leg.cost > STEP_SLACK * robot.steering.step_scale(a, b) + 1e-6:
            return None, (f"a {robot.model} robot cannot drive the step from {np.round(a, 4).tolist()} "
                          f"to {np.round(b, 4).tolist()} (it would take a {leg.word} path costing {leg.cost:.3g})")
        legs.append(leg)
    return (concatenate(legs) if legs else sf.path(poses[0], poses[0])), ""


def path_through(robot, poses: np.ndarray, where: str, res: float):
    """The robot's steering path through ``poses`` (K, 3).

    When some step cannot be driven as the file gives it (SBPL's unicycle set,
    for one, moves along 26.6 degrees with its heading at 22.5), the steering
    path from the first pose to the last stands in, if it passes within one
    cell (``res`` m) of every pose's position; otherwise PlannerError naming ``where``.
    """
    path, why = _through(robot, poses)
    if path is not None:
        return path
    direct = robot.steering.path(poses[0], poses[-1])
    along = direct.sample(0.25 * res)[:, :2]
    gap = max(float(np.min(np.hypot(*(along - q[:2]).T))) for q in poses)
    if direct.cusps == 0 and gap <= res:
        return direct
    raise PlannerError(f"{where}: {why}")


def _reversed(robot, res, p: Primitive, poses: np.ndarray, where: str) -> Primitive:
    dx, dy = p.cells
    back = poses[::-1].copy()
    back[:, 0] -= dx * res
    back[:, 1] -= dy * res
    return Primitive(p.end, p.start, (-dx, -dy), path_through(robot, back, where + " (reversed)", res), p.cost_factor,
                     tuple(map(tuple, back)))


def _finish(robot, res, headings, raw, source, add_reverse) -> PrimitiveSet:
    """Primitives from (start, end, (dx, dy), poses (K, 3) from the start cell centre, cost factor, name)."""
    prims = []
    for start, end, cells, poses, factor, name in raw:
        poses = np.array(poses, dtype=np.float64).reshape(-1, 3)
        first = (0.0, 0.0, wrap_angle(float(headings[start])))
        last = (cells[0] * res, cells[1] * res, wrap_angle(float(headings[end])))
        if len(poses) == 0 or math.hypot(poses[0, 0], poses[0, 1]) > 1e-9:
            poses = np.vstack([first, poses]) if len(poses) else np.array([first, last])
        poses[0] = first
        if len(poses) == 1 or math.hypot(poses[-1, 0] - last[0], poses[-1, 1] - last[1]) > 0.5 * res:
            poses = np.vstack([poses, last])
        poses[-1] = last
        poses[:, 2] = wrap_angles(poses[:, 2])
        where = f"{source}: primitive {name}"
        p = Primitive(start, end, cells, path_through(robot, poses, where, res), factor, tuple(map(tuple, poses)))
        prims.append((p, where))
    if add_reverse and any(p.direction == -1 for p, _ in prims):
        add_reverse = False  # the file has its reverse moves already
    out = []
    for p, where in prims:
        out.append(p)
        if add_reverse and p.direction == 1:
            out.append(_reversed(robot, res, p, np.array(p.poses), where))
    prims = out
    if not prims:
        raise PlannerError(f"{source}: the file holds no primitives")
    return PrimitiveSet(robot.model, res, headings, prims, dict(robot.params), source)


def read_nav2(path: str, robot) -> PrimitiveSet:
    """A nav2 lattice JSON file (nav2_smac_planner's lattice_primitives output) for ``robot``."""
    try:
        doc = json.loads(read_text(path))
        meta = doc["lattice_metadata"]
        res = float(meta["grid_resolution"])
        n = int(meta["num_of_headings"])
        headings = np.array(meta.get("heading_angles") or lattice_headings(n), dtype=np.float64)
        rows = doc["primitives"]
    except (ValueError, KeyError, TypeError) as e:
        raise PlannerError(f"{path}: not a nav2 lattice primitive file ({e.__class__.__name__}: {e})") from None
    if len(headings) != n or not res > 0:
        raise PlannerError(f"{path}: num_of_headings {n} and {len(headings)} heading_angles disagree, or grid_resolution {res} <= 0")
    own = doc.get("wheelplan")
    if own and own.get("generated") and own.get("model") == robot.model and _same_params(own.get("params", {}), robot.params):
        sf = robot.steering
        prims = []
        for i, p in enumerate(rows):
            s, e = int(p["start_angle_index"]), int(p["end_angle_index"])
            cells = tuple(int(round(v / res)) for v in p["poses"][-1][:2]) if p["poses"] else (0, 0)
            prims.append(steered(sf, headings, res, s, e, cells, float(p.get("cost_factor", 1.0))))
        return PrimitiveSet(robot.model, res, headings, prims, dict(robot.params), path)
    raw = []
    for i, p in enumerate(rows):
        try:
            s, e = int(p["start_angle_index"]), int(p["end_angle_index"])
            poses = np.array(p["poses"], dtype=np.float64).reshape(-1, 3)
        except (KeyError, TypeError, ValueError) as err:
            raise PlannerError(f"{path}: primitive {i}: {err}") from None
        if not (0 <= s < n and 0 <= e < n):
            raise PlannerError(f"{path}: primitive {p.get('trajectory_id', i)}: heading index out of 0..{n - 1}")
        end = poses[-1] if len(poses) else np.zeros(3)
        cells = (int(round(end[0] / res)), int(round(end[1] / res)))
        raw.append((s, e, cells, poses, 1.0, p.get("trajectory_id", i)))
    sf = robot.steering
    add_reverse = meta.get("motion_model") == "ackermann" and sf.reverses and sf.turning_radius > 0
    return _finish(robot, res, headings, raw, path, add_reverse)


def _same_params(a: dict, b: dict) -> bool:
    return set(a) == set(b) and all(a[k] == b[k] or (isinstance(a[k], (int, float)) and isinstance(b[k], (int, float))
                                                    and math.isclose(a[k], b[k])) for k in a)


def read_sbpl(path: str, robot) -> PrimitiveSet:
    """An SBPL ``.mprim`` file (cells and heading indices, intermediate poses in metres and radians) for ``robot``."""
    lines = [ln.strip() for ln in read_text(path).splitlines() if ln.strip()]
    pos = 0

    def field(name):
        nonlocal pos
        if pos >= len(lines) or not lines[pos].startswith(name):
            got = lines[pos] if pos < len(lines) else "the end of the file"
            raise PlannerError(f"{path}: line {pos + 1}: expected '{name}', got {got!r}")
        value = lines[pos][len(name):].strip()
        pos += 1
        return value

    try:
        res = float(field("resolution_m:"))
        if lines[pos].startswith("min_turning_radius_m:"):
            field("min_turning_radius_m:")
        n = int(field("numberofangles:"))
        angles = {}
        while pos < len(lines) and lines[pos].startswith("angle:"):
            k, a = lines[pos][len("angle:"):].split()
            angles[int(k)] = float(a)
            pos += 1
        total = int(field("totalnumberofprimitives:"))
        raw = []
        for _ in range(total):
            pid = field("primID:")
            s = int(field("startangle_c:"))
            dx, dy, e = (int(v) for v in field("endpose_c:").split())
            factor = float(field("additionalactioncostmult:"))
            if lines[pos].startswith("turning_radius:"):
                field("turning_radius:")
            k = int(field("intermediateposes:"))
            poses = np.array([[float(v) for v in lines[pos + j].split()] for j in range(k)]).reshape(-1, 3)
            pos += k
            raw.append((s % n, e % n, (dx, dy), poses, factor, pid))
    except (ValueError, IndexError) as err:
        raise PlannerError(f"{path}: line {pos + 1}: {err}") from None
    if not res > 0 or n < 1:
        raise PlannerError(f"{path}: resolution_m must be > 0 and numberofangles >= 1")
    headings = np.array([angles.get(k, k * 2 * math.pi / n) for k in range(n)], dtype=np.float64)
    return _finish(robot, res, headings, raw, path, False)


def load_primitives(path: str, robot) -> PrimitiveSet:
    """A primitive file by its extension: ``.json`` (nav2) or ``.mprim`` (SBPL)."""
    ext = os.path.splitext(path)[1].lower()
    if ext == ".json":
        return read_nav2(path, robot)
    if ext == ".mprim":
        return read_sbpl(path, robot)
    raise PlannerError(f"{path}: primitive files are .json (nav2) or .mprim (SBPL), not {ext or 'no extension'!r}")


def write_nav2(ps: PrimitiveSet, path: str, step: float | None = None) -> None:
    """``ps`` as a nav2 lattice JSON file; poses every ``step`` m (default: the resolution)."""
    step = step or ps.resolution
    rows = []
    for i, p in enumerate(ps.primitives):
        segs = p.path.segments
        arcs = [s for s in segs if s.kind in ("L", "R")]
        if p.poses is not None:
            poses = np.array(p.poses)[1:]
        else:
            poses = p.path.sample(step)[1:] if segs else np.array([ps.end_pose(p)])
        poses[:, 2] = np.mod(poses[:, 2], 2 * math.pi)
        rows.append({
            "trajectory_id": i, "start_angle_index": p.start, "end_angle_index": p.end,
            "left_turn": bool(sum(s.angle for s in segs) >= 0),
            "trajectory_radius": float(abs(arcs[0].length / arcs[0].angle)) if arcs and arcs[0].angle else 0.0,
            "trajectory_length": float(p.path.length), "arc_length": float(sum(s.length for s in arcs)),
            "straight_length": float(sum(s.length for s in segs if s.kind == "S")),
            "cost_factor": p.cost_factor, "poses": poses.tolist()})
    model = Robot(ps.model, ps.params).steering.nav2_motion_model
    doc = {"version": 1.0, "date_generated": datetime.date.today().isoformat(),
           "lattice_metadata": {"motion_model": model,
                                "turning_radius": float(ps.params.get("turning_radius") or 0.0),
                                "grid_resolution": ps.resolution, "num_of_headings": ps.n_headings,
                                "heading_angles": [float(a) for a in np.mod(ps.headings, 2 * math.pi)],
                                "number_of_trajectories": len(rows)},
           "primitives": rows,
           "wheelplan": {"model": ps.model, "params": ps.params, "generated": ps.source in ("generated", "cache")}}
    try:
        with open(path, "w") as f:
            json.dump(doc, f, indent=1)
    except OSError as e:
        raise PlannerError(f"cannot write {path}: {e.strerror}") from None
