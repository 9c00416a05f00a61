"""Steering speed: path() and distance_many() of every model, next to OMPL's distance() in a Python loop.

    make bench            (or: .venv/bin/python bench/steering.py [--pairs N])

All figures come from one run on one machine; the ratios are what to compare.
OMPL's states are allocated and filled before its loop is timed, so the loop
times only the calls to distance().  `--no-jit` (run in a subprocess) times
ReedsShepp.path() with numba disabled, to show what the compiled kernels buy.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import time

import numpy as np

from wheelplan.steering import DiffDrive, Dubins, Omni, ReedsShepp  # noqa: E402


def poses(rng, n):
    return np.column_stack([rng.uniform(-5, 5, (n, 2)), rng.uniform(-math.pi, math.pi, n)])


def best_of(fn, repeat=5):
    t = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        t = min(t, time.perf_counter() - t0)
    return t


def path_times_us(sf, q0, q1):
    """Median and per-call times (us) of sf.path over the pairs, each call timed alone."""
    out = []
    for a, b in zip(q0, q1):
        a, b = tuple(a), tuple(b)
        t0 = time.perf_counter()
        sf.path(a, b)
        out.append(time.perf_counter() - t0)
    return statistics.median(out) * 1e6


def ompl_loop(space, q0, q1):
    A, B = [], []
    for p, q in zip(q0, q1):
        a, b = space.allocState(), space.allocState()
        a.setX(p[0]); a.setY(p[1]); a.setYaw(p[2])
        b.setX(q[0]); b.setY(q[1]); b.setYaw(q[2])
        A.append(a); B.append(b)
    dist = space.distance
    out = np.empty(len(A))

    def run():
        for i, (a, b) in enumerate(zip(A, B)):
            out[i] = dist(a, b)

    return best_of(run), out


def no_jit_path_us(n):
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    r = subprocess.run([sys.executable, __file__, "--child-no-jit", str(n)], env=env, capture_output=True, text=True)
    return float(r.stdout.strip().splitlines()[-1]) if r.returncode == 0 else math.nan


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=20000)
    ap.add_argument("--child-no-jit", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(7)
    if args.child_no_jit:
        q0, q1 = poses(rng, args.child_no_jit), poses(rng, args.child_no_jit)
        print(path_times_us(ReedsShepp(0.5), q0, q1))
        return
    from ompl import base as ob

    n = args.pairs
    q0, q1 = poses(rng, n), poses(rng, n)
    models = [
        ("Dubins r=0.5", Dubins(0.5), ob.DubinsStateSpace(0.5, False)),
        ("ReedsShepp r=0.5", ReedsShepp(0.5), ob.ReedsSheppStateSpace(0.5)),
        ("ReedsShepp r=0.5 penalised", ReedsShepp(0.5, reverse_penalty=2.0, gear_change_penalty=0.5), None),
        ("DiffDrive 0.5 m/s 1 rad/s", DiffDrive(0.5, 1.0), None),
        ("Omni 4 mecanum", Omni.four_mecanum(0.05, 0.3, 0.2, 10.0), None),
    ]
    print(f"{n} random pose pairs in a 10 m square; numba threads: {os.environ.get('NUMBA_NUM_THREADS', os.cpu_count())}")
    hdr = f"{'model':28s} {'path() med us':>13s} {'path()/s':>10s} {'distance_many/s':>16s} {'OMPL loop/s':>12s} {'ratio':>6s} {'max |diff|':>10s}"
    print(hdr)
    print("-" * len(hdr))
    for name, sf, space in models:
        sf.path((0, 0, 0), (1, 1, 1)); sf.distance_many(q0[:10], q1[:10])  # compile outside the timings
        med = path_times_us(sf, q0[:5000], q1[:5000])
        t_path = best_of(lambda: [sf.path(a, b) for a, b in zip(q0[:5000], q1[:5000])], repeat=3) / 5000
        t_many = best_of(lambda: sf.distance_many(q0, q1)) / n
        row = f"{name:28s} {med:13.2f} {1 / t_path:10.0f} {1 / t_many:16.0f}"
        if space is not None:
            t_ompl, ref = ompl_loop(space, q0, q1)
            diff = np.abs(sf.distance_many(q0, q1) - ref).max()
            row += f" {n / t_ompl:12.0f} {t_ompl / n / t_many:6.2f} {diff:10.1e}"
        print(row)
    nj = no_jit_path_us(300)
    print(f"\nReedsShepp.path() median with numba disabled (pure Python, 300 pairs): {nj:.1f} us")
    print("ratio = OMPL loop time / distance_many time (>= 1: ours is faster)")


if __name__ == "__main__":
    main()
