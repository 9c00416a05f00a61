"""The command line's whole wait beside its planning time: where a small plan's wall time goes.

    .venv/bin/python bench/cli.py [--runs 5]

Runs `wheelplan solve` on the shipped parking lot (the README's car and poses)
as a user does, a fresh process each time, with a warm kernel cache, for the
lattice planner (planned in the command's own process) and RRTConnect (in a
planning worker the command starts), and prints per planner the median wall
time of the whole command, the planning time it reports, and the time to
import the package alone (python -c 'import wheelplan.api.cli').
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WHEELPLAN = os.path.join(os.path.dirname(sys.executable), "wheelplan")
CAR = ["--robot", "reeds-shepp", "--turning-radius", "2.5", "--footprint", "box:3.6x1.6,0.7",
       "--start", "1.8,8.0,0", "--goal", "15.85,1.5,90", "--degrees"]


def timed(cmd: list[str]) -> tuple[float, str]:
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=True)
    return time.perf_counter() - t0, out.stdout


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    lot = os.path.join(ROOT, "examples", "parking_lot.yaml")
    for planner in ("lattice", "RRTConnect"):  # once each first: the kernel and primitive caches are warm
        timed([WHEELPLAN, "solve", lot, *CAR, "--planner", planner, "--time-limit", "1"])
    imports = [timed([sys.executable, "-c", "import wheelplan.api.cli"])[0] for _ in range(args.runs)]
    print(f"`wheelplan solve` on examples/parking_lot.yaml, the README's car, {args.runs} runs each, medians")
    print(f"{'planner':12s} {'wall s':>8s} {'planning s':>11s} {'rest s':>8s}")
    for planner in ("lattice", "RRTConnect"):
        walls, plans = [], []
        for _ in range(args.runs):
            wall, out = timed([WHEELPLAN, "solve", lot, *CAR, "--planner", planner, "--time-limit", "1"])
            walls.append(wall)
            plans.append(float(re.search(r"planned in ([0-9.]+) s", out).group(1)))
        w, p = statistics.median(walls), statistics.median(plans)
        print(f"{planner:12s} {w:8.3f} {p:11.3f} {w - p:8.3f}", flush=True)
    print(f"importing wheelplan.api.cli alone: {statistics.median(imports):.3f} s")


if __name__ == "__main__":
    main()
