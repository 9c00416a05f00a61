"""The zygote: ``python -m planner.pool_server SOCKET`` warms up once, then forks a child per OMPL plan.

Start-up (imports, loading the compiled kernels) costs about 0.75 s of CPU; a
fork of a process that has done it costs a few milliseconds, so the zygote
does it once and every OMPL plan runs in a fresh fork of it (the others in
its warm workers, below).  A child plans once
and exits, so a crash takes only that child, and OMPL's seed always takes
effect (it does only before the RNG's first use, and the zygote never uses
it).  numba's threading layer is the fork-safe workqueue (planner.pool_client
sets NUMBA_THREADING_LAYER), so the children may run parallel kernels the
zygote ran while it warmed up.

Protocol: once warm, the zygote listens on the Unix socket SOCKET and writes
READY to stdout.  Per connection it reads one job (an 8-byte length and the
pickled (problem, fault)) and forks; the child writes its pid (8 bytes),
plans, writes the pickled Result and leaves with os._exit (which skips the
bindings' leak report at interpreter finalisation).  Before it forks, the
zygote makes sure it holds the job's collision world (its map and footprint:
the obstacles, the distance field, the footprint's cell masks) and what the
job's search keeps for them (wheelplan.planner.pipeline.preload: a lattice's primitives and
grids), so a child inherits them built: the zygote keeps the last WORLDS
worlds, and each plan counts in its planning time what was made for its job.  The zygote reaps its
children and writes the exit status of each that failed to SOCKET.<pid>.exit, so a client
whose child died can say how.  It exits when its stdin closes (its parent
went away).

Warm workers: a job of the planners in WARM_PLANNERS (which use no OMPL) is
handed, with its connection, to a warm worker instead: a fork of the zygote
that plans job after job (up to WORKER_JOBS), so such a plan pays no fork and
none of a fresh process's first touches (every page it writes copied, every
compiled kernel's first call); the protocol on the connection is the same, the
pid being the worker's, so a client that kills it on time-out or cancel ends
that worker and the zygote forks another when it needs one.  A new worker
inherits the zygote's collision worlds, its job's made first; it keeps those
and the ones it builds itself, and counts what it builds in that job's
planning time too.  The zygote keeps at most MAX_WORKERS; a job that finds
them all busy gets a fork of its own.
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
    """(the (problem, fault) the client sent, its pickle), or None if it sent none."""
    try:
        conn.settimeout(JOB_TIMEOUT)
        n = struct.unpack("<Q", _recv_exact(conn, 8))[0]
        raw = _recv_exact(conn, n)
        job = pickle.loads(raw)
        conn.settimeout(None)
        return job, raw
    except Exception:  # a client that went away or sent no job: nothing to plan
        return None


def world_for(problem):
    """(the collision world of the problem's map and footprint, with what its search keeps for them
    (wheelplan.planner.pipeline.preload); seconds spent making them now); (None, 0) when the world cannot be built here
    (the child then builds it, and reports what is wrong)."""
    from wheelplan.maps.collision import CollisionWorld, world_key
    from wheelplan.planner.pipeline import outside_map, preload

    t0 = time.perf_counter()
    if outside_map(problem) is not None:
        return None, 0.0  # the plan ends at its first check, with no world
    try:
        key = world_key(problem.map, problem.robot.footprint)
        if key in _worlds:
            _worlds.move_to_end(key)
            world = _worlds[key]
        else:
            world = CollisionWorld(problem.map, problem.robot.footprint)
            _worlds[key] = world
            while len(_worlds) > WORLDS:
                _worlds.popitem(last=False)
    except Exception:
        return None, 0.0
    try:
        preload(problem, world)
    except Exception:  # the child meets it again, and reports it
        pass
    return world, time.perf_counter() - t0


def _serve(conn: socket.socket, problem, fault, world, built: float) -> None:
    """One job on its connection: this process's pid, then the plan's pickled Result."""
    from wheelplan.planner import pipeline
    from wheelplan.planner.outcome import Outcome
    from wheelplan.planner.problem import Result

    try:
        conn.sendall(struct.pack("<Q", os.getpid()))
    except OSError:
        return
    if fault == "segfault":
        os.kill(os.getpid(), signal.SIGSEGV)
    if fault == "hang":
        time.sleep(3600)
    try:
        result = pipeline.plan(problem, world, built)
    except Exception as e:  # a planner's failure is a result, not a crash
        result = Result(Outcome.FAILED, f"{type(e).__name__}: {e}", None, problem.planner)
    try:
        conn.sendall(pickle.dumps(result))
    except OSError:
        pass


def _child(conn: socket.socket, problem, fault, world, built: float) -> None:
    try:
        _serve(conn, problem, fault, world, built)
    finally:
        os._exit(0)


def _worker(ctl: socket.socket) -> None:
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
        with socket.socket(fileno=fds[0]) as conn:
            try:
                problem, fault = pickle.loads(raw)
            except Exception:
                problem = None
            if problem is not None:
                _serve(conn, problem, fault, *world_for(problem))
            # DONE before the client's connection closes: a client that sends its next job on seeing the
            # answer end finds this worker idle (the zygote reads its line before new connections)
            try:
                ctl.sendall(DONE)
            except OSError:
                break


def _fork_worker(listener: socket.socket, conn: socket.socket, workers: dict) -> dict | None:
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
            _worker(theirs)
        finally:
            os._exit(0)
    theirs.close()
    workers[pid] = w = {"ctl": ours, "idle": False}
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


def _hand_over(w: dict, conn: socket.socket, raw: bytes) -> bool:
    """Give worker ``w`` the job ``raw`` and its connection; False if it has gone."""
    try:
        socket.send_fds(w["ctl"], [struct.pack("<Q", len(raw))], [conn.fileno()])
        w["ctl"].sendall(raw)
    except OSError:
        return False
    w["idle"] = False
    return True


def _warm(problem, conn: socket.socket, raw: bytes, listener: socket.socket, workers: dict) -> bool:
    """Whether the job went to a warm worker (an idle one, else a new one if there may be more)."""
    if getattr(problem, "planner", None) not in WARM_PLANNERS:
        return False
    for w in workers.values():
        if w["idle"] and _hand_over(w, conn, raw):
            return True
    if len(workers) < MAX_WORKERS:
        world_for(problem)  # made here first, so that the new worker inherits it with the rest
        w = _fork_worker(listener, conn, workers)
        return w is not None and _hand_over(w, conn, raw)
    return False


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
        code = -os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status)
        if code == 0:
            continue
        try:
            with open(f"{path}.{pid}.exit", "w") as f:
                f.write(str(code))
        except OSError:
            pass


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
                if not _warm(job[0], conn, raw, listener, workers):
                    world, built = world_for(job[0])
                    if os.fork() == 0:
                        _close_inherited(listener, workers)
                        _child(conn, *job, world, built)
            conn.close()
    for w in workers.values():
        w["ctl"].close()  # a worker leaves when its line closes
    listener.close()
    os._exit(0)


if __name__ == "__main__":
    main()
