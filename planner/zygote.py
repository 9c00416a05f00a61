"""The zygote: ``python -m planner.zygote SOCKET`` warms up once, then forks one child per plan.

Start-up (imports, loading the compiled kernels) costs about 0.75 s of CPU; a
fork of a process that has done it costs a few milliseconds, so the zygote
does it once and every plan runs in a fresh fork of it.  A child plans once
and exits, so a crash takes only that child, and OMPL's seed always takes
effect (it does only before the RNG's first use, and the zygote never uses
it).  numba's threading layer is the fork-safe workqueue (planner.isolation
sets NUMBA_THREADING_LAYER), so the children may run parallel kernels the
zygote ran while it warmed up.

Protocol: once warm, the zygote listens on the Unix socket SOCKET and writes
READY to stdout.  Per connection it reads one job (an 8-byte length and the
pickled (problem, fault)) and forks; the child writes its pid (8 bytes),
plans, writes the pickled Result and leaves with os._exit (which skips the
bindings' leak report at interpreter finalisation).  Before it forks, the
zygote makes sure it holds the job's collision world (its map and footprint:
the obstacles, the distance field, the footprint's cell masks) and what the
job's search keeps for them (planner.run.preload: a lattice's primitives and
grids), so a child inherits them built: the zygote keeps the last WORLDS
worlds, and each plan counts in its planning time what was made for its job.  The zygote reaps its
children and writes the exit status of each that failed to SOCKET.<pid>.exit, so a client
whose child died can say how.  It exits when its stdin closes (its parent
went away).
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
#: seconds a client may take to send its job after connecting
JOB_TIMEOUT = 10.0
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
    """The (problem, fault) the client sent, or None if it sent none."""
    try:
        conn.settimeout(JOB_TIMEOUT)
        n = struct.unpack("<Q", _recv_exact(conn, 8))[0]
        job = pickle.loads(_recv_exact(conn, n))
        conn.settimeout(None)
        return job
    except Exception:  # a client that went away or sent no job: nothing to plan
        return None


def _world(problem):
    """(the collision world of the problem's map and footprint, with what its search keeps for them
    (planner.run.preload); seconds spent making them now); (None, 0) when the world cannot be built here
    (the child then builds it, and reports what is wrong)."""
    from maps.collision import CollisionWorld, world_key
    from planner.run import preload

    t0 = time.perf_counter()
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


def _child(conn: socket.socket, problem, fault, world, built: float) -> None:
    from planner import run
    from planner.problem import Result

    try:
        conn.sendall(struct.pack("<Q", os.getpid()))
    except OSError:
        os._exit(0)
    if fault == "segfault":
        os.kill(os.getpid(), signal.SIGSEGV)
    if fault == "hang":
        time.sleep(3600)
    try:
        result = run.plan(problem, world, built)
    except Exception as e:  # a planner's failure is a result, not a crash
        result = Result("failed", f"{type(e).__name__}: {e}", None, problem.planner)
    try:
        conn.sendall(pickle.dumps(result))
    except OSError:
        pass
    os._exit(0)


def _reap(path: str) -> None:
    while True:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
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
    from planner import ompl_backend  # noqa: F401  (OMPL loaded, its RNG untouched)
    from planner import run
    from planner.isolation import READY

    run.warm_up()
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
    while True:
        ready = select.select([listener, stdin], [], [], 0.2)[0]
        _reap(path)
        if stdin in ready and not os.read(stdin, 1 << 10):
            break  # the parent went away
        if listener in ready:
            conn, _ = listener.accept()
            job = _job(conn)
            if job is not None:
                world, built = _world(job[0])
                if os.fork() == 0:
                    listener.close()
                    _child(conn, *job, world, built)
            conn.close()
    listener.close()
    os._exit(0)


if __name__ == "__main__":
    main()
