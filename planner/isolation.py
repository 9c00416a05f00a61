"""Run each plan in a fresh worker process: OMPL holds the GIL and can crash; the caller must not.

A worker is ``python -m planner.worker``; one is kept spare and warm (its
imports done) so a plan does not wait for start-up.  Each worker plans once
and exits, so OMPL's seed always takes effect (it does only before the RNG's
first use).  A worker that crashes gives a 'failed' result naming the signal;
one that overruns its time limit by GRACE seconds is killed and gives 'timeout'.
"""

from __future__ import annotations

import atexit
import os
import pickle
import signal
import subprocess
import sys
import threading
import time

from planner.problem import Problem, Result, Stats

#: seconds past the time limit before a worker is killed
GRACE = 2.0
_lock = threading.Lock()
_spare: subprocess.Popen | None = None


def _start_worker() -> subprocess.Popen:
    env = dict(os.environ)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return subprocess.Popen([sys.executable, "-m", "planner.worker"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env)


def _take_worker(keep_warm: bool) -> subprocess.Popen:
    global _spare
    with _lock:
        w = _spare if _spare is not None and _spare.poll() is None else None
        _spare = _start_worker() if keep_warm else None
    return w if w is not None else _start_worker()


@atexit.register
def _drop_spare():
    global _spare
    if _spare is not None and _spare.poll() is None:
        _spare.kill()
        _spare.wait()
    _spare = None


def solve(problem: Problem, keep_warm: bool = True, _fault: str | None = None) -> Result:
    """Plan in a worker process; always returns a Result, never raises for the planner's failure.

    keep_warm: start the next spare worker now, for the next call (batch use).
    """
    t0 = time.perf_counter()
    worker = _take_worker(keep_warm)
    job = pickle.dumps((problem, _fault, t0))
    try:
        out, err = worker.communicate(job, timeout=max(0.1, problem.time_limit + GRACE - (time.perf_counter() - t0)))
    except subprocess.TimeoutExpired:
        worker.kill()
        worker.communicate()
        result = Result("timeout", f"the planner overran its {problem.time_limit:g} s limit by {GRACE:g} s "
                                   "and was stopped", None, problem.planner)
    else:
        code = worker.returncode
        if code == 0 and out:
            result = pickle.loads(out)
        else:
            why = f"signal {signal.Signals(-code).name}" if code is not None and code < 0 else f"exit status {code}"
            last = err.decode(errors="replace").strip().splitlines()[-1:] if err else []
            result = Result("failed", f"the planning worker crashed ({why})" + (f": {last[0]}" if last else ""),
                            None, problem.planner)
    if result.stats is None:
        result.stats = Stats()
    result.stats.planning_time = time.perf_counter() - t0
    return result
