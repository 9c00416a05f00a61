"""The zygote: ``python -m planner.pool_server SOCKET`` warms up once, then hands each job to a warm worker.

Start-up (imports, loading the compiled kernels) costs about 0.75 s of CPU; a
fork of a process that has done it costs a few milliseconds, so the zygote
does it once, and forks its warm workers from it.  numba's threading layer is
the fork-safe workqueue (planner.pool_client sets NUMBA_THREADING_LAYER), so
the forks may run parallel kernels the zygote ran while it warmed up.

Protocol: once warm, the zygote listens on the Unix socket SOCKET and writes
READY to stdout.  Per connection it reads one job (an 8-byte length and the
pickled (problem, fault, sent): sent, the client's time.perf_counter() second its plan's time counts
from) and hands it, with its connection, to a warm
worker.  The process planning it writes its pid (8 bytes) first, and BUILT
once it holds the job's collision world; it may replace its pid later by
NEW_PID and another pid (8 bytes); then it writes the pickled Result, and
the connection closes.  A client kills the pid it holds on overrun (of the
limit by GRACE; one still building its world when the limit comes is
answered then and left to finish it until GRACE past the limit) or cancel.
A process that died without an answer has its exit status in
SOCKET.<pid>.exit, so that its client can say how.  The zygote
exits when its stdin closes (its parent went away).

The zygote does nothing slow between connections: it builds no collision
world and plans nothing, so one client's new map or footprint never holds up
another's plan.  A warm worker (a fork of the zygote, up to WORKER_JOBS jobs)
sends its pid before anything else, then builds the job's collision world if
it does not hold it (the obstacles, the distance field, the footprint's cell
masks, and what the job's search keeps for them,
wheelplan.planner.pipeline.preload), keeping the last WORLDS it used: the
building counts in that plan's planning time, and the client's clock and its
kill on overrun cover it.  It plans the planners in WARM_PLANNERS (which use
no OMPL) itself, job after job, so such a plan pays no fork and none of a
fresh process's first touches (every page it writes copied, every compiled
kernel's first call).  An OMPL plan gets a fork of the worker of its own,
which inherits the worker's worlds, sends its pid as NEW_PID, plans once and
exits: a crash takes only that fork, and OMPL's seed always takes effect (it
does only before the RNG's first use, and neither the zygote nor a worker
uses it).  A job goes to an idle worker that holds its world, else to any idle
one, else to a new one while there are fewer than MAX_WORKERS; a job that
finds them all busy gets a fork of the zygote of its own, which builds its
world itself.
"""

from __future__ import annotations

import gc
import os
import pickle
import select
import signal
import socket
import struct
import sys
import time
from collections import OrderedDict

from wheelplan.planner.pool_client import BUILT, NEW_PID

#: collision worlds the zygote keeps, most recently used last
WORLDS = 4
#: planners whose jobs go to a warm worker: they use no OMPL, whose seed takes effect only before its random
#: numbers are first used (so an OMPL plan needs a process of its own)
WARM_PLANNERS = ("lattice", "subdivision")
#: warm workers the zygote keeps at most, and the jobs a worker plans before it leaves (and another is forked)
MAX_WORKERS = max(2, os.cpu_count() or 2)
WORKER_JOBS = 2000
#: seconds a client may take to send its job after connecting
JOB_TIMEOUT = 10.0
#: what a warm worker writes to the zygote when it has finished a job
DONE = b"D"
_worlds: OrderedDict = OrderedDict()


def _recv_exact(conn: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        b = conn.recv(n - len(data))
        if not b:
            raise EOFError
        data += b
    return data


def _job(conn: socket.socket):
    """(the (problem, fault, sent) the client sent, its pickle), or None if it sent none (or something else)."""
    try:
        conn.settimeout(JOB_TIMEOUT)
        n = struct.unpack("<Q", _recv_exact(conn, 8))[0]
        raw = _recv_exact(conn, n)
        job = pickle.loads(raw)
        conn.settimeout(None)
        if not (isinstance(job, tuple) and len(job) == 3 and isinstance(job[2], float)):
            return None
        return job, raw
    except Exception:  # a client that went away or sent no job: nothing to plan
        return None


def world_for(problem):
    """(the collision world of the problem's map and footprint, with what its search keeps for them
    (wheelplan.planner.pipeline.preload); seconds spent making them now, 0 when this process held them); (None, 0)
    when the world cannot be built here (the plan then builds it, and reports what is wrong)."""
    from wheelplan.maps.collision import CollisionWorld, world_key
    from wheelplan.planner.pipeline import outside_map, preload

    t0 = time.perf_counter()
    if outside_map(problem) is not None:
        return None, 0.0  # the plan ends at its first check, with no world
    try:
        key = world_key(problem.map, problem.robot.footprint)
        held = key in _worlds
        if held:
            _worlds.move_to_end(key)
            world = _worlds[key]
        else:
            world = CollisionWorld(problem.map, problem.robot.footprint)
            _worlds[key] = world
            while len(_worlds) > WORLDS:
                _worlds.popitem(last=False)
    except Exception:
        return None, 0.0
    made = 0.0 if held else time.perf_counter() - t0
    t1 = time.perf_counter()
    try:
        if preload(problem, world):
            made += time.perf_counter() - t1
    except Exception:  # the plan meets it again, and reports it
        pass
    return world, made


def _plan(conn: socket.socket, problem, fault, sent: float, world, built: float) -> None:
    """The plan of one job, its pickled Result written to its connection; its time counts from ``sent``."""
    from wheelplan.planner import pipeline
    from wheelplan.planner.outcome import Outcome
    from wheelplan.planner.problem import Result

    if fault == "segfault":
        os.kill(os.getpid(), signal.SIGSEGV)
    if fault == "hang":
        time.sleep(3600)
    try:
        result = pipeline.plan(problem, world, built, started=sent)
    except Exception as e:  # a planner's failure is a result, not a crash
        result = Result(Outcome.FAILED, f"{type(e).__name__}: {e}", None, problem.planner)
    try:
        conn.sendall(pickle.dumps(result))
    except OSError:
        pass


def _send_pid(conn: socket.socket, prefix: bytes = b"") -> bool:
    try:
        conn.sendall(prefix + struct.pack("<Q", os.getpid()))
        return True
    except OSError:
        return False


def _job_world(conn: socket.socket, problem, fault):
    """world_for the job, then BUILT to its client (which answers a building that overruns the limit, and
    kills it GRACE past the limit); the faults "hang-world" and "slow-world" (tests only) are a building that
    never ends and one that takes a second longer (when it builds: a world it holds is not slow)."""
    if fault == "hang-world":
        time.sleep(3600)
    if fault == "slow-world" and _key(problem) not in _worlds:
        time.sleep(1.0)
    got = world_for(problem)
    try:
        conn.sendall(BUILT)
    except OSError:
        pass
    return got


def _child(conn: socket.socket, problem, fault, sent: float) -> None:
    """A fork of the zygote's own for one job (every warm worker busy): it builds the job's world itself."""
    try:
        if _send_pid(conn):
            _plan(conn, problem, fault, sent, *_job_world(conn, problem, fault))
    finally:
        os._exit(0)


def _worker_job(conn: socket.socket, ctl: socket.socket, path: str, problem, fault, sent: float) -> None:
    """One job in a warm worker.  Its pid goes first, so the client's clock (and its kill on overrun) covers
    the building of a world the worker does not hold yet; then a plan of WARM_PLANNERS here, or an OMPL
    plan in a fork of this worker that inherits its worlds and replaces its pid at the client.  DONE goes
    to the zygote before the client's connection closes: a client that sends its next job on seeing the
    answer end finds this worker idle (the zygote reads its line before new connections)."""
    if not _send_pid(conn):
        ctl.sendall(DONE)
        return
    world, built = _job_world(conn, problem, fault)
    if getattr(problem, "planner", None) in WARM_PLANNERS:
        _plan(conn, problem, fault, sent, world, built)
        ctl.sendall(DONE)
        return
    try:
        pid = os.fork()
    except OSError:
        pid = None
    if pid == 0:
        try:
            _die_with_parent()
            if _send_pid(conn, NEW_PID):
                _plan(conn, problem, fault, sent, world, built)
            ctl.sendall(DONE)  # the worker is free again once this fork's answer is written
        finally:
            os._exit(0)
    conn.close()  # the fork's copy alone: the client sees the answer end when the fork does
    if pid is None:
        ctl.sendall(DONE)
        return
    _, status = os.waitpid(pid, 0)
    code = os.waitstatus_to_exitcode(status)  # -N for signal N
    if code != 0:  # killed (a crash, an overrun, a cancel) before its DONE
        _write_exit(path, pid, code)
        ctl.sendall(DONE)


def _worker(ctl: socket.socket, path: str) -> None:
    """A warm worker's loop: jobs from the zygote on ``ctl`` (8 bytes of length with the client's
    connection attached, then the pickled job), DONE back after each; it leaves when the zygote goes away or
    after WORKER_JOBS jobs."""
    for _ in range(WORKER_JOBS):
        try:
            head, fds, _, _ = socket.recv_fds(ctl, 8, 1)
            if not head:
                break
            head += _recv_exact(ctl, 8 - len(head))
            raw = _recv_exact(ctl, struct.unpack("<Q", head)[0])
        except (OSError, EOFError):
            break
        if not fds:
            continue
        conn = socket.socket(fileno=fds[0])
        try:
            try:
                problem, fault, sent = pickle.loads(raw)
            except Exception:
                ctl.sendall(DONE)
                continue
            _worker_job(conn, ctl, path, problem, fault, sent)
        except OSError:
            break
        finally:
            conn.close()


def _fork_worker(listener: socket.socket, conn: socket.socket, workers: dict, path: str) -> dict | None:
    """A new warm worker (None if it cannot be forked).  ``conn``, the client's connection, is handed to it
    like any job's, not inherited (an inherited copy would hold the connection open after the answer)."""
    ours, theirs = socket.socketpair()
    try:
        pid = os.fork()
    except OSError:
        ours.close()
        theirs.close()
        return None
    if pid == 0:
        try:
            _close_inherited(listener, workers, conn, ours)
            _worker(theirs, path)
        finally:
            os._exit(0)
    theirs.close()
    workers[pid] = w = {"ctl": ours, "idle": False, "worlds": OrderedDict()}
    return w


def _close_inherited(listener: socket.socket, workers: dict, *more: socket.socket) -> None:
    """In a fresh fork: close the zygote's listener, its ends of the workers' lines (held open here, a
    line would not close when the zygote leaves) and ``more``; and die with the zygote (a plan whose service and
    zygote were killed has nobody to answer: it must not run on to its limit)."""
    for f in (listener, *(w["ctl"] for w in workers.values()), *more):
        f.close()
    _die_with_parent()


def _die_with_parent() -> None:
    """Ask Linux to send this process SIGKILL when its parent (the zygote's main thread, which forks) ends."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
        if os.getppid() == 1:  # the zygote ended before the call: nobody to plan for
            os._exit(0)
    except (OSError, AttributeError):  # not Linux: the zygote's closing of the lines still ends idle workers
        pass


def _hand_over(w: dict, conn: socket.socket, raw: bytes, key: str | None) -> bool:
    """Give worker ``w`` the job ``raw`` and its connection; False if it has gone."""
    try:
        socket.send_fds(w["ctl"], [struct.pack("<Q", len(raw))], [conn.fileno()])
        w["ctl"].sendall(raw)
    except OSError:
        return False
    w["idle"] = False
    if key is not None:  # what the worker will hold after this job, as world_for keeps them
        w["worlds"][key] = True
        w["worlds"].move_to_end(key)
        while len(w["worlds"]) > WORLDS:
            w["worlds"].popitem(last=False)
    return True


def _key(problem) -> str | None:
    from wheelplan.maps.collision import world_key

    try:
        return world_key(problem.map, problem.robot.footprint)
    except Exception:  # the worker meets it again, and reports it
        return None


def _to_worker(problem, conn: socket.socket, raw: bytes, listener: socket.socket, workers: dict, path: str) -> bool:
    """Whether the job went to a warm worker: an idle one that holds its world, else any idle one, else a
    new one if there may be more."""
    key = _key(problem)
    idle = sorted((w for w in workers.values() if w["idle"]), key=lambda w: key not in w["worlds"])
    for w in idle:
        if _hand_over(w, conn, raw, key):
            return True
    if len(workers) < MAX_WORKERS:
        w = _fork_worker(listener, conn, workers, path)
        return w is not None and _hand_over(w, conn, raw, key)
    return False


def _write_exit(path: str, pid: int, code: int) -> None:
    """The exit status of a plan's process that failed, for its client (pool_client reads SOCKET.<pid>.exit)."""
    try:
        with open(f"{path}.{pid}.exit", "w") as f:
            f.write(str(code))
    except OSError:
        pass


def _reap(path: str, workers: dict) -> None:
    while True:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        w = workers.pop(pid, None)
        if w is not None:
            w["ctl"].close()
        code = os.waitstatus_to_exitcode(status)  # -N for signal N
        if code != 0:
            _write_exit(path, pid, code)


def main() -> None:
    path = sys.argv[1]
    from wheelplan.planner import ompl_backend  # noqa: F401  (OMPL loaded, its RNG untouched)
    from wheelplan.planner.pool_client import READY
    from wheelplan.planner.warm_up import warm_up

    warm_up()
    # the warm state moves to the collector's permanent generation, so a child's collections do not write
    # to (and so copy) every page the zygote holds
    gc.collect()
    gc.freeze()
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(path)
    listener.listen(64)
    sys.stdout.buffer.write(READY)
    sys.stdout.buffer.flush()
    stdin = sys.stdin.fileno()
    workers: dict = {}  # pid -> {"ctl": the zygote's end of its line, "idle"}
    while True:
        lines = {w["ctl"]: w for w in workers.values()}
        ready = select.select([listener, stdin, *lines], [], [], 0.2)[0]
        for ctl in ready:
            if ctl in lines:
                try:
                    lines[ctl]["idle"] = ctl.recv(64).endswith(DONE)
                except OSError:
                    lines[ctl]["idle"] = False
        _reap(path, workers)
        if stdin in ready and not os.read(stdin, 1 << 10):
            break  # the parent went away
        if listener in ready:
            conn, _ = listener.accept()
            got = _job(conn)
            if got is not None:
                job, raw = got
                if not _to_worker(job[0], conn, raw, listener, workers, path):
                    if os.fork() == 0:
                        _close_inherited(listener, workers)
                        _child(conn, *job)
            conn.close()
    for w in workers.values():
        w["ctl"].close()  # a worker leaves when its line closes
    listener.close()
    os._exit(0)


if __name__ == "__main__":
    main()
