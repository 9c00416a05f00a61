"""The planning worker: ``python -m planner.worker`` plans one job and exits.

Protocol on its pipes: once its imports are done and its compiled kernels
loaded, it writes one byte (READY) to stdout; then it reads one pickled job
(problem, fault) from stdin, writes one pickled Result to stdout, and leaves
with os._exit, which skips interpreter finalisation and so the bindings'
leak report.
"""

from __future__ import annotations

import os
import pickle
import signal
import sys
import time

from planner.isolation import READY


def main() -> None:
    from planner import ompl_backend  # noqa: F401  (OMPL loaded before the job arrives)
    from planner import run
    from planner.problem import Result

    run.warm_up()
    sys.stdout.buffer.write(READY)
    sys.stdout.buffer.flush()
    data = sys.stdin.buffer.read()
    if not data:  # the parent went away without a job
        os._exit(0)
    problem, fault = pickle.loads(data)
    if fault == "segfault":
        os.kill(os.getpid(), signal.SIGSEGV)
    if fault == "hang":
        time.sleep(3600)
    try:
        result = run.plan(problem)
    except Exception as e:  # a planner's failure is a result, not a crash
        result = Result("failed", f"{type(e).__name__}: {e}", None, problem.planner)
    sys.stdout.buffer.write(pickle.dumps(result))
    sys.stdout.buffer.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
