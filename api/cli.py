"""The ``wheelplan`` command line.

Errors a user can act on print one line to stderr and exit 2; nothing prints a traceback.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import re
import sys
import time
from typing import Sequence

from wheelplan import steering
from wheelplan.api.entry import interrupted
from wheelplan.steering import MODELS, DiffDrive, Path

# maps (and matplotlib for pictures) load only for the commands that need them: `steer` stays quick
MAP_OPTIONS = {"unknown": str, "cell_size": float, "scale": float, "resolution": float, "threshold": float,
               "keepout": str}

POSE_OPTIONS = ("--start", "--goal")
_NUMBER = r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?"
_POSE = re.compile(rf"^{_NUMBER}(,{_NUMBER}){{2}}$")


def exit_status(outcome) -> int:
    """The exit status of ``wheelplan solve`` for a plan's Outcome: 0 a path to the goal; 1 planned, but no path
    to the goal (approximate, timeout, no valid path, start or goal outside the map or occupied); 3 the planner
    failed or crashed; 130 cancelled.  (2 is bad input, before any plan.)"""
    from wheelplan.planner.outcome import Outcome  # here: `wheelplan steer` loads no planner

    table = {Outcome.EXACT: 0, Outcome.CANCELLED: 130, Outcome.CRASHED: 3, Outcome.FAILED: 3}
    return table.get(outcome, 1)


class UsageError(Exception):
    """Bad command-line input: printed as one line, exit status 2."""


class _DefaultsFormatter(argparse.HelpFormatter):
    """Help that shows each option's default (where it has one)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.option_strings and action.default not in (None, False, argparse.SUPPRESS) and "default" not in text:
            text += " (default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _DefaultsFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message):  # argparse would print usage and exit; we want one line
        raise UsageError(message)


def parse_pose(text: str, degrees: bool = False) -> tuple[float, float, float]:
    """'x,y,theta' (m, m, rad; degrees with ``degrees``) as a tuple; a heading in radians outside
    [-2 pi, 2 pi] is taken for degrees given without ``--degrees`` and refused."""
    if not _POSE.match(text.strip()):
        raise UsageError(f"a pose is x,y,theta (three numbers separated by commas), got {text!r}")
    x, y, th = (float(v) for v in text.split(","))
    if not degrees and abs(th) > 2 * math.pi:
        raise UsageError(f"the heading {th:g} of {text!r} is outside [-2 pi, 2 pi] rad: add --degrees for degrees")
    return x, y, math.radians(th) if degrees else th


def writable(path: str, flag: str) -> str:
    """``path`` if a file can be written there (its folder exists, it is not a folder), else UsageError: checked
    before the work whose result it will hold."""
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise UsageError(f"{flag} {path!r} is a folder: give a file name")
    if not os.path.isdir(folder):
        raise UsageError(f"{flag} {path!r}: the folder {os.path.dirname(path) or '.'!r} does not exist")
    if not os.access(folder, os.W_OK):
        raise UsageError(f"{flag} {path!r}: the folder is not writable")
    return path


def check_outputs(args) -> None:
    """--out and --picture (.png or .svg) writable, checked before the work whose results they will hold."""
    if args.picture and os.path.splitext(args.picture)[1].lower() not in (".png", ".svg"):
        raise UsageError(f"--picture must end in .png or .svg, got {args.picture!r}")
    for flag, path in (("--out", args.out), ("--picture", args.picture)):
        if path:
            writable(path, flag)


def join_negative_values(argv: Sequence[str]) -> list[str]:
    """Let ``--start -3.5,2,0`` through: argparse would take the value for an unknown flag."""
    out: list[str] = []
    it = iter(argv)
    for tok in it:
        if tok in POSE_OPTIONS:
            nxt = next(it, None)
            if nxt is None:
                out.append(tok)
            else:
                out.append(f"{tok}={nxt}")
        else:
            out.append(tok)
    return out


def robot_flags() -> dict[str, tuple[str, type, str]]:
    """--flag -> (parameter, type, help) for every parameter of the registered models (wheelplan.steering.models)."""
    seen: dict[str, tuple] = {}  # flag -> (its first Parameter, the models that take it)
    for m in MODELS.values():
        for p in m.parameters:
            seen.setdefault("--" + p.name.replace("_", "-"), (p, []))[1].append(m.name)
    defaults = {}
    for m in MODELS.values():
        for p in m.parameters:
            defaults.setdefault(p.name, set()).add(p.default)
    out = {}
    for flag, (p, models) in seen.items():
        same = defaults[p.name]
        default = f"; default {next(iter(same)):g}" if len(same) == 1 and isinstance(next(iter(same)), (int, float)) \
            and next(iter(same)) is not None else ""
        out[flag] = (p.name, str if p.choices else float, f"{p.unit}: {p.help} ({', '.join(models)}{default})")
    return out


def add_robot_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", choices=list(MODELS), help="the robot model")
    p.add_argument("--robot-file", help="YAML: model, its parameters, footprint (as the HTTP API's robot)")
    for flag, (name, typ, helptext) in robot_flags().items():
        p.add_argument(flag, dest=name, type=typ, help=helptext)
    p.add_argument("--footprint", help="circle:R | box:LxW[,rear] | polygon:x1,y1;x2,y2;... (m, robot frame)")


def parse_footprint(text: str):
    """A footprint from 'circle:R', 'box:LxW[,rear]' or 'polygon:x1,y1;x2,y2;...' (metres)."""
    from wheelplan.maps.footprint import Footprint

    kind, _, rest = text.partition(":")
    try:
        if kind == "circle":
            return Footprint.circle(float(rest))
        if kind == "box":
            dims, _, rear = rest.partition(",")
            length, width = (float(v) for v in dims.lower().split("x"))
            return Footprint.box(length, width, rear=float(rear) if rear else None)
        if kind == "polygon":
            return Footprint.polygon([[float(v) for v in pt.split(",")] for pt in rest.split(";") if pt.strip()])
    except ValueError as e:
        if "could not convert" in str(e) or "not enough values" in str(e) or "too many values" in str(e):
            raise UsageError(f"--footprint {text!r}: expected circle:R, box:LxW[,rear] or polygon:x1,y1;x2,y2;...") from None
        raise
    raise UsageError(f"--footprint must start with circle:, box: or polygon:, got {text!r}")


def footprint_from_dict(d, where: str):
    from wheelplan.planner import PlannerError
    from wheelplan.planner.robot import footprint_from

    if not isinstance(d, dict) or "type" not in d:
        raise UsageError(f"{where}: footprint must be a mapping with a 'type' (circle, box, polygon)")
    try:
        return footprint_from(d)
    except KeyError as e:
        raise UsageError(f"{where}: footprint of type {d['type']} needs '{e.args[0]}'") from None
    except PlannerError as e:
        raise UsageError(f"{where}: {e}") from None


def robot_from_args(args):
    """The planner.Robot the flags (or --robot-file) describe; only the flags given are passed on."""
    from wheelplan.planner import Robot

    params, footprint, model = {}, None, args.robot
    if args.robot_file:
        import yaml

        from wheelplan.maps.files import load_yaml, read_text

        try:
            doc = load_yaml(read_text(args.robot_file))
        except yaml.YAMLError as e:
            raise UsageError(f"{args.robot_file}: not valid YAML ({str(e).splitlines()[0]})") from None
        if not isinstance(doc, dict) or "model" not in doc:
            raise UsageError(f"{args.robot_file}: expected a mapping with 'model'")
        doc = dict(doc)
        model = model or doc.pop("model")
        doc.pop("model", None)
        if "footprint" in doc:
            footprint = footprint_from_dict(doc.pop("footprint"), args.robot_file)
        params.update(doc)
    if model is None:
        raise UsageError(f"give --robot ({', '.join(MODELS)}) or --robot-file")
    for name, _, _ in robot_flags().values():
        v = getattr(args, name)
        if v is not None:
            params[name] = v
    if args.footprint:
        footprint = parse_footprint(args.footprint)
    return Robot(model, params, footprint)


def path_document(sf: steering.SteeringFunction, p: Path, step: float) -> dict:
    """A JSON-ready description of a steering path: segments in SI units and sampled poses."""
    from wheelplan.api.documents import segments_document

    return {
        "robot": sf.name,
        "word": p.word,
        "cost": p.cost,
        "length": p.length,
        "duration": p.duration,
        "cusps": p.cusps,
        "start": list(p.start),
        "end": list(p.end),
        "segments": segments_document(p),
        "poses": p.sample(step).tolist(),
    }


def _describe(p: Path) -> str:
    lines = [f"  {p.word or '(no motion)'}: cost {p.cost:.4f}, length {p.length:.4f} m, duration {p.duration:.4f} s"]
    for s in p.segments:
        what = f"{abs(s.angle):.4f} rad" if s.kind == "spin" else f"{s.length:.4f} m"
        gear = "" if s.kind in ("spin", "twist") else (" forward" if s.direction > 0 else " reverse")
        lines.append(f"    {s.kind:5s}{gear:8s} {what:>12s}  {s.duration:.4f} s  -> "
                     f"({s.end[0]:.3f}, {s.end[1]:.3f}, {s.end[2]:.3f})")
    return "\n".join(lines)


def cmd_demo(args) -> int:
    goal = (1.924, 0.383, -7 * math.pi / 8)
    dd = DiffDrive(1.0, 1.0)
    best = dd.path((0, 0, 0), goal)
    lfr = math.pi / 16 + math.hypot(goal[0], goal[1]) + 15 * math.pi / 16
    print("Modern Robotics, Figure 13.17: a diff drive with v_max = omega_max = 1")
    print("from (0, 0, 0) to (x, y, theta) = (1.924, 0.383, -7 pi/8)")
    print(f"  LFR (spin to face the goal, drive, spin): {lfr:.3f} s")
    print("time-optimal, by the exact decision procedure:")
    print(_describe(best))
    print("\nThe same two poses for the other models (turning radius 0.5 m, the rest at their defaults):")
    for m in MODELS.values():
        if m.name == dd.name:
            continue
        sf = m.steering({"turning_radius": 0.5} if "turning_radius" in m.defaults() else {})
        print(f"{sf!r}")
        print(_describe(sf.path((0, 0, 0), goal)))
    return 0


def cmd_steer(args) -> int:
    sf = robot_from_args(args).steering
    q0, q1 = parse_pose(args.start, args.degrees), parse_pose(args.goal, args.degrees)
    p = sf.path(q0, q1)
    if args.json:
        json.dump(path_document(sf, p, args.step), sys.stdout)
        print()
    else:
        print(repr(sf))
        print(_describe(p))
    return 0


def map_options(args) -> dict:
    """The map-reading options the user gave (only those: a format refuses options it does not take)."""
    return {k: getattr(args, k) for k in MAP_OPTIONS if getattr(args, k, None) is not None}


def map_info(m, path: str) -> dict:
    info = {"file": path, "bounds": list(m.bounds), "width_m": m.bounds[2] - m.bounds[0],
            "height_m": m.bounds[3] - m.bounds[1], "occupancy": m.occupancy()}
    if m.is_grid:
        h, w = m.shape
        info.update(kind="grid", cells=[w, h], resolution=m.resolution, origin=list(m.origin),
                    occupied_cells=int(m.occupied.sum()),
                    unknown_cells=None if m.unknown is None else int(m.unknown.sum()))
    else:
        info.update(kind="polygons", polygons=len(m.polygons))
    return info


def cmd_map(args) -> int:
    from wheelplan import maps

    m = maps.load(args.file, **map_options(args))
    if args.map_command == "info":
        info = map_info(m, args.file)
        if args.json:
            json.dump(info, sys.stdout)
            print()
        else:
            b = info["bounds"]
            print(f"{args.file}: {info['kind']} map")
            if info["kind"] == "grid":
                print(f"  cells       {info['cells'][0]} x {info['cells'][1]} at {info['resolution']:g} m")
                print(f"  origin      ({info['origin'][0]:g}, {info['origin'][1]:g}) m")
                unk = "" if info["unknown_cells"] is None else f", {info['unknown_cells']} unknown"
                print(f"  occupied    {info['occupied_cells']} cells ({100 * info['occupancy']:.2f} %){unk}")
            else:
                print(f"  polygons    {info['polygons']} ({100 * info['occupancy']:.2f} % of the bounds)")
            print(f"  bounds      x {b[0]:g} .. {b[2]:g} m, y {b[1]:g} .. {b[3]:g} m ({info['width_m']:g} x {info['height_m']:g} m)")
        return 0
    from wheelplan.api.render import FORMATS, save_map_picture

    if os.path.splitext(args.out)[1].lower() not in FORMATS:
        raise UsageError(f"-o must end in .png or .svg, got {args.out!r}")
    save_map_picture(m, writable(args.out, "-o"), title=args.file)
    print(f"wrote {args.out}")
    return 0


def add_map_flags(c: argparse.ArgumentParser) -> None:
    c.add_argument("--unknown", choices=("blocked", "free"), help="ROS maps: cells between the thresholds")
    c.add_argument("--cell-size", type=float, help="MovingAI maps: metres per cell")
    c.add_argument("--scale", type=float, help="polygon maps: metres per unit")
    c.add_argument("--resolution", type=float, help="plain images: metres per pixel")
    c.add_argument("--threshold", type=float, help="plain images: darker than this (0..1) is occupied")
    c.add_argument("--keepout", metavar="MASK", help="a keepout mask (a grid map, as nav2's keepout filter reads "
                                                   "it): its occupied cells are kept out of by the whole footprint")


#: planners `solve` runs in its own process: they use no OMPL (nothing to isolate), and starting the planning
#: worker would cost more than most of their plans (bench/cli.py)
IN_PROCESS = ("lattice", "subdivision")


def cmd_solve(args) -> int:
    from wheelplan import maps
    from wheelplan.planner import Outcome, Problem, solve

    m = maps.load(args.map, **map_options(args))
    robot = robot_from_args(args)
    if args.scen:
        scen = maps.load_scen(args.scen)
        if not 0 <= args.index < len(scen):
            raise UsageError(f"--index {args.index} is not a query of {args.scen} (it has {len(scen)})")
        start, goal = scen[args.index].poses(args.cell_size or 1.0)
    else:
        if not args.start or not args.goal:
            raise UsageError("give --start and --goal, or --scen FILE --index K")
        start, goal = parse_pose(args.start, args.degrees), parse_pose(args.goal, args.degrees)
    try:
        tol = [float(v) for v in args.goal_tolerance.split(",")]
    except ValueError:
        tol = []
    if len(tol) != 2:
        raise UsageError(f"--goal-tolerance is 'metres,radians', got {args.goal_tolerance!r}")
    check_outputs(args)
    if not (args.step > 0):
        raise UsageError(f"--step must be > 0, got {args.step}")
    scaling = time_scaling_from(args)
    if args.trajectory_rate is not None and not (1e-3 <= args.trajectory_rate <= 1e4):
        raise UsageError(f"--trajectory-rate must be between 0.001 and 10000 Hz, got {args.trajectory_rate:g}")
    noise = parse_noise(args.noise) if args.noise else None
    zones = speed_zones_from(args)
    if args.check_execution is not None:
        from wheelplan.execution.check import MAX_RUNS

        if not 1 <= args.check_execution <= MAX_RUNS:
            raise UsageError(f"--check-execution takes 1 to {MAX_RUNS} runs, got {args.check_execution}")
    elif args.noise:
        raise UsageError("--noise is the noise of --check-execution's runs: give --check-execution N too")
    problem = Problem(m, robot, start, goal, planner=args.planner, time_limit=args.time_limit, seed=args.seed,
                      goal_tolerance=tuple(tol), smooth=args.smooth, shortcut=args.shortcut,
                      primitives=args.primitives, headings=args.headings, heuristic_weight=args.heuristic_weight,
                      non_straight_penalty=args.non_straight_penalty, max_iterations=args.max_iterations)
    if m.is_grid:  # a footprint too large for the map's cells is the user's error (exit 2), found before the work
        from wheelplan.maps.gridcheck import check_footprint

        check_footprint(robot.footprint, m.resolution)
    if args.primitives:  # a bad file is the user's error (exit 2), found here rather than in the worker
        from wheelplan.planner.lattice.formats import load_primitives

        load_primitives(args.primitives, robot)
    if problem.planner in IN_PROCESS:  # no OMPL: no crash to isolate, and no worker to start
        from wheelplan.planner.pipeline import plan

        t0 = time.perf_counter()
        result = plan(problem)
        result.stats.wall_time = time.perf_counter() - t0
    else:
        result = solve(problem, keep_warm=False)
    from wheelplan.api.documents import anytime_summary

    check = None
    if args.check_execution is not None and result.path is not None:
        from wheelplan.execution import check_execution
        from wheelplan.maps.collision import CollisionWorld

        check = check_execution(result.path, robot.steering, CollisionWorld(m, robot.footprint),
                                args.check_execution, noise, seed=args.seed, scaling=scaling, zones=zones)
    if args.out:
        from wheelplan.api.documents import plan_document

        doc = plan_document(problem, result, args.step, trajectory_rate=args.trajectory_rate, scaling=scaling,
                            zones=zones)
        if check is not None:
            doc["stats"]["execution"] = check.document()
        with open(args.out, "w") as f:
            json.dump(doc, f, indent=1)
    if args.picture:
        from wheelplan.api.render import save_plan_picture

        save_plan_picture(problem, result, args.picture)
    if result.status == Outcome.EXACT:
        p = result.path
        print(f"exact: cost {p.cost:.3f}, length {p.length:.3f} m, duration {p.duration:.3f} s, {p.cusps} cusp{'' if p.cusps == 1 else 's'}, "
              f"{len(p.segments)} segments, planned in {result.stats.planning_time:.2f} s"
              + anytime_summary(result.stats, " (") + (")" if result.stats.improvements else "")
              + (f"; wrote {args.out}" if args.out else "") + (f", {args.picture}" if args.picture else ""))
        if check is not None:
            print(f"followed {check.runs} times ({check.controller} at {check.rate:g} Hz, wheel noise "
                  f"{check.noise.wheel:g}, slip {check.noise.slip:g}): {check.collision_free} of {check.runs} "
                  f"collision-free, worst clearance {check.worst_clearance:.3f} m, worst tracking error "
                  f"{check.worst_position_error:.3f} m and {check.worst_heading_error:.3f} rad")
        return 0
    print(f"wheelplan: {result.status}: {result.reason}", file=sys.stderr)
    return exit_status(result.status)


def add_time_scaling_flags(c: argparse.ArgumentParser) -> None:
    from wheelplan.execution.trajectory import DEFAULT_MARGIN

    c.add_argument("--margin", type=float, default=DEFAULT_MARGIN,
                   help="trajectory: share of the speed limits kept free for the controller, in [0, 1)")
    c.add_argument("--max-accel", type=float, help="trajectory: linear acceleration limit (m/s^2; default none)")
    c.add_argument("--max-angular-accel", type=float, help="trajectory: angular acceleration limit (rad/s^2; default none)")
    c.add_argument("--speed-zones", metavar="MASK", help="trajectory: a speed mask (a map_server YAML in mode scale "
                                                       "or raw, as nav2's speed filter reads it): while any part of "
                                                       "the footprint is on a zone, at most its percent of the top "
                                                       "speed")


def speed_zones_from(args):
    """The speed zones --speed-zones names (maps.zones.SpeedZones), or None."""
    if not args.speed_zones:
        return None
    from wheelplan.maps.zones import load_speed_mask

    return load_speed_mask(args.speed_zones)


def time_scaling_from(args):
    from wheelplan.execution import TimeScaling

    return TimeScaling(args.margin, args.max_accel, args.max_angular_accel)


def parse_numbers(text: str, flag: str, n: int | None = None) -> tuple[float, ...]:
    """'a,b,c' as floats (``n`` of them when given); UsageError naming the flag."""
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        vals = ()
    if not vals or (n is not None and len(vals) != n) or not all(math.isfinite(v) for v in vals):
        want = f"{n} numbers" if n else "numbers"
        raise UsageError(f"{flag} takes {want} separated by commas, got {text!r}")
    return vals


def parse_noise(text: str):
    """'wheel=0.02,slip=0.01' (either may be left out) as an execution.Noise."""
    from wheelplan.execution import Noise

    given = {}
    for part in filter(None, text.split(",")):
        key, eq, val = part.partition("=")
        if key.strip() not in ("wheel", "slip") or not eq:
            raise UsageError(f"--noise is wheel=S,slip=S (relative standard deviations), got {text!r}")
        try:
            given[key.strip()] = float(val)
        except ValueError:
            raise UsageError(f"--noise {key.strip()} must be a number, got {val!r}") from None
    return Noise(**given)


def read_plan_json(path: str) -> dict:
    from wheelplan.maps.files import read_text

    try:
        doc = json.loads(read_text(path))
    except json.JSONDecodeError as e:
        raise UsageError(f"{path}: not JSON ({e.msg} at line {e.lineno} column {e.colno})") from None
    if not isinstance(doc, dict):
        raise UsageError(f"{path}: expected a plan document (a JSON object)")
    return doc


def cmd_simulate(args) -> int:
    from wheelplan.api.documents import DocumentError, path_of, robot_of
    from wheelplan.execution import simulate, tracker

    doc = read_plan_json(args.plan)
    try:
        robot, path = robot_of(doc), path_of(doc)
    except DocumentError as e:
        raise UsageError(f"{args.plan}: {e}") from None
    if path is None:
        raise UsageError(f"{args.plan}: the plan has no path to follow (status {doc.get('status')!r})")
    check_outputs(args)
    point = None
    if args.reference_point:
        pt = parse_numbers(args.reference_point, "--reference-point")
        if len(pt) > 2:
            raise UsageError(f"--reference-point is x_r[,y_r] (m), got {args.reference_point!r}")
        point = (pt[0], pt[1] if len(pt) > 1 else 0.0)
    gains = parse_numbers(args.gains, "--gains") if args.gains else None
    ctrl = tracker(path, robot.steering, time_scaling_from(args), args.controller, gains, point,
                   speed_zones_from(args), robot.footprint)
    traj = ctrl.trajectory
    world, m = None, None
    if args.map:
        from wheelplan import maps
        from wheelplan.maps.collision import CollisionWorld

        m = maps.load(args.map, **map_options(args))
        world = CollisionWorld(m, robot.footprint)
    noise, offset = parse_noise(args.noise), parse_numbers(args.initial_offset, "--initial-offset", 3)
    sim = simulate(ctrl, args.rate, offset, noise, args.seed, args.feedback, world)
    out = {"plan": os.path.basename(args.plan), "robot": robot.describe(), **sim.document()}
    if args.out:
        with open(args.out, "w") as f:
            json.dump(out, f, indent=1)
    if args.picture:
        from wheelplan.api.render import save_simulation_picture

        save_simulation_picture(sim, robot.footprint, args.picture, m)
    e, d = sim.tracking_error(), sim.odometry_drift()
    free = {None: "", True: ", the true motion collision-free", False: ", THE TRUE MOTION COLLIDES"}[sim.collision_free]
    print(f"{ctrl.name}: tracking error {e['position']['max']:.3f} m max, {e['position']['final']:.3f} m final, heading "
          f"{e['heading']['max']:.3f} rad max; odometry drift {d['final']:.3f} m final over {traj.duration:.2f} s{free}"
          + (f"; wrote {args.out}" if args.out else "") + (f", {args.picture}" if args.picture else ""))
    return 0 if sim.collision_free is not False else 1


def cmd_bench(args) -> int:
    from wheelplan.batch import ExperimentError, load_experiment, run_experiment
    from wheelplan.batch.outputs import print_summary

    try:
        exp = load_experiment(args.experiment)
        if os.path.exists(args.out) and not os.path.isdir(args.out):
            raise UsageError(f"--out {args.out!r} is a file: give a folder")
        frame = run_experiment(exp, args.out, args.executor, args.workers, args.keep_paths, progress=sys.stderr.isatty())
    except ExperimentError as e:
        raise UsageError(str(e)) from None
    except OSError as e:  # a folder that cannot be written (the error names its file), a scheduler that does not answer
        raise UsageError(f"{args.out if e.filename else args.executor}: {e}") from None
    from rich.console import Console

    print_summary(frame.to_dict("records"), Console(width=max(120, Console().width)))
    print(f"{len(frame)} runs; wrote {args.out}/results.db (OMPL's benchmark database), the .log files, runs.jsonl "
          f"and plots/")
    return 0


def cmd_primitives(args) -> int:
    from wheelplan.planner.lattice.formats import load_primitives, write_nav2
    from wheelplan.planner.lattice.primitive_cache import robot_lattice
    from wheelplan.planner.lattice.primitives import cached_primitives

    robot = robot_from_args(args)
    if args.action == "generate":
        if not (args.resolution and args.resolution > 0):
            raise UsageError(f"--resolution must be > 0 m, got {args.resolution}")
        writable(args.out, "-o")
        ps = cached_primitives(robot, args.resolution, args.headings)
        write_nav2(ps, args.out)
        robot_lattice(robot, args.resolution, args.headings)  # and its swept cells for the footprint, kept for planning
        print(f"{len(ps.primitives)} primitives for a {robot.model} robot, {ps.n_headings} headings, "
              f"{ps.resolution:g} m cells; wrote {args.out} (kept, with the footprint's swept cells, for planning)")
        return 0
    ps = load_primitives(args.file, robot)
    print(f"{args.file}: {len(ps.primitives)} primitives, {ps.n_headings} headings, {ps.resolution:g} m cells")
    for p in ps.primitives:
        print(f"  heading {p.start:2d} -> {p.end:2d}  cells {p.cells[0]:+4d},{p.cells[1]:+4d}  "
              f"cost {p.cost:8.4f}  {p.path.word}")
    return 0


def _ready_example_lattice(m) -> None:
    """Generate (once: it is kept on disk) the lattice primitives of the example's car, so that the example
    request with "planner": "lattice" does not spend its 2 s limit generating them (about 2 s)."""
    from wheelplan.maps.footprint import Footprint
    from wheelplan.planner import Robot
    from wheelplan.planner.lattice.primitive_cache import robot_lattice

    robot_lattice(Robot("reeds-shepp", {"turning_radius": 2.5}, Footprint.box(3.6, 1.6, 0.7)), m.resolution)


class _UvicornStyle(logging.Formatter):
    """'INFO:     message', as uvicorn writes its own lines."""

    def format(self, record: logging.LogRecord) -> str:
        return f"{record.levelname + ':':<10}{record.getMessage()}"


def cmd_serve(args) -> int:
    import uvicorn

    from wheelplan.api.guard import LOCAL_HOSTS
    from wheelplan.api.service import Limits, create_app

    # the service's own lines (start-up, readiness, one access line a request) as uvicorn writes its own
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_UvicornStyle())
    own = logging.getLogger("wheelplan")
    own.handlers[:] = [handler]
    own.setLevel(args.log_level.upper())
    own.propagate = False
    url = f"http://{args.host}:{args.port}"
    import sqlite3

    for flag, value in (("--max-cells", args.max_cells), ("--max-body-mb", args.max_body_mb), ("--queue", args.queue),
                        ("--workers", args.workers), ("--max-maps", args.max_maps),
                        ("--max-stored-mb", args.max_stored_mb)):
        if not value > 0:
            raise UsageError(f"{flag} must be > 0, got {value}")
    try:
        if args.executor != "local" and not args.executor.startswith("tcp://"):
            raise UsageError(f"--executor must be local or tcp://HOST:PORT (a Dask scheduler), got {args.executor!r}")
        hosts = [*LOCAL_HOSTS, *args.allowed_host]
        if args.host not in ("0.0.0.0", "::", ""):  # the name it was asked to listen on answers too
            hosts.append(args.host)
        app = create_app(db=args.db, workers=args.workers, token=args.token,
                         executor=None if args.executor == "local" else args.executor, allowed_hosts=hosts,
                         limits=Limits(queue=args.queue, map_cells=args.max_cells,
                                       upload_bytes=int(args.max_body_mb * 1024 * 1024), max_maps=args.max_maps,
                                       max_stored_bytes=int(args.max_stored_mb * 1024 * 1024)))
    except sqlite3.Error as e:  # a folder, a file that is not a database, a database another process broke
        raise UsageError(f"--db {args.db}: cannot use it as the service's database ({e})") from None
    if args.example:
        from wheelplan import maps

        store = app.state.store
        if not any(m["name"] == os.path.basename(args.example) for m in store.list_maps()):
            from wheelplan.api.decoding import map_summary

            m = maps.load(args.example)
            store.add_map(m, os.path.basename(args.example), map_summary(m))
        mid = next(m["id"] for m in store.list_maps() if m["name"] == os.path.basename(args.example))
        auth = f' -H "Authorization: Bearer {args.token}"' if args.token else ""
        print(f"wheelplan serving on {url}: open {url}/ in a browser to plan on a map (API docs: {url}/docs); "
              f"example map {os.path.basename(args.example)} is {mid}")
        print(f"  curl -s{auth} -X POST {url}/v1/plans -H 'Content-Type: application/json' -d "
              f"'{{\"map_id\": \"{mid}\", \"robot\": {{\"model\": \"reeds-shepp\", \"turning_radius\": 2.5, "
              f"\"footprint\": {{\"type\": \"box\", \"length\": 3.6, \"width\": 1.6, \"rear\": 0.7}}}}, "
              f"\"start\": [1.8, 8.0, 0], \"goal\": [15.85, 1.5, 1.5708], \"time_limit\": 2}}'")
        sys.stdout.flush()
        _ready_example_lattice(store.get_map(mid))
    else:
        print(f"wheelplan serving on {url}: open {url}/ in a browser to plan on a map (API docs: {url}/docs)",
              flush=True)
    uvicorn.run(app, host=args.host, port=args.port, log_level=args.log_level, access_log=False)
    return 0


def make_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="wheelplan", description="Motion planning for wheeled mobile robots.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("demo", help="the book's diff-drive example and the other models on the same poses")
    s = sub.add_parser("steer", help="the exact obstacle-free optimal path between two poses")
    add_robot_flags(s)
    s.add_argument("--start", required=True, help="x,y,theta (m, m, rad)")
    s.add_argument("--goal", required=True, help="x,y,theta (m, m, rad)")
    s.add_argument("--degrees", action="store_true", help="theta of --start and --goal in degrees")
    s.add_argument("--step", type=float, default=0.05, help="sampling step of --json poses (m, rad)")
    s.add_argument("--json", action="store_true", help="print the path as JSON")
    v = sub.add_parser("solve", help="plan a path among the obstacles of a map")
    v.add_argument("map", help="any map file maps.load reads")
    add_map_flags(v)
    add_robot_flags(v)
    v.add_argument("--start", help="x,y,theta (m, m, rad); required unless --scen gives it")
    v.add_argument("--goal", help="x,y,theta (m, m, rad); required unless --scen gives it")
    v.add_argument("--degrees", action="store_true", help="theta of --start and --goal in degrees")
    v.add_argument("--scen", help="MovingAI .scen file: take start and goal from query --index")
    v.add_argument("--index", type=int, default=0, help="query number in --scen (from 0)")
    from wheelplan.planner.registry import DEFAULT_PLANNER, PLANNERS

    v.add_argument("--planner", default=DEFAULT_PLANNER, help="one of: " + ", ".join(PLANNERS) + " (any case)")
    v.add_argument("--smooth", choices=("subdivision",), help="smooth the planner's waypoints by recursive subdivision")
    v.add_argument("--shortcut", choices=("deterministic", "random"), default="deterministic",
                   help="the shortcut pass: farthest-first, or random pairs seeded by --seed")
    v.add_argument("--time-limit", type=float, default=1.0, help="s")
    v.add_argument("--seed", type=int, default=1, help="OMPL planners' and the random shortcut's seed")
    v.add_argument("--goal-tolerance", default="0.01,0.01", help="position m, heading rad")
    v.add_argument("--step", type=float, default=0.05, help="sampling step of the poses in --out (m, rad)")
    v.add_argument("--primitives", help="lattice planners: a nav2 .json or SBPL .mprim primitive file "
                                        "(default: a set generated for the robot at the map's resolution)")
    v.add_argument("--headings", type=int, default=16, help="lattice planners: headings of a generated set")
    v.add_argument("--heuristic-weight", type=float, default=1.0,
                   help="lattice: stop once the plan is proven within this factor of the lattice optimum "
                        "(1: improve it until it is proven optimal or the time limit comes)")
    v.add_argument("--non-straight-penalty", type=float, default=1.0, help="lattice: cost factor on turning primitives")
    v.add_argument("--max-iterations", type=int, help="lattice: stop after this many expansions")
    v.add_argument("--out", help="write the plan as JSON here")
    v.add_argument("--picture", help="draw the plan here (.png or .svg)")
    v.add_argument("--trajectory-rate", type=float,
                   help="add the path's trajectory to --out, sampled at this rate (Hz; see --margin)")
    v.add_argument("--check-execution", type=int, metavar="N",
                   help="follow the plan N times in the simulation on the map (the model's tracking law at 50 Hz, "
                        "odometry feedback, seeds from --seed) and report the collision-free runs, the worst "
                        "clearance and the worst tracking error (in --out's stats.execution)")
    v.add_argument("--noise", default="", help="--check-execution's noise: wheel=S,slip=S (relative standard "
                                               "deviations per wheel and period; default wheel=0.02,slip=0.01)")
    add_time_scaling_flags(v)
    sm = sub.add_parser("simulate", help="simulate the robot following a plan: controller, wheel noise, odometry")
    sm.add_argument("plan", help="a plan document (wheelplan solve --out)")
    from wheelplan.execution.control import CONTROLLERS

    sm.add_argument("--controller", choices=list(CONTROLLERS),
                    help="the tracking law (default: nonlinear, or feedforward-pi for an omni robot)")
    sm.add_argument("--gains", help="the law's gains, comma-separated: nonlinear k1,k2,k3 (1,1,1); "
                                    "reference-point k_p (1); feedforward-pi k_p,k_i (1,0.1)")
    sm.add_argument("--reference-point", help="reference-point: x_r[,y_r] of P in the chassis frame (m; 0.3,0)")
    sm.add_argument("--rate", type=float, default=50.0, help="control rate (Hz)")
    sm.add_argument("--initial-offset", default="0,0,0", help="dx,dy,dtheta of the true start from the plan's "
                                                               "(m, m, rad, in the start's frame)")
    sm.add_argument("--noise", default="", help="wheel=S,slip=S: relative standard deviations per wheel and period")
    sm.add_argument("--seed", type=int, default=1, help="the noise's seed")
    sm.add_argument("--feedback", choices=("estimate", "truth"), default="estimate",
                    help="what the controller sees: the odometry estimate or the true pose")
    add_time_scaling_flags(sm)
    sm.add_argument("--map", help="check the true motion's swept footprint on this map (any map file)")
    add_map_flags(sm)
    sm.add_argument("--out", help="write the simulation as JSON here")
    sm.add_argument("--picture", help="draw the simulation here (.png or .svg)")
    pr = sub.add_parser("primitives", help="lattice motion primitives")
    psub = pr.add_subparsers(dest="action", required=True, parser_class=_Parser)
    g = psub.add_parser("generate", help="generate a set for a robot and write it as nav2 lattice JSON")
    add_robot_flags(g)
    g.add_argument("--resolution", type=float, required=True, help="grid resolution (m per cell)")
    g.add_argument("--headings", type=int, default=16, help="number of headings (a multiple of 4)")
    g.add_argument("-o", "--out", required=True, help="the .json file to write")
    sh = psub.add_parser("show", help="list a primitive file's moves as the robot would drive them")
    add_robot_flags(sh)
    sh.add_argument("file", help="nav2 .json or SBPL .mprim")
    bn = sub.add_parser("bench", help="run an experiment: maps x robots x planners x seeds, into OMPL's benchmark "
                                      "database")
    bn.add_argument("experiment", help="the experiment's YAML file")
    bn.add_argument("--out", required=True, help="the results' folder (the same folder resumes an experiment)")
    bn.add_argument("--executor", default="local", help="local (this machine's planning workers), dask-local "
                                                        "(a Dask LocalCluster) or tcp://HOST:PORT (a Dask scheduler)")
    bn.add_argument("--workers", type=int, default=2, help="runs at once (local), or the LocalCluster's workers")
    bn.add_argument("--keep-paths", action="store_true", help="keep each run's plan document in runs.jsonl")
    sv = sub.add_parser("serve", help="the planning service over HTTP")
    sv.add_argument("--host", default="127.0.0.1")
    sv.add_argument("--port", type=int, default=8000)
    sv.add_argument("--db", default="wheelplan.db", help="SQLite file of stored maps and plans")
    sv.add_argument("--workers", type=int, default=2, help="plans at once")
    sv.add_argument("--queue", type=int, default=64, help="plans queued or running before 429")
    sv.add_argument("--max-cells", type=int, default=16_000_000, help="cells a map may have (413 beyond)")
    sv.add_argument("--max-body-mb", type=float, default=64.0, help="MiB a request body may have (413 beyond)")
    sv.add_argument("--executor", default="local", help="local (this machine's planning workers) or tcp://HOST:PORT: "
                                                        "plan on that Dask scheduler's workers")
    sv.add_argument("--max-maps", type=int, default=1000, help="maps the store may hold (507 beyond)")
    sv.add_argument("--max-stored-mb", type=float, default=4096.0, help="MiB the stored maps may take, compressed "
                    "(507 beyond)")
    sv.add_argument("--allowed-host", action="append", default=[], metavar="NAME",
                    help="a name clients may address the service by (the Host header), besides localhost's and "
                         "--host's; repeatable; '*' allows any (behind a proxy that checks it)")
    sv.add_argument("--token", help="require 'Authorization: Bearer TOKEN' (all but /livez and /readyz)")
    sv.add_argument("--example", help="a map file to store at start-up if it is not stored yet")
    sv.add_argument("--log-level", choices=("critical", "error", "warning", "info", "debug"), default="info",
                    help="the console's detail: info has the start-up, the readiness and a line a request")
    mp = sub.add_parser("map", help="look at a map file")
    msub = mp.add_subparsers(dest="map_command", required=True, parser_class=_Parser)
    for name, helptext in (("info", "size, resolution, bounds and occupancy"), ("show", "draw the map to a picture")):
        c = msub.add_parser(name, help=helptext)
        c.add_argument("file")
        add_map_flags(c)
        if name == "info":
            c.add_argument("--json", action="store_true")
        else:
            c.add_argument("-o", "--out", required=True, help="picture file, .png or .svg")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = make_parser().parse_args(join_negative_values(argv))
        status = {"demo": cmd_demo, "steer": cmd_steer, "map": cmd_map, "solve": cmd_solve,
                  "primitives": cmd_primitives, "serve": cmd_serve, "simulate": cmd_simulate, "bench": cmd_bench}[args.command](args)
        sys.stdout.flush()  # here, so that a closed pipe is caught below and not at exit
        return status
    except (UsageError, ValueError) as e:  # SteeringError and MapFormatError are ValueErrors
        print(f"wheelplan: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader (| head) went away: not an error of ours, and no traceback at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        return interrupted()


if __name__ == "__main__":
    sys.exit(main())
