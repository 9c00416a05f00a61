"""The command line's whole wait beside its planning time: where a small plan's wall time goes.

    .venv/bin/python bench/cli.py [--runs 5]

Runs `wheelplan solve` on the shipped parking lot as a user does, a fresh
command each time, with a warm kernel cache, two ways side by side: in the
command's own process (WHEELPLAN_DAEMON=0: imports, kernels loaded, and for
OMPL's planners the planning workers started, every time) and through the
user's warm command process (api/entry.py; started once before the timing).
Two problems: a small plan (a 0.25 m diff drive across the lot) and the
README's car parking in its bay (3.6 x 1.6 m, r = 2.5 m), each with the
lattice planner and RRTConnect, 1 s limit.  Printed per row: the median wall
time of the whole command, the planning time it reports, and the rest (what
the command costs beyond planning); and the time to import the package alone.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WHEELPLAN = os.path.join(os.path.dirname(sys.executable), "wheelplan")
LOT = os.path.join(ROOT, "examples", "parking_lot.yaml")
PROBLEMS = {
    "diff drive": ["--robot", "diff-drive", "--footprint", "circle:0.25", "--start", "2,8,0", "--goal", "21,6.5,0"],
    "README car": ["--robot", "reeds-shepp", "--turning-radius", "2.5", "--footprint", "box:3.6x1.6,0.7",
                   "--start", "1.8,8.0,0", "--goal", "15.85,1.5,90", "--degrees"],
}


def timed(cmd: list[str], env: dict) -> tuple[float, str]:
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=True, env=env)
    return time.perf_counter() - t0, out.stdout


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    folder = tempfile.mkdtemp(prefix="wheelplan-bench-cli-")
    warm = {**os.environ, "WHEELPLAN_DAEMON": "1", "WHEELPLAN_DAEMON_DIR": folder, "WHEELPLAN_DAEMON_IDLE": "60"}
    here = {**os.environ, "WHEELPLAN_DAEMON": "0"}
    timed([WHEELPLAN, "demo"], warm)  # starts the warm process
    for _ in range(600):
        if any(f.endswith(".pid") for f in os.listdir(folder)):
            break
        time.sleep(0.1)
    imports = [timed([sys.executable, "-c", "import wheelplan.api.cli"], here)[0] for _ in range(args.runs)]
    print(f"`wheelplan solve` on examples/parking_lot.yaml, --time-limit 1, {args.runs} runs each, medians (s)")
    print(f"{'problem':12s} {'planner':12s} {'way':14s} {'wall':>7s} {'planning':>9s} {'rest':>7s}")
    for name, robot in PROBLEMS.items():
        for planner in ("lattice", "RRTConnect"):
            cmd = [WHEELPLAN, "solve", LOT, *robot, "--planner", planner, "--time-limit", "1"]
            for way, env in (("own process", here), ("warm process", warm)):
                timed(cmd, env)  # caches (primitives, kernels) warm
                walls, plans = [], []
                for _ in range(args.runs):
                    wall, out = timed(cmd, env)
                    walls.append(wall)
                    plans.append(float(re.search(r"planned in ([0-9.]+) s", out).group(1)))
                w, p = statistics.median(walls), statistics.median(plans)
                print(f"{name:12s} {planner:12s} {way:14s} {w:7.3f} {p:9.3f} {w - p:7.3f}", flush=True)
    print(f"importing wheelplan.api.cli alone: {statistics.median(imports):.3f} s")
    for f in os.listdir(folder):
        if f.endswith(".pid"):
            with open(os.path.join(folder, f)) as fh:
                os.kill(int(fh.read()), 15)


if __name__ == "__main__":
    main()
