"""The service under load on loopback: plans per second and latency at 1, 8 and 32 clients, next to in-process.

    .venv/bin/python bench/http_load.py [--requests 64] [--workers 2]

A real server on 127.0.0.1 (a free port): ``wheelplan serve --workers N`` in its
own process, as a user runs it; small problems on the example lot (a diff drive, 4 m across the lane,
where the direct motion is free, so a plan is mostly hand-over and checking).
The same problems through planner.solve in this process, one after another,
give the in-process time; 'overhead' is the HTTP p50 latency at one client
minus the in-process median.  Requests are bounded in count; traffic goes to
127.0.0.1 only.  'server CPU' is the serving process's own CPU per plan (the
plans themselves run in forked processes, counted apart).
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import httpx
import numpy as np

from wheelplan import maps  # noqa: E402
from wheelplan.maps.footprint import Footprint  # noqa: E402
from wheelplan.planner import Problem, Robot, solve  # noqa: E402

ROOT = os.path.join(os.path.dirname(__file__), "..")
LOT = os.path.join(ROOT, "examples", "parking_lot.yaml")


def start_server(db, workers):
    """``wheelplan serve`` in its own process, as a user runs it; its URL once its planning is warm."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    proc = subprocess.Popen([sys.executable, "-m", "wheelplan.api.cli", "serve", "--host", "127.0.0.1", "--port", str(port),
                             "--db", db, "--workers", str(workers), "--queue", "256"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    deadline = time.time() + 300
    while time.time() < deadline:
        try:
            if httpx.get(url + "/readyz", timeout=1).json().get("planning") == "ready":
                return proc, url
        except (httpx.HTTPError, ValueError):
            pass
        time.sleep(0.1)
    proc.kill()
    raise SystemExit("the server did not start")


def cpu_seconds(pid: int) -> float:
    """User + system CPU of a process and its children that have been waited for (Linux /proc)."""
    f = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    tick = os.sysconf("SC_CLK_TCK")
    return sum(int(v) for v in f[11:15]) / tick


def requests_for(n, mid):
    rng = np.random.default_rng(3)
    out = []
    for k in range(n):
        x = float(rng.uniform(2.0, 5.0))
        out.append({"map_id": mid, "robot": {"model": "diff-drive", "footprint": {"type": "circle", "radius": 0.3}},
                    "start": [x, 6.2, 0.0], "goal": [x + 4.0, 6.2, 0.0], "time_limit": 1.0, "seed": k + 1})
    return out


def livez_during_big_bodies(url: str) -> None:
    """/livez latency while the service takes a large inline-map plan (about 12 MB of JSON, 4 million cells) and a
    60 MB chunked body (refused at the cap while it streams), beside /livez alone.  The probes come from a process
    of their own: in this one, encoding the 12 MB body would hold them up (the GIL), not the service."""
    import multiprocessing

    def probe(stop, out):
        with httpx.Client(base_url=url, timeout=30) as c:
            while not stop.is_set():
                t0 = time.perf_counter()
                c.get("/livez")
                out.put(time.perf_counter() - t0)
        out.put(None)

    grid = {"info": {"resolution": 0.05, "width": 2000, "height": 2000}, "data": [0] * 4_000_000}
    big = {"map": grid, "robot": {"model": "omni"}, "start": [1, 1, 0], "goal": [90, 90, 0], "time_limit": 1.0}

    def chunked():
        for _ in range(60):
            yield b" " * (1 << 20)

    def inline(c):
        return c.post("/v1/plans", json=big).status_code

    def stream(c):
        return c.post("/v1/plans", content=chunked(), headers={"content-type": "application/json"}).status_code

    fork = multiprocessing.get_context("fork")
    for label, send in (("alone", None), ("4M-cell inline map", inline), ("60 MB chunked body", stream)):
        stop, out = fork.Event(), fork.Queue()
        t = fork.Process(target=probe, args=(stop, out))
        t.start()
        time.sleep(0.2)  # probing before the body goes
        status = "-"
        with httpx.Client(base_url=url, timeout=120) as c:
            if send is None:
                time.sleep(1.0)
            else:
                status = send(c)
        stop.set()
        lat = list(iter(out.get, None))
        t.join()
        print(f"/livez while {label:20s} (answer {status}): max {max(lat) * 1e3:6.1f} ms, p50 "
              f"{statistics.median(lat) * 1e3:5.1f} ms over {len(lat)} probes", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--requests", type=int, default=64)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    import tempfile

    m = maps.load(LOT)
    with tempfile.TemporaryDirectory() as d:
        server, url = start_server(os.path.join(d, "bench.db"), args.workers)
        with httpx.Client(base_url=url, timeout=120) as c:
            mid = c.post("/v1/maps", files=[("file", ("parking_lot.yaml", open(LOT, "rb"))),
                                            ("file", ("parking_lot.pgm", open(LOT.replace(".yaml", ".pgm"), "rb")))]).json()["id"]
            reqs = requests_for(args.requests, mid)
            c.post("/v1/plans", json=reqs[0])  # warm the workers
        # in process, one after another
        robot = Robot("diff-drive", {}, Footprint.circle(0.3))
        inproc = []
        for r in reqs:
            t0 = time.perf_counter()
            res = solve(Problem(m, robot, tuple(r["start"]), tuple(r["goal"]), time_limit=1.0, seed=r["seed"]))
            inproc.append(time.perf_counter() - t0)
            assert res.status == "exact", res.reason
        inproc_med = statistics.median(inproc)
        print(f"{args.requests} plans per level, {args.workers} workers, {os.cpu_count()} cores; "
              f"in-process: median {inproc_med * 1e3:.1f} ms, {1 / statistics.mean(inproc):.1f} plans/s")
        hdr = f"{'clients':>7s} {'plans/s':>8s} {'p50 ms':>8s} {'p99 ms':>8s} {'errors':>7s} {'server CPU ms/plan':>19s}"
        print(hdr)
        print("-" * len(hdr))
        p50_one = None
        for clients in (1, 8, 32):
            lat, errors = [], 0

            # one client (its connection pool shared by the threads): making an httpx.Client builds an SSL
            # context, some 20 ms of the client process's CPU, which would be the bottleneck otherwise
            shared = httpx.Client(base_url=url, timeout=120, limits=httpx.Limits(max_connections=64))

            def one(body):
                nonlocal errors
                t0 = time.perf_counter()
                resp = shared.post("/v1/plans", json=body)
                lat.append(time.perf_counter() - t0)
                if resp.status_code != 200 or resp.json().get("status") != "exact":
                    errors += 1

            t0, c0 = time.perf_counter(), cpu_seconds(server.pid)
            with ThreadPoolExecutor(clients) as ex:
                list(ex.map(one, reqs))
            wall, cpu = time.perf_counter() - t0, cpu_seconds(server.pid) - c0
            shared.close()
            p50, p99 = float(np.percentile(lat, 50)), float(np.percentile(lat, 99))
            if clients == 1:
                p50_one = p50
            print(f"{clients:7d} {len(reqs) / wall:8.1f} {p50 * 1e3:8.1f} {p99 * 1e3:8.1f} {errors:7d} "
                  f"{cpu / len(reqs) * 1e3:19.1f}", flush=True)
        print(f"overhead per request at 1 client (HTTP p50 - in-process median): {(p50_one - inproc_med) * 1e3:.1f} ms")
        livez_during_big_bodies(url)
        server.terminate()
        server.wait(10)


if __name__ == "__main__":
    main()
