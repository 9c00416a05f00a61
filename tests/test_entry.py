"""The `wheelplan` command through the user's warm command process (api/entry.py, api/cli_daemon.py).

Each test has a socket folder of its own, so each starts its own warm process, and stops it at its end.
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from test_cli import LOT, _command

#: a plan that finishes well within its limit (nothing cut short by the clock: the same path every time)
DD = ["--robot", "diff-drive", "--footprint", "circle:0.25", "--start", "2,8,0", "--goal", "21,6.5,0", "--time-limit", "20"]


@pytest.fixture
def daemon_env(tmp_path):
    folder = tmp_path / "sock"
    env = {**os.environ, "WHEELPLAN_DAEMON": "1", "WHEELPLAN_DAEMON_DIR": str(folder), "WHEELPLAN_DAEMON_IDLE": "60"}
    yield env
    for pidfile in folder.glob("*.pid") if folder.exists() else []:
        try:
            os.kill(int(pidfile.read_text()), signal.SIGTERM)
        except (OSError, ValueError):
            pass


def run(env, *args, cwd=None, timeout=120):
    return subprocess.run(_command() + list(args), capture_output=True, text=True, timeout=timeout, env=env, cwd=cwd)


def wait_warm(env, other_than=None, polls=600):
    """The warm process's pid once it listens (polled on a budget of polls, not a clock)."""
    folder = env["WHEELPLAN_DAEMON_DIR"]
    for _ in range(polls):
        for f in os.listdir(folder) if os.path.isdir(folder) else []:
            if f.endswith(".pid"):
                try:
                    with open(os.path.join(folder, f)) as fh:
                        pid = int(fh.read())
                except (OSError, ValueError):
                    continue
                if pid != other_than:
                    return pid
        time.sleep(0.1)
    raise AssertionError("no warm process came up")


def test_commands_through_the_warm_process_are_the_commands_run_here(daemon_env, tmp_path):
    # the first command runs in its own process and starts the warm one for the next
    first = run(daemon_env, "demo")
    assert first.returncode == 0 and "FRB: cost 4.7491" in first.stdout
    pid = wait_warm(daemon_env)
    here = {**daemon_env, "WHEELPLAN_DAEMON": "0"}
    # a plan written relative to the caller's folder, the same bytes either way
    for env, name in ((daemon_env, "warm"), (here, "here")):
        (tmp_path / name).mkdir()
        r = run(env, "solve", LOT, *DD, "--planner", "lattice", "--out", "plan.json", cwd=tmp_path / name)
        assert r.returncode == 0, r.stderr
        assert r.stdout.startswith("exact: cost")
    warm, own = (json.loads((tmp_path / n / "plan.json").read_text()) for n in ("warm", "here"))
    assert warm["poses"] == own["poses"] and warm["cost"] == own["cost"]
    # an OMPL plan (the warm process's planning workers) with its seed: the same path as a process of its own
    args = ["solve", LOT, *DD, "--planner", "rrtconnect", "--seed", "4", "--out"]
    assert run(daemon_env, *args, str(tmp_path / "w.json")).returncode == 0
    assert run(here, *args, str(tmp_path / "h.json")).returncode == 0
    assert json.loads((tmp_path / "w.json").read_text())["poses"] == json.loads((tmp_path / "h.json").read_text())["poses"]
    # errors: one line on stderr and exit 2, as here; the environment is the caller's
    for env in (daemon_env, here):
        r = run(env, "solve", LOT, *DD, "--time-limit", "0")
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "time" in r.stderr
        r = run({**env, "COLUMNS": "200"}, "solve", "--help")
        assert r.returncode == 0 and "--time-limit" in r.stdout
    # and all of it in the one warm process, still there
    assert wait_warm(daemon_env) == pid
    os.kill(pid, 0)


def _interruptible() -> None:
    """In a command's process before it starts: SIGINT as a terminal's Ctrl-C gives it (the suite run from a
    background job has it ignored, and a command honours that, as one run in its own process does)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_a_command_started_with_sigint_ignored_ignores_it_and_its_warm_process_does_not(daemon_env):
    # the warm process started by a command of a shell's background job (SIGINT ignored) gives the next
    # commands' processes SIGINT as their own process would have it
    r = subprocess.run(_command() + ["demo"], capture_output=True, text=True, timeout=120, env=daemon_env,
                       preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    assert r.returncode == 0 and "FRB" in r.stdout
    _interrupt_a_plan(daemon_env, wait_warm(daemon_env))


def _interrupt_a_plan(env, pid: int) -> None:
    """A 60 s plan through the warm process ``pid``, interrupted as soon as the command's process exists (its
    caller may not know its pid yet, and passes the interrupt on once it does): it ends with 130."""
    proc, _ = _long_plan(env, pid, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=_interruptible)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)  # not the 60 s of the plan
    assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err


def _stat(pid: int) -> list[str] | None:
    """The fields of /proc/PID/stat after the process's name (state, parent's pid, ...); None once it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None


def _long_plan(env, pid: int, **popen):
    """(the process of a 60 s plan sent to the warm process ``pid``, the fork that runs it), once the fork exists."""
    before = _children(pid)
    proc = subprocess.Popen(_command() + ["solve", LOT, *DD, "--planner", "bitstar", "--time-limit", "60"], env=env,
                            **popen)
    return proc, _command_fork(pid, before)


def _children(pid: int) -> set[int]:
    """The pids of ``pid``'s children (the warm process's: a command's fork, its planning zygote)."""
    return {int(e) for e in os.listdir("/proc") if e.isdigit() and (_stat(int(e)) or [None, None])[1] == str(pid)}


def _command_fork(pid: int, before: set[int], polls: int = 600) -> int:
    """The fork the warm process ``pid`` made for a command: a child it did not have ``before`` (polled on a budget)."""
    for _ in range(polls):
        new = _children(pid) - before
        if new:
            return new.pop()
        time.sleep(0.05)
    raise AssertionError("the warm process made no fork for the command")


def _gone(pid: int, polls: int) -> bool:
    for _ in range(polls):
        fields = _stat(pid)
        if fields is None or fields[0] == "Z":  # ended (a zombie: not yet reaped)
            return True
        time.sleep(0.1)
    return False


def test_an_interrupt_reaches_the_command_and_a_stale_socket_is_replaced(daemon_env, tmp_path):
    run(daemon_env, "demo")
    pid = wait_warm(daemon_env)
    _interrupt_a_plan(daemon_env, pid)
    # a warm process killed without cleaning up leaves its socket: the next command runs here and starts another
    os.kill(pid, signal.SIGKILL)
    r = run(daemon_env, "demo")
    assert r.returncode == 0 and "FRB" in r.stdout
    assert wait_warm(daemon_env, other_than=pid) != pid


def test_a_command_ends_with_its_caller_killed(daemon_env):
    # SIGKILL cannot be forwarded: the command's process sees its caller's connection end, and stops, not at the
    # 60 s of its plan
    run(daemon_env, "demo")
    pid = wait_warm(daemon_env)
    proc, fork = _long_plan(daemon_env, pid, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(0.5)  # planning, or about to
    proc.kill()
    proc.wait(timeout=30)
    assert _gone(fork, polls=300)
    # and the warm process goes on taking commands
    r = run(daemon_env, "demo")
    assert r.returncode == 0 and "FRB" in r.stdout
    assert wait_warm(daemon_env) == pid


def test_the_socket_folder_must_be_this_user_s_alone(tmp_path):
    folder = tmp_path / "open"
    folder.mkdir(mode=0o755)
    os.chmod(folder, 0o755)
    env = {**os.environ, "WHEELPLAN_DAEMON": "1", "WHEELPLAN_DAEMON_DIR": str(folder)}
    r = run(env, "demo")  # runs here, and starts nothing in a folder others can write to or read
    assert r.returncode == 0 and "FRB" in r.stdout
    assert os.listdir(folder) == []


def test_a_changed_source_is_another_warm_process(tmp_path, monkeypatch):
    from wheelplan.api import entry

    monkeypatch.setenv("WHEELPLAN_DAEMON_DIR", str(tmp_path / "s"))
    before = entry.socket_path()
    assert entry.socket_path() == before
    src = os.path.join(entry.PACKAGE, "api", "entry.py")
    st = os.stat(src)
    try:
        os.utime(src, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
        assert entry.socket_path() != before
    finally:
        os.utime(src, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert entry.socket_path() == before
    assert oct(os.stat(tmp_path / "s").st_mode & 0o777) == "0o700"


def test_a_warm_process_that_dies_on_taking_the_command_leaves_it_to_run_here(daemon_env, tmp_path):
    # a warm process killed just as a command connects: the command runs in its own process, no traceback
    import socket
    import threading

    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(_socket_of(daemon_env))
    listener.listen(1)

    def die_on_accept():
        conn, _ = listener.accept()
        conn.recv(1, socket.MSG_PEEK)  # the command has been sent: closing on it unread resets the connection
        conn.close()
        listener.close()

    t = threading.Thread(target=die_on_accept, daemon=True)
    t.start()
    r = run(daemon_env, "demo")
    t.join(timeout=30)
    assert r.returncode == 0 and "FRB: cost 4.7491" in r.stdout and "Traceback" not in r.stderr, r.stderr


def test_a_command_run_here_after_its_warm_process_died_is_interrupted_as_here(daemon_env):
    # the caller's forwarding of signals is undone when the command runs in its own process after all
    import socket
    import threading

    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(_socket_of(daemon_env))
    listener.listen(1)
    died = threading.Event()

    def die_on_accept():
        conn, _ = listener.accept()
        conn.recv(1, socket.MSG_PEEK)
        conn.close()
        listener.close()
        died.set()

    threading.Thread(target=die_on_accept, daemon=True).start()
    proc = subprocess.Popen(_command() + ["solve", LOT, *DD, "--planner", "bitstar", "--time-limit", "60"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=daemon_env,
                            preexec_fn=_interruptible)
    try:
        assert died.wait(60)
        time.sleep(3.0)  # planning here by now (an interrupt before that is the command's too)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)  # not the 60 s of the plan
        assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err, err
    finally:
        proc.kill()


def _socket_of(env) -> str:
    """The warm process's socket path for ``env``'s socket folder, as the command computes it."""
    from wheelplan.api import entry

    old = os.environ.get("WHEELPLAN_DAEMON_DIR")
    os.environ["WHEELPLAN_DAEMON_DIR"] = env["WHEELPLAN_DAEMON_DIR"]
    try:
        return entry.socket_path()
    finally:
        if old is None:
            os.environ.pop("WHEELPLAN_DAEMON_DIR")
        else:
            os.environ["WHEELPLAN_DAEMON_DIR"] = old


def test_an_interrupt_before_the_warm_process_answers_is_forwarded_once_it_does(daemon_env):
    # a slow warm process (a loaded machine): the caller is interrupted after sending the command and before it
    # learns the command's pid; it forwards the interrupt when it does, and exits with the command's status
    import socket
    import struct
    import threading

    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(_socket_of(daemon_env))
    listener.listen(1)
    connected, signalled = threading.Event(), threading.Event()
    # stands for the command's process (SIGINT ends it, whatever the tests' process was started with)
    command = subprocess.Popen([sys.executable, "-c", "import signal, time; signal.signal(signal.SIGINT, "
                                "signal.SIG_DFL); time.sleep(60)"])

    def slow_warm_process():
        conn, _ = listener.accept()
        with conn:
            connected.set()
            conn.recv(1 << 16)
            signalled.wait(30)
            conn.sendall(struct.pack("<Q", command.pid))
            command.wait(timeout=30)
            conn.sendall(struct.pack("<i", 130 if command.returncode == -signal.SIGINT else 1))
        listener.close()

    t = threading.Thread(target=slow_warm_process, daemon=True)
    t.start()
    proc = subprocess.Popen(_command() + ["demo"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=daemon_env, preexec_fn=_interruptible)
    try:
        assert connected.wait(60)
        time.sleep(0.2)  # the command sent
        proc.send_signal(signal.SIGINT)
        signalled.set()
        out, err = proc.communicate(timeout=30)
        assert command.wait(timeout=30) == -signal.SIGINT
        assert proc.returncode == 130 and "Traceback" not in err, err
    finally:
        command.kill()
        proc.kill()


PEER = """
import json, socket, struct, sys
s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
s.connect(sys.argv[1])
job = json.dumps({"argv": ["demo"], "cwd": "/", "env": {}}).encode()
try:
    socket.send_fds(s, [struct.pack("<Q", len(job))], [0, 1, 2])
    s.sendall(job)
    print("answered" if s.recv(8) else "refused")
except OSError:
    print("refused")
"""


@pytest.mark.skipif(os.geteuid() != 0 or not os.path.exists("/usr/bin/python3"),
                    reason="needs root (to connect as another user) and Debian's /usr/bin/python3")
def test_the_warm_process_takes_no_command_from_another_user():
    """Its folder is 0700; opened to others here, for this test alone, the peer's uid check must hold by itself:
    a command sent as nobody is not run (no fork, no answer)."""
    import shutil
    import tempfile

    base = tempfile.mkdtemp(prefix="wheelplan-peer-", dir="/tmp")  # a folder nobody can reach, unlike pytest's
    os.chmod(base, 0o755)
    folder = os.path.join(base, "sock")
    env = {**os.environ, "WHEELPLAN_DAEMON": "1", "WHEELPLAN_DAEMON_DIR": folder, "WHEELPLAN_DAEMON_IDLE": "60"}
    try:
        assert run(env, "demo").returncode == 0
        pid = wait_warm(env)
        (sock,) = [os.path.join(folder, f) for f in os.listdir(folder) if f.endswith(".sock")]
        os.chmod(folder, 0o711)
        os.chmod(sock, 0o777)
        before = _children(pid)
        r = subprocess.run(["/usr/bin/python3", "-c", PEER, sock], user=65534, group=65534, cwd="/",
                           capture_output=True, text=True, timeout=60)
        assert r.stdout.strip() == "refused", r.stdout + r.stderr
        assert _children(pid) - before == set()
        assert run(env, "demo").returncode == 0  # and its own user's commands still run
    finally:
        for f in os.listdir(folder) if os.path.isdir(folder) else []:
            if f.endswith(".pid"):
                try:
                    os.kill(int(open(os.path.join(folder, f)).read()), signal.SIGTERM)
                except (OSError, ValueError):
                    pass
        shutil.rmtree(base, ignore_errors=True)
