"""The ``wheelplan`` command: run through the user's warm command process when there is one, else here.

Importing the package and loading its compiled kernels costs a fresh process
about a second and a half before it does anything (numba alone about 0.7 s),
which dwarfs a small plan.  So a command other than ``serve`` and ``bench``
goes to a warm process of the user's own (``api/cli_daemon.py``), which
runs it in a fork of itself with this process's standard streams, working
folder and environment, and answers its exit status: the command's output,
errors and exit status are exactly what it gives here.  When there is no warm
process yet, the command runs here as before, and then one is started in the
background for the next commands; it leaves after IDLE_ENV seconds (default
900) without a command.  WHEELPLAN_DAEMON=0 runs every command here and
starts nothing.

This module imports nothing but the standard library, so that reaching the
warm process costs a few milliseconds.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import socket
import stat
import struct
import subprocess
import sys
import tempfile

#: commands that run here always: they run for long, and start processes of their own
LOCAL_COMMANDS = ("serve", "bench")
#: the environment's switches: 0 runs every command here; the folder of the warm process's socket; its idle time
ENABLE_ENV = "WHEELPLAN_DAEMON"
DIR_ENV = "WHEELPLAN_DAEMON_DIR"
IDLE_ENV = "WHEELPLAN_DAEMON_IDLE"
PACKAGE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SUBPACKAGES = ("steering", "maps", "planner", "execution", "batch", "api")


def socket_folder() -> str:
    """The folder of this user's warm process's socket (created, this user's alone: mode 0700)."""
    base = os.environ.get(DIR_ENV) or os.path.join(os.environ.get("XDG_RUNTIME_DIR") or tempfile.gettempdir(),
                                                   f"wheelplan-cli-{os.getuid()}")
    try:
        os.mkdir(base, 0o700)
    except FileExistsError:
        pass
    info = os.lstat(base)
    if not stat.S_ISDIR(info.st_mode) or info.st_uid != os.getuid() or stat.S_IMODE(info.st_mode) & 0o077:
        raise OSError(f"{base} is not a folder of this user's alone")
    return base


def socket_path() -> str:
    """The socket of the warm process of this interpreter and this package's sources as they are now: a changed
    source file is another process (the old one idles out)."""
    h = hashlib.blake2b(digest_size=12)
    h.update(f"{sys.prefix}\0{os.path.realpath(sys.executable)}\0{PACKAGE}".encode())
    for sub in SUBPACKAGES:
        for folder, dirs, files in os.walk(os.path.join(PACKAGE, sub)):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            for f in sorted(files):
                info = os.stat(os.path.join(folder, f))
                h.update(f"{folder}/{f}\0{info.st_mtime_ns}\0{info.st_size}\0".encode())
    return os.path.join(socket_folder(), f"cli-{h.hexdigest()}.sock")


def recv_exact(conn: socket.socket, n: int) -> bytes | None:
    """``n`` bytes from ``conn``, or None if it closes or is reset first (a process killed meanwhile)."""
    data = b""
    while len(data) < n:
        try:
            b = conn.recv(n - len(data))
        except InterruptedError:
            continue
        except OSError:
            return None
        if not b:
            return None
        data += b
    return data


def _through(path: str, argv: list[str]) -> int | None:
    """The command's exit status from the warm process at ``path``; None when there is none to answer."""
    conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        conn.connect(path)
    except OSError:
        conn.close()
        return None
    pid, pending = None, []

    def forward(signum, _frame):
        # a signal before the command's process is known waits for it: on a loaded machine the warm process
        # may take a while to answer, and the command must end with its caller's interrupt all the same
        if pid is None:
            pending.append(signum)
            return
        try:
            os.kill(pid, signum)
        except OSError:
            pass

    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    for s, handler in before.items():
        if handler is not signal.SIG_IGN:  # one this process ignores (nohup's) the command ignores too
            signal.signal(s, forward)

    def not_taken() -> int | None:
        # nothing ran there: the command runs here, with this process's own handling of the signals
        for s, handler in before.items():
            signal.signal(s, handler)
        return interrupted() if pending else None

    with conn:
        job = json.dumps({"argv": argv, "cwd": os.getcwd(), "env": dict(os.environ)}).encode()
        try:
            socket.send_fds(conn, [struct.pack("<Q", len(job))], [0, 1, 2])
            conn.sendall(job)
        except OSError:
            return not_taken()
        head = recv_exact(conn, 8)
        if head is None:  # it went away before it took the command
            return not_taken()
        pid = struct.unpack("<Q", head)[0]
        for signum in pending:
            forward(signum, None)
        code = recv_exact(conn, 4)
    if code is None:
        print("wheelplan: error: the command's process died before it finished", file=sys.stderr)
        return 1
    return struct.unpack("<i", code)[0]


def interrupted() -> int:
    """The exit status of a command its user interrupted, its line on stderr said."""
    print("wheelplan: interrupted", file=sys.stderr)
    return 130


#: seconds a warm process may take to start before another command starts one again
STARTUP = 120.0


def _start(path: str) -> None:
    """Start the warm process for ``path`` in the background (it leaves by itself when idle), unless one is
    starting already (its marker, PATH.starting, is younger than STARTUP)."""
    import time

    marker = path + ".starting"
    try:
        if time.time() - os.stat(marker).st_mtime < STARTUP:
            return
        os.unlink(marker)
    except OSError:
        pass
    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
    except OSError:
        return  # another command is starting it this instant
    env = {**os.environ, "NUMBA_THREADING_LAYER": "workqueue"}  # fork-safe, as the planning workers need
    try:
        subprocess.Popen([sys.executable, "-m", "wheelplan.api.cli_daemon", path], stdin=subprocess.DEVNULL,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True, env=env)
    except OSError:
        pass


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    path = None
    if os.environ.get(ENABLE_ENV, "1") != "0" and command is not None and command not in LOCAL_COMMANDS:
        try:
            path = socket_path()
        except OSError:
            path = None
        if path is not None:
            code = _through(path, argv)
            if code is not None:
                return code
            for stale in (path, path + ".pid"):  # a process killed without cleaning up leaves them
                try:
                    os.unlink(stale)
                except OSError:
                    pass
    from wheelplan.api.cli import main as cli_main

    try:
        return cli_main(argv)
    finally:
        if path is not None:  # after the command, not beside it: on a fresh clone both would compile the kernels
            _start(path)


if __name__ == "__main__":
    sys.exit(main())
