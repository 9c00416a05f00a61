"""Run each plan in another process: OMPL holds the GIL and can crash; the caller must not.

Every OMPL plan runs in its own fork of a warm zygote (planner.pool_server: imports
done and compiled kernels loaded once), so a plan costs a fork, not a start-up;
such a child plans once and exits, so OMPL's seed always takes effect (it does
only before the RNG's first use).  The planners that use no OMPL (the lattice,
subdivision) run in the zygote's warm workers, which plan job after job.  The
time limit counts from when the job is sent (the map's hand-over to the
worker and its world's building count against it); one that crashes
gives Outcome.CRASHED naming the signal, one that overruns its time limit by
GRACE seconds is killed and gives Outcome.TIMEOUT.  The zygote is started on first
use (or by :func:`start`) and restarted if it dies.
"""

from __future__ import annotations

import atexit
import glob
import os
import pickle
import select
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time

from wheelplan.planner.collector import collector_held
from wheelplan.planner.outcome import Outcome
from wheelplan.planner.problem import Problem, Result, Stats

#: the byte the zygote writes when it is ready for jobs
READY = b"R"
#: what precedes a pid that replaces the one a client holds (an OMPL plan's own fork of a warm worker), and
#: what a plan's process writes once it holds the job's collision world; a Result's pickle starts with neither
NEW_PID = b"P"
BUILT = b"B"

#: seconds past the time limit before a plan is killed; before a plan still building its collision world (the
#: map's obstacles and distance field, the footprint's masks: no part of it polls a clock) is answered TIMEOUT,
#: its worker left to finish the building for the next plans until GRACE past the limit
GRACE = 2.0
SETUP_GRACE = 0.03
#: seconds the zygote may take to start (imports, and compiling kernels on a fresh clone's first run)
STARTUP = 300.0

#: the environment variable naming the socket of a zygote another process runs (the command line's warm
#: process gives its commands its own): used as it is, never started or stopped here
POOL_SOCKET_ENV = "WHEELPLAN_POOL_SOCKET"

_lock = threading.Lock()
_zygote: dict = {}


class Cancelled(Exception):
    """The caller cancelled the plan."""


def _sweep_stale_dirs() -> None:
    """Remove the socket folders of zygotes that are gone (a service killed with SIGKILL leaves its folder): a
    folder of ours whose socket refuses connections, or that has had no socket for longer than a start-up."""
    for d in glob.glob(os.path.join(tempfile.gettempdir(), "wheelplan-*")):
        try:
            info = os.stat(d)
            if info.st_uid != os.getuid():
                continue
            if not os.path.exists(os.path.join(d, "zygote.sock")):
                stale = time.time() - info.st_mtime > STARTUP  # else a zygote still starting
            else:
                with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
                    s.settimeout(0.5)
                    try:
                        s.connect(os.path.join(d, "zygote.sock"))
                        stale = False  # a live zygote (another service's)
                    except ConnectionRefusedError:
                        stale = True
        except OSError:  # gone meanwhile, unreadable, or a zygote too busy to answer: leave it
            continue
        if stale:
            shutil.rmtree(d, ignore_errors=True)


def _start_zygote() -> dict:
    _sweep_stale_dirs()
    env = dict(os.environ)
    env["NUMBA_THREADING_LAYER"] = "workqueue"  # fork-safe, unlike GNU OpenMP
    tmp = tempfile.mkdtemp(prefix="wheelplan-")
    path = os.path.join(tmp, "zygote.sock")
    proc = subprocess.Popen([sys.executable, "-m", "wheelplan.planner.pool_server", path], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    return {"proc": proc, "path": path, "dir": tmp, "ready": False, "owner": os.getpid()}


def _ready_zygote(cancel=None) -> dict:
    """The running zygote, started (and waited for) if need be; RuntimeError if it cannot start."""
    if os.environ.get(POOL_SOCKET_ENV):
        return {"path": os.environ[POOL_SOCKET_ENV], "ready": True}
    with _lock:
        z = _zygote.get("z")
        if z is None or z["owner"] != os.getpid() or z["proc"].poll() is not None:
            if z is not None:
                _stop(z)
            z = _zygote["z"] = _start_zygote()
        if not z["ready"]:
            out = z["proc"].stdout.fileno()
            deadline = time.perf_counter() + STARTUP
            while True:
                if cancel is not None and cancel.is_set():
                    raise Cancelled
                left = deadline - time.perf_counter()
                if left <= 0:
                    raise RuntimeError(f"the planning zygote did not start within {STARTUP:g} s")
                if select.select([out], [], [], min(left, 0.05))[0]:
                    b = os.read(out, 1)
                    if b != READY:
                        err = z["proc"].stderr.read().decode(errors="replace").strip().splitlines()[-1:]
                        _zygote.pop("z", None)
                        raise RuntimeError("the planning zygote failed to start" + (f": {err[0]}" if err else ""))
                    z["ready"] = True
                    break
        return z


def is_ready() -> bool:
    """Whether the zygote is up and warm (a plan now need not wait for start-up)."""
    if os.environ.get(POOL_SOCKET_ENV):
        return True
    z = _zygote.get("z")
    return bool(z and z["ready"] and z["proc"].poll() is None)


def start() -> None:
    """Start the zygote now (a service does, so that its first plan does not wait for it)."""
    _ready_zygote()


def zygote_socket() -> str:
    """The socket of this process's zygote, started if need be (for POOL_SOCKET_ENV of another process)."""
    return _ready_zygote()["path"]


def _stop(z: dict) -> None:
    if z["owner"] != os.getpid():
        return  # a fork's copy is its parent's zygote: not its to stop (nor its folder to remove)
    p = z["proc"]
    if p.poll() is None:
        try:
            p.stdin.close()  # the zygote leaves when its stdin closes
            p.wait(timeout=2)
        except (OSError, subprocess.TimeoutExpired):
            p.kill()
            p.wait()
    for f in (p.stdout, p.stderr):
        if f and not f.closed:
            f.close()
    shutil.rmtree(z["dir"], ignore_errors=True)


@atexit.register
def _stop_zygote():
    with _lock:
        z = _zygote.pop("z", None)
        if z is not None:
            _stop(z)


def _read(conn: socket.socket, n: int | None, deadline: float, cancel=None) -> bytes | None:
    """``n`` bytes (or all until EOF when n is None) from conn, or None if the deadline passes first."""
    chunks, got = [], 0
    while n is None or got < n:
        if cancel is not None and cancel.is_set():
            raise Cancelled
        left = deadline - time.perf_counter()
        if left <= 0:
            return None
        if not select.select([conn], [], [], min(left, 0.05))[0]:
            continue
        b = conn.recv(1 << 16 if n is None else n - got)
        if not b:
            break
        chunks.append(b)
        got += len(b)
    return b"".join(chunks)


def _exit_status(z: dict, pid: int) -> int | None:
    f = f"{z['path']}.{pid}.exit"
    for _ in range(40):  # the zygote reaps within its 0.2 s loop
        try:
            with open(f) as fh:
                code = int(fh.read().strip())
            os.unlink(f)
            return code
        except (OSError, ValueError):
            time.sleep(0.025)
    return None


def _kill(pid: int) -> None:
    try:
        os.kill(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def _finish_building(conn: socket.socket, pid: int, deadline: float) -> None:
    """A planning worker still building a collision world when its plan's limit came (the plan has been
    answered): left to finish and keep it until ``deadline``, killed if it has not by then.  Once it has, the
    connection closes, and the worker's plan, past its limit, ends at once."""
    try:
        if _read(conn, 1, deadline) != BUILT:
            _kill(pid)
    except OSError:
        pass
    finally:
        conn.close()


def solve(problem: Problem, keep_warm: bool = True, cancel: threading.Event | None = None,
          _fault: str | None = None) -> Result:
    """Plan in the zygote's fork or warm worker; always returns a Result, never raises for the planner's failure.

    keep_warm: leave the zygote running for the next call (False: stop it after this plan, for one-off use).
    cancel: when set, the plan is stopped and its outcome is Outcome.CANCELLED.
    stats.wall_time is the wall-clock time of this call, start-up and hand-over included.
    """
    with collector_held():  # the wait is the plan's time: no full collection of this process inside it
        return _solve(problem, keep_warm, cancel, _fault)


def _solve(problem: Problem, keep_warm: bool, cancel: threading.Event | None, _fault: str | None) -> Result:
    t0 = time.perf_counter()
    pid = None
    z = None
    try:
        z = _ready_zygote(cancel)
        # the plan's time counts from here (a zygote's start is the process's, not the plan's): the hand-over
        # of a large map to the worker is part of it; perf_counter is the system's monotonic clock, the
        # worker's too
        sent = time.perf_counter()
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as conn:
            conn.connect(z["path"])
            job = pickle.dumps((problem, _fault, sent))
            conn.sendall(struct.pack("<Q", len(job)) + job)
            head = _read(conn, 8, time.perf_counter() + 60.0, cancel)
            if not head or len(head) < 8:
                raise RuntimeError("the planning zygote did not take the job")
            pid = struct.unpack("<Q", head)[0]
            built = False
            deadline = sent + problem.time_limit + SETUP_GRACE
            data = _read(conn, 1, deadline, cancel)
            while data in (NEW_PID, BUILT):
                if data == BUILT:
                    built, deadline = True, sent + problem.time_limit + GRACE
                else:  # an OMPL plan's own fork of the warm worker that took the job
                    more = _read(conn, 8, deadline, cancel)
                    if more is None or len(more) < 8:
                        data = more if more is None else b""
                        break
                    pid = struct.unpack("<Q", more)[0]
                data = _read(conn, 1, deadline, cancel)
            if data:
                rest = _read(conn, None, deadline, cancel)
                data = None if rest is None else data + rest
            if data is None and not built:  # the answer now; the building goes on a while for the next plans
                threading.Thread(target=_finish_building, args=(conn.dup(), pid, sent + problem.time_limit + GRACE),
                                 daemon=True).start()
                why = (f"building the collision world of this map and footprint took longer than the "
                       f"{problem.time_limit:g} s limit: its planning worker goes on building it for up to {GRACE:g} s "
                       f"more and keeps it, so the next plans of this map and footprint find it built")
                result = Result(Outcome.TIMEOUT, why, None, problem.planner)
            elif data is None:
                _kill(pid)
                why = f"the planner overran its {problem.time_limit:g} s limit by {GRACE:g} s and was stopped"
                result = Result(Outcome.TIMEOUT, why, None, problem.planner)
            elif data:
                result = pickle.loads(data)
            else:
                code = _exit_status(z, pid)
                why = (f"signal {signal.Signals(-code).name}" if code is not None and code < 0 else
                       f"exit status {code}" if code is not None else "it died")
                result = Result(Outcome.CRASHED, f"the planning worker crashed ({why})", None, problem.planner)
    except Cancelled:
        if pid is not None:
            _kill(pid)
        result = Result(Outcome.CANCELLED, "cancelled by the caller", None, problem.planner)
    except KeyboardInterrupt:  # the plan ends with its caller
        if pid is not None:
            _kill(pid)
        raise
    except (RuntimeError, OSError) as e:
        result = Result(Outcome.FAILED, f"the planning worker could not run: {e}", None, problem.planner)
    if not keep_warm:
        _stop_zygote()
    if result.stats is None:
        result.stats = Stats()
    result.stats.wall_time = time.perf_counter() - t0
    return result
