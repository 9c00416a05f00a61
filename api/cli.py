"""The ``wheelplan`` command line.

Errors a user can act on print one line to stderr and exit 2; nothing prints a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from typing import Sequence

import steering
from steering import DiffDrive, Dubins, Omni, Path, ReedsShepp

# maps (and matplotlib for pictures) load only for the commands that need them: `steer` stays quick
MAP_OPTIONS = {"unknown": str, "cell_size": float, "scale": float, "resolution": float, "threshold": float}

ROBOTS = ("dubins", "reeds-shepp", "diff-drive", "omni")
POSE_OPTIONS = ("--start", "--goal")
_NUMBER = r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?"
_POSE = re.compile(rf"^{_NUMBER}(,{_NUMBER}){{2}}$")


class UsageError(Exception):
    """Bad command-line input: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse would print usage and exit; we want one line
        raise UsageError(message)


def parse_pose(text: str, degrees: bool = False) -> tuple[float, float, float]:
    """'x,y,theta' (m, m, rad; degrees with ``degrees``) as a tuple."""
    if not _POSE.match(text.strip()):
        raise UsageError(f"a pose is x,y,theta (three numbers separated by commas), got {text!r}")
    x, y, th = (float(v) for v in text.split(","))
    return x, y, math.radians(th) if degrees else th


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


def build_robot(args) -> steering.SteeringFunction:
    """The steering model the flags describe."""
    if args.robot == "dubins":
        return Dubins(args.turning_radius, speed=args.speed)
    if args.robot == "reeds-shepp":
        return ReedsShepp(args.turning_radius, reverse_penalty=args.reverse_penalty,
                          gear_change_penalty=args.gear_change_penalty, speed=args.speed)
    if args.robot == "diff-drive":
        return DiffDrive(args.v_max, args.omega_max)
    return Omni.four_mecanum(args.wheel_radius, args.half_length, args.half_width, args.wheel_speed_max) \
        if args.omni == "mecanum" else Omni.three_omniwheel(args.wheel_radius, args.half_length, args.wheel_speed_max)


def path_document(sf: steering.SteeringFunction, p: Path, step: float) -> dict:
    """A JSON-ready description of a steering path: segments in SI units and sampled poses."""
    return {
        "robot": sf.name,
        "word": p.word,
        "cost": p.cost,
        "length": p.length,
        "duration": p.duration,
        "cusps": p.cusps,
        "start": list(p.start),
        "end": list(p.end),
        "segments": [
            {"kind": s.kind, "direction": s.direction, "length": s.length, "angle": s.angle,
             "duration": s.duration, "start": list(s.start), "end": list(s.end),
             "controls": {"v_x": s.twist[0], "v_y": s.twist[1], "omega": s.twist[2]}}
            for s in p.segments
        ],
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
    print("\nThe same two poses for the other models (turning radius 0.5 m):")
    for sf in (Dubins(0.5), ReedsShepp(0.5), Omni.four_mecanum(0.05, 0.3, 0.2, 10.0)):
        print(f"{sf!r}")
        print(_describe(sf.path((0, 0, 0), goal)))
    return 0


def cmd_steer(args) -> int:
    sf = build_robot(args)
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
    import maps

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
    from api.render import FORMATS, save_map_picture

    import os

    if os.path.splitext(args.out)[1].lower() not in FORMATS:
        raise UsageError(f"-o must end in .png or .svg, got {args.out!r}")
    save_map_picture(m, args.out, title=args.file)
    print(f"wrote {args.out}")
    return 0


def make_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="wheelplan", description="Motion planning for wheeled mobile robots.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("demo", help="the book's diff-drive example and the other models on the same poses")
    s = sub.add_parser("steer", help="the exact obstacle-free optimal path between two poses")
    s.add_argument("--robot", choices=ROBOTS, required=True)
    s.add_argument("--start", required=True, help="x,y,theta (m, m, rad)")
    s.add_argument("--goal", required=True, help="x,y,theta (m, m, rad)")
    s.add_argument("--degrees", action="store_true", help="theta of --start and --goal in degrees")
    s.add_argument("--turning-radius", type=float, default=1.0, help="m (dubins, reeds-shepp)")
    s.add_argument("--speed", type=float, default=1.0, help="m/s (dubins, reeds-shepp)")
    s.add_argument("--reverse-penalty", type=float, default=1.0, help="cost factor on reversing (reeds-shepp)")
    s.add_argument("--gear-change-penalty", type=float, default=0.0, help="m per cusp (reeds-shepp)")
    s.add_argument("--v-max", type=float, default=0.5, help="m/s (diff-drive)")
    s.add_argument("--omega-max", type=float, default=1.0, help="rad/s (diff-drive)")
    s.add_argument("--omni", choices=("mecanum", "three-omniwheel"), default="mecanum")
    s.add_argument("--wheel-radius", type=float, default=0.05, help="m (omni)")
    s.add_argument("--half-length", type=float, default=0.3, help="m: l of (13.10), or d of (13.9) (omni)")
    s.add_argument("--half-width", type=float, default=0.2, help="m: w of (13.10) (omni mecanum)")
    s.add_argument("--wheel-speed-max", type=float, default=10.0, help="rad/s (omni)")
    s.add_argument("--step", type=float, default=0.05, help="sampling step of --json poses (m, rad)")
    s.add_argument("--json", action="store_true", help="print the path as JSON")
    mp = sub.add_parser("map", help="look at a map file")
    msub = mp.add_subparsers(dest="map_command", required=True, parser_class=_Parser)
    for name, helptext in (("info", "size, resolution, bounds and occupancy"), ("show", "draw the map to a picture")):
        c = msub.add_parser(name, help=helptext)
        c.add_argument("file")
        c.add_argument("--unknown", choices=("blocked", "free"), help="ROS maps: cells between the thresholds")
        c.add_argument("--cell-size", type=float, help="MovingAI maps: metres per cell")
        c.add_argument("--scale", type=float, help="polygon maps: metres per unit")
        c.add_argument("--resolution", type=float, help="plain images: metres per pixel")
        c.add_argument("--threshold", type=float, help="plain images: darker than this (0..1) is occupied")
        if name == "info":
            c.add_argument("--json", action="store_true")
        else:
            c.add_argument("-o", "--out", required=True, help="picture file, .png or .svg")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = make_parser().parse_args(join_negative_values(argv))
        status = {"demo": cmd_demo, "steer": cmd_steer, "map": cmd_map}[args.command](args)
        sys.stdout.flush()  # here, so that a closed pipe is caught below and not at exit
        return status
    except (UsageError, ValueError) as e:  # SteeringError and MapFormatError are ValueErrors
        print(f"wheelplan: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader (| head) went away: not an error of ours, and no traceback at exit
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
