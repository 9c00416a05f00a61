import math
import os
import signal
import socket
import subprocess
import sys

import numpy as np
import pytest


def random_poses(rng: np.random.Generator, n: int, extent: float = 5.0) -> np.ndarray:
    """(n, 3) poses uniform in a square of half-side ``extent`` with headings in [-pi, pi)."""
    return np.column_stack([rng.uniform(-extent, extent, (n, 2)), rng.uniform(-math.pi, math.pi, n)])


def pose_error(a, b) -> float:
    """max(|dx|, |dy|, |wrapped dtheta|)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    dth = (a[..., 2] - b[..., 2] + math.pi) % (2 * math.pi) - math.pi
    return float(max(np.abs(a[..., :2] - b[..., :2]).max(), np.abs(dth).max()))


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)


def ompl_distances(space, q0, q1) -> np.ndarray:
    """OMPL's own space.distance for each pair of (N, 3) poses, called one at a time."""
    a, b = space.allocState(), space.allocState()
    out = np.empty(len(q0))
    for i, (p, q) in enumerate(zip(q0, q1)):
        a.setX(p[0]); a.setY(p[1]); a.setYaw(p[2])
        b.setX(q[0]); b.setY(q[1]); b.setYaw(q[2])
        out[i] = space.distance(a, b)
    return out


def free_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.fixture(scope="session")
def dask_cluster(tmp_path_factory):
    """A real Dask scheduler and two workers, each a process of its own on 127.0.0.1, with Dask's defaults."""
    tmp_path = tmp_path_factory.mktemp("dask")
    port = free_port()
    env = dict(os.environ)
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", str(port), "--no-dashboard"], env=env, cwd=tmp_path,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)]
    address = f"tcp://127.0.0.1:{port}"
    for _ in range(2):
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                       "--host", "127.0.0.1", "--no-dashboard"], env=env, cwd=tmp_path,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
    from distributed import Client

    with Client(address, timeout=60) as c:
        c.wait_for_workers(2, timeout=120)
    yield address
    for p in procs[::-1]:
        try:
            os.killpg(p.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
    for p in procs:
        try:
            p.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)


@pytest.fixture(scope="session", autouse=True)
def warm_command_process(tmp_path_factory):
    """The `wheelplan` commands of the tests go through a warm command process of the session's own (as a user's
    do through theirs: api/entry.py), stopped at the end; tests/test_entry.py starts its own."""
    folder = tmp_path_factory.mktemp("cli-daemon")
    os.chmod(folder, 0o700)
    saved = {k: os.environ.get(k) for k in ("WHEELPLAN_DAEMON_DIR", "WHEELPLAN_DAEMON_IDLE")}
    os.environ.update(WHEELPLAN_DAEMON_DIR=str(folder), WHEELPLAN_DAEMON_IDLE="120")
    yield
    for f in os.listdir(folder):
        if f.endswith(".pid"):
            try:
                with open(os.path.join(folder, f)) as fh:
                    os.kill(int(fh.read()), signal.SIGTERM)
            except (OSError, ValueError):
                pass
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v
