"""Run each plan in a fresh worker process: OMPL holds the GIL and can crash; the caller must not.

A worker is ``python -m planner.worker``; spares are kept warm (imports done,
compiled kernels loaded; one by default, set_spares(n)) so a plan need not
wait for start-up.  Each
worker plans once and exits, so OMPL's seed always takes effect (it does only
before the RNG's first use).  The time limit counts from when the worker
starts planning; a worker that crashes gives a 'failed' result naming the
signal, one that overruns its time limit by GRACE seconds is killed and gives
'timeout'.
"""

from __future__ import annotations

import atexit
import os
import pickle
import select
import signal
import subprocess
import sys
import threading
import time

from planner.problem import Problem, Result, Stats

#: the byte a worker writes when it is ready for its job
READY = b"R"

#: seconds past the time limit before a worker is killed
GRACE = 2.0
#: seconds a worker may take to start (imports, and compiling kernels on a fresh clone's first run)
STARTUP = 300.0
_lock = threading.Lock()
_spares: list[subprocess.Popen] = []
_want = 1  # spare workers to keep warm


def set_spares(n: int) -> None:
    """Keep ``n`` spare workers warm (a service planning n at once wants n; a script one)."""
    global _want
    _want = max(0, int(n))


def _start_worker() -> subprocess.Popen:
    env = dict(os.environ)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return subprocess.Popen([sys.executable, "-m", "planner.worker"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env)


def _take_worker(keep_warm: bool) -> subprocess.Popen:
    with _lock:
        _spares[:] = [w for w in _spares if w.poll() is None]
        w = _spares.pop(0) if _spares else None
        while keep_warm and len(_spares) < _want:
            _spares.append(_start_worker())
    return w if w is not None else _start_worker()


@atexit.register
def _drop_spares():
    with _lock:
        for w in _spares:
            if w.poll() is None:
                w.kill()
                w.wait()
        _spares.clear()


class Cancelled(Exception):
    """The caller cancelled the plan."""


def _read(fd: int, deadline: float, until_eof: bool, limit: int = 1, cancel=None) -> bytes | None:
    """Bytes from fd until EOF (or ``limit`` bytes), or None if the deadline passes first."""
    chunks, n = [], 0
    while until_eof or n < limit:
        if cancel is not None and cancel.is_set():
            raise Cancelled
        left = deadline - time.perf_counter()
        if left <= 0:
            return None
        if not select.select([fd], [], [], min(left, 0.05))[0]:
            continue
        b = os.read(fd, 1 << 16 if until_eof else limit - n)
        if not b:
            break
        chunks.append(b)
        n += len(b)
    return b"".join(chunks)


def _crash(worker: subprocess.Popen, problem: Problem) -> Result:
    code = worker.wait()
    err = worker.stderr.read().decode(errors="replace").strip().splitlines()[-1:] if worker.stderr else []
    why = f"signal {signal.Signals(-code).name}" if code < 0 else f"exit status {code}"
    return Result("failed", f"the planning worker crashed ({why})" + (f": {err[0]}" if err else ""), None, problem.planner)


def solve(problem: Problem, keep_warm: bool = True, cancel: threading.Event | None = None,
          _fault: str | None = None) -> Result:
    """Plan in a worker process; always returns a Result, never raises for the planner's failure.

    keep_warm: start the next spare worker now, for the next call (batch use).
    cancel: when set, the worker is stopped and the result is 'failed' with reason 'cancelled'.
    stats.wall_time is the wall-clock time of this call, start-up and hand-over included.
    """
    t0 = time.perf_counter()
    worker = _take_worker(keep_warm)
    out = worker.stdout.fileno()
    try:
        ready = _read(out, time.perf_counter() + STARTUP, until_eof=False, cancel=cancel)
        if ready != READY:
            result = _crash(worker, problem) if ready is not None else Result(
                "failed", f"the planning worker did not start within {STARTUP:g} s", None, problem.planner)
        else:
            try:
                worker.stdin.write(pickle.dumps((problem, _fault)))
                worker.stdin.close()
            except BrokenPipeError:
                pass
            data = _read(out, time.perf_counter() + problem.time_limit + GRACE, until_eof=True, cancel=cancel)
            if data is None:
                result = Result("timeout", f"the planner overran its {problem.time_limit:g} s limit by {GRACE:g} s "
                                           "and was stopped", None, problem.planner)
            elif data:
                result = pickle.loads(data)
            else:
                result = _crash(worker, problem)
    except Cancelled:
        result = Result("failed", "cancelled", None, problem.planner)
    finally:
        if worker.poll() is None:
            worker.kill()
        worker.wait()
        for f in (worker.stdin, worker.stdout, worker.stderr):
            if f and not f.closed:
                f.close()
    if result.stats is None:
        result.stats = Stats()
    result.stats.wall_time = time.perf_counter() - t0
    return result
