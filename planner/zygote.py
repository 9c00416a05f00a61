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
READY to stdout.  Per connection it forks; the child reads one job (an
8-byte length and the pickled (problem, fault)), writes its pid (8 bytes),
plans, writes the pickled Result and leaves with os._exit (which skips the
bindings' leak report at interpreter finalisation).  The zygote reaps its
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


def _recv_exact(conn: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        b = conn.recv(n - len(data))
        if not b:
            raise EOFError
        data += b
    return data


def _child(conn: socket.socket) -> None:
    from planner import run
    from planner.problem import Result

    try:
        n = struct.unpack("<Q", _recv_exact(conn, 8))[0]
        problem, fault = pickle.loads(_recv_exact(conn, n))
        conn.sendall(struct.pack("<Q", os.getpid()))
    except (EOFError, OSError):
        os._exit(0)
    if fault == "segfault":
        os.kill(os.getpid(), signal.SIGSEGV)
    if fault == "hang":
        time.sleep(3600)
    try:
        result = run.plan(problem)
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
            if os.fork() == 0:
                listener.close()
                _child(conn)
            conn.close()
    listener.close()
    os._exit(0)


if __name__ == "__main__":
    main()
