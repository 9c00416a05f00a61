"""The planning worker: ``python -m planner.worker`` reads one pickled job on stdin and writes one result.

A job is (problem, fault, start_time).  The worker imports the planner before
it reads, so a spare worker waiting for its job is already warm.  It leaves
with os._exit, which skips interpreter finalisation and so the bindings'
leak report.
"""

from __future__ import annotations

import os
import pickle
import signal
import sys
import time


def main() -> None:
    from planner import ompl_backend  # noqa: F401  (warm up before the job arrives)
    from planner.problem import Result

    data = sys.stdin.buffer.read()
    if not data:  # the parent went away without a job
        os._exit(0)
    problem, fault, start_time = pickle.loads(data)
    if fault == "segfault":
        os.kill(os.getpid(), signal.SIGSEGV)
    if fault == "hang":
        time.sleep(3600)
    try:
        result = ompl_backend.plan(problem, start_time=start_time)
    except Exception as e:  # a planner's failure is a result, not a crash
        result = Result("failed", f"{type(e).__name__}: {e}", None, problem.planner)
    sys.stdout.buffer.write(pickle.dumps(result))
    sys.stdout.buffer.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
