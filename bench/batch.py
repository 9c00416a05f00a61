"""wheelplan bench's executors against the same runs through planner.solve in one loop.

    .venv/bin/python bench/batch.py [--problems 10] [--seeds 10]

One experiment on the shipped parking lot: `--problems` random start/goal
pairs x a diff drive (0.25 m disc) x two planners (RRTConnect, and the lattice
planner with heuristic_weight 2) x `--seeds` seeds, 0.5 s limit: 200 runs by
default.  The reference runs the experiment's tasks one after another through
planner.solve (the planning workers, warm).  Then run_experiment on `local`
with 1 and 2 workers and on `dask-local` with 2 (its cluster's start-up
included), each into a fresh folder (the journal, OMPL's log and database and
the plots written).  Printed: wall time, runs per second, the overhead per run
against the reference ((wall - the reference's wall) / runs, for 1 worker) and
the 2-worker rate over the 1-worker rate.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time

from wheelplan.batch import load_experiment, run_experiment
from wheelplan.planner import solve

LOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "examples", "parking_lot.yaml")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--problems", type=int, default=10)
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()
    doc = {"name": "bench-batch", "time_limit": 0.5, "runs": args.seeds,
           "maps": [{"file": LOT, "problems": args.problems}],
           "robots": [{"name": "dd", "model": "diff-drive", "footprint": {"type": "circle", "radius": 0.25}}],
           "planners": ["rrtconnect", {"name": "lattice-w2", "planner": "lattice", "heuristic_weight": 2.0}]}
    exp = load_experiment(doc)
    tasks = exp.tasks()
    n = len(tasks)
    solve(exp.problem(tasks[0]))  # the planning workers started and warm before any timing
    t0 = time.perf_counter()
    planning = 0.0
    for t in tasks:
        planning += solve(exp.problem(t)).stats.planning_time
    ref = time.perf_counter() - t0
    print(f"{n} runs ({args.problems} problems x 2 planners x {args.seeds} seeds), 0.5 s limit; "
          f"planning time {planning:.1f} s in all")
    print(f"{'executor':28s} {'wall s':>8s} {'runs/s':>8s} {'overhead ms/run':>16s} {'rate / 1 worker':>16s}")
    print(f"{'planner.solve loop (ref.)':28s} {ref:8.2f} {n / ref:8.2f} {'':>16s} {'':>16s}")
    one = None
    for executor, workers in (("local", 1), ("local", 2), ("dask-local", 2)):
        out = tempfile.mkdtemp(prefix="wheelplan-bench-")
        try:
            t0 = time.perf_counter()
            frame = run_experiment(doc, out, executor, workers)
            wall = time.perf_counter() - t0
        finally:
            shutil.rmtree(out, ignore_errors=True)
        assert len(frame) == n
        rate = n / wall
        if one is None:
            one = rate
        overhead = f"{1000 * (wall - ref) / n:16.1f}" if workers == 1 else f"{'':>16s}"
        print(f"{executor + f', {workers} worker' + ('s' if workers > 1 else ''):28s} {wall:8.2f} {rate:8.2f} "
              f"{overhead} {rate / one:16.2f}")


if __name__ == "__main__":
    main()
