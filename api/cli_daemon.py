"""The user's warm command process: ``python -m wheelplan.api.cli_daemon SOCKET`` (started by api/entry.py).

It imports the command line, loads the compiled kernels and starts the
planning workers once, then runs each command it is sent in a fork of
itself: the fork takes the caller's standard streams (passed over the Unix
socket), working folder and environment, writes its pid, runs
``wheelplan.api.cli.main`` and writes the exit status (4 bytes).  A fork per
command keeps commands apart (nothing one does is seen by the next) and a
crash to that command.  Only this user can connect (the socket's folder is
0700, and each peer's uid is checked).  It leaves after IDLE seconds with no
command running (WHEELPLAN_DAEMON_IDLE), and when its socket is removed or
replaced.
"""

from __future__ import annotations

import gc
import json
import os
import select
import signal
import socket
import struct
import sys
import threading
import time

from wheelplan.api.entry import IDLE_ENV, interrupted, recv_exact

#: seconds without a command before the process leaves
IDLE = 900.0
#: bytes a command's description may have (its argv, folder and environment), and seconds to send it
MAX_JOB = 1 << 20
JOB_TIMEOUT = 5.0


def _warm() -> None:
    import wheelplan.api.cli  # noqa: F401
    import wheelplan.api.render  # noqa: F401  (matplotlib)
    from wheelplan.planner import pool_client
    from wheelplan.planner.warm_up import warm_up

    warm_up()
    pool_client.start()  # the planning workers of the commands' OMPL plans
    gc.collect()
    gc.freeze()  # the warm state out of the collector's way, so that a fork's collections copy none of it


def _job(conn: socket.socket):
    """(the command's description, its three descriptors), or None."""
    conn.settimeout(JOB_TIMEOUT)
    fds: list[int] = []
    try:
        creds = conn.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, struct.calcsize("3i"))
        if struct.unpack("3i", creds)[1] == os.getuid():
            head, fds, _, _ = socket.recv_fds(conn, 8, 3)
            n = struct.unpack("<Q", head)[0] if len(head) == 8 else MAX_JOB + 1
            raw = recv_exact(conn, n) if len(fds) == 3 and n <= MAX_JOB else None
            if raw is not None:
                job = json.loads(raw)
                conn.settimeout(None)
                return job, fds
    except (OSError, ValueError):
        pass
    for fd in fds:  # a command not taken: its descriptors are not kept
        os.close(fd)
    return None


def _run(conn: socket.socket, job: dict, fds: list[int], listener: socket.socket, zygote: str) -> None:
    """In the fork: become the caller's process as far as the command can tell, and run it."""
    try:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)  # a command ends on SIGTERM as it would in its own process
        # and on SIGINT as Python's own process does, whatever this process was started with (a warm process
        # started from a shell's background job inherits SIGINT ignored, and would pass that on to every command)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        listener.close()
        for target, fd in enumerate(fds):
            os.dup2(fd, target)
            os.close(fd)
        os.chdir(job["cwd"])
        os.environ.clear()
        os.environ.update(job["env"])
        from wheelplan.planner.pool_client import POOL_SOCKET_ENV

        os.environ[POOL_SOCKET_ENV] = zygote
        sys.stdin = open(0, closefd=False)
        sys.stdout = open(1, "w", buffering=1 if os.isatty(1) else -1, closefd=False)
        sys.stderr = open(2, "w", buffering=1, errors="backslashreplace", closefd=False)
        sys.argv = ["wheelplan", *job["argv"]]
        from wheelplan.api.cli import main

        try:
            conn.sendall(struct.pack("<Q", os.getpid()))
            threading.Thread(target=_end_with_caller, args=(conn,), daemon=True).start()
            code = main(job["argv"])
        except SystemExit as e:  # argparse's --help and usage errors
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
        except KeyboardInterrupt:  # the caller's Ctrl-C, passed on before the command's own handling began
            code = interrupted()
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # done: a caller leaving now interrupts nothing
        for f in (sys.stdout, sys.stderr):
            try:
                f.flush()
            except OSError:
                pass
        conn.sendall(struct.pack("<i", int(code)))
    finally:
        os._exit(0)  # not the warm process's exit handlers (they would stop its planning workers)


def _end_with_caller(conn: socket.socket) -> None:
    """In the fork, beside the command: the caller sends nothing after the command, so the connection's end is
    the caller's (killed, say, with SIGKILL); the command is then interrupted as if by Ctrl-C, not left running
    to its time limit with nobody to answer."""
    try:
        while conn.recv(1):
            pass
    except OSError:
        pass
    signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)  # its blocking call interrupted too


def main() -> None:
    path = sys.argv[1]
    idle = float(os.environ.get(IDLE_ENV, IDLE))
    _warm()
    tmp = f"{path}.{os.getpid()}"
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(tmp)
    listener.listen(16)
    try:
        os.link(tmp, path)  # the one warm process of this path: a second one started at once leaves
    except OSError:
        os.unlink(tmp)
        return
    finally:
        try:
            os.unlink(path + ".starting")
        except OSError:
            pass
    os.unlink(tmp)
    mine = os.stat(path).st_ino
    with open(path + ".pid", "w") as f:  # for whoever must stop it (the tests, at their end)
        f.write(str(os.getpid()))
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))  # leave tidily: the socket removed, the workers stopped
    try:
        _serve(listener, path, mine, idle)
    except SystemExit:
        pass
    listener.close()
    try:
        if os.stat(path).st_ino == mine:
            os.unlink(path)
            os.unlink(path + ".pid")
    except OSError:
        pass


def _serve(listener: socket.socket, path: str, mine: int, idle: float) -> None:
    """Commands until ``idle`` seconds pass with none running, or the socket at ``path`` is not ours."""
    from wheelplan.planner import pool_client

    running, last = set(), time.monotonic()
    while True:
        ready = select.select([listener], [], [], 1.0)[0]
        for pid in list(running):
            try:
                if os.waitpid(pid, os.WNOHANG)[0] == pid:
                    running.discard(pid)
            except ChildProcessError:
                running.discard(pid)
        if running:
            last = time.monotonic()
        try:
            if os.stat(path).st_ino != mine:
                break  # removed, or another process's now
        except OSError:
            break
        if not ready:
            if time.monotonic() - last > idle:
                break
            continue
        conn, _ = listener.accept()
        last = time.monotonic()
        with conn:
            got = _job(conn)
            if got is None:
                continue
            job, fds = got
            zygote = pool_client.zygote_socket()  # restarted if it died
            pid = os.fork()
            if pid == 0:
                _run(conn, job, fds, listener, zygote)
            running.add(pid)
            for fd in fds:
                os.close(fd)


if __name__ == "__main__":
    main()
