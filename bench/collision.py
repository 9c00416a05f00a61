"""Collision checking speed on real maps, next to dense shapely sampling in the same run.

    .venv/bin/python bench/collision.py [--poses N] [--segments N]

Maps: tb3_sandbox and depot (ROS, 0.05 m) and Denver_1_256 (MovingAI, 0.1 m
cells), read from ../shared/data; footprint a 0.6 x 0.4 m box about its centre.
- poses/s of CollisionWorld.are_free on random poses in the bounds, and of a
  vectorised shapely check (footprint polygons against an STRtree of the cells).
- microseconds per segment of CollisionWorld.path_free on random arcs (radius
  0.3 - 2 m) and straights of 0.5 - 3 m from free poses, and of shapely sampling
  the same segments every 1 cm of the footprint's fastest point.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

import numpy as np
import shapely

from wheelplan import maps  # noqa: E402
from wheelplan.maps.collision import CollisionWorld  # noqa: E402
from wheelplan.maps.footprint import Footprint  # noqa: E402
from wheelplan.steering import Path, Segment  # noqa: E402
from wheelplan.steering.twist import twist_pose, twist_poses  # noqa: E402

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "maps")
MAPS = {
    "tb3_sandbox": ("ros/tb3_sandbox.yaml", {}),
    "depot": ("ros/depot.yaml", {}),
    "Denver_1_256": ("movingai/Denver_1_256.map", {"cell_size": 0.1}),
}
CORNERS = np.array([(-0.3, -0.2), (0.3, -0.2), (0.3, 0.2), (-0.3, 0.2)])


class ShapelyCheck:
    def __init__(self, m):
        r, c = np.nonzero(m.occupied)
        x0, y0, res = m.origin[0], m.origin[1], m.resolution
        self.tree = shapely.STRtree(shapely.box(x0 + c * res, y0 + r * res, x0 + (c + 1) * res, y0 + (r + 1) * res))
        self.bounds = m.bounds

    def collides(self, q):
        c, s = np.cos(q[:, 2])[:, None], np.sin(q[:, 2])[:, None]
        x = q[:, :1] + c * CORNERS[:, 0] - s * CORNERS[:, 1]
        y = q[:, 1:2] + s * CORNERS[:, 0] + c * CORNERS[:, 1]
        xmin, ymin, xmax, ymax = self.bounds
        out = (x.min(1) < xmin) | (x.max(1) > xmax) | (y.min(1) < ymin) | (y.max(1) > ymax)
        out[self.tree.query(shapely.polygons(np.stack([x, y], -1)), predicate="intersects")[0]] = True
        return out


def segments(world, rng, n):
    xmin, ymin, xmax, ymax = world.map.bounds
    out = []
    while len(out) < n:
        q = (rng.uniform(xmin, xmax), rng.uniform(ymin, ymax), rng.uniform(-math.pi, math.pi))
        if not world.is_free(q):
            continue
        d = rng.uniform(0.5, 3.0)
        w = 0.0 if rng.random() < 0.5 else rng.choice([-1, 1]) / rng.uniform(0.3, 2.0)
        twist = (1.0, 0.0, w)
        end = twist_pose(*q, *twist, d)
        seg = Segment("S" if w == 0 else ("L" if w > 0 else "R"), 1, d, w * d, d, q, end, twist)
        out.append(Path((seg,), d, seg.kind, q, end))
    return out


def shapely_segment(check, path, step=0.01):
    seg = path.segments[0]
    speed = 1.0 + abs(seg.twist[2]) * 0.36
    ts = np.linspace(0, seg.duration, max(2, math.ceil(speed * seg.duration / step) + 1))
    return not check.collides(twist_poses(*seg.start, *seg.twist, ts)).any()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--poses", type=int, default=100_000)
    ap.add_argument("--segments", type=int, default=500)
    args = ap.parse_args()
    if not os.path.isdir(DATA):
        sys.exit("bench/collision.py reads the maps of ../shared/data, which this checkout does not have")
    rng = np.random.default_rng(11)
    fp = Footprint.box(0.6, 0.4)
    print(f"footprint 0.6 x 0.4 m box; {args.poses} random poses, {args.segments} random segments per map")
    hdr = (f"{'map':14s} {'are_free/s':>12s} {'shapely/s':>11s} {'ratio':>6s} {'agree':>7s} "
           f"{'path_free med us':>17s} {'p95 us':>8s} {'shapely 1cm med us':>19s} {'ratio':>6s} {'collide':>8s}")
    print(hdr)
    print("-" * len(hdr))
    for name, (rel, opts) in MAPS.items():
        m = maps.load(os.path.join(DATA, rel), **opts)
        world = CollisionWorld(m, fp)
        check = ShapelyCheck(m)
        xmin, ymin, xmax, ymax = m.bounds
        q = np.column_stack([rng.uniform(xmin, xmax, args.poses), rng.uniform(ymin, ymax, args.poses),
                             rng.uniform(-math.pi, math.pi, args.poses)])
        world.are_free(q[:10])
        t0 = time.perf_counter(); free = world.are_free(q); t_ours = time.perf_counter() - t0
        t0 = time.perf_counter(); coll = check.collides(q); t_ref = time.perf_counter() - t0
        agree = np.mean(free == ~coll)
        segs = segments(world, rng, args.segments)
        world.path_free(segs[0])
        ours, ref, hits = [], [], 0
        for p in segs:
            t0 = time.perf_counter(); ok = world.path_free(p); ours.append(time.perf_counter() - t0)
            t0 = time.perf_counter(); shapely_segment(check, p); ref.append(time.perf_counter() - t0)
            hits += not ok
        med, ref_med = statistics.median(ours) * 1e6, statistics.median(ref) * 1e6
        p95 = float(np.percentile(ours, 95)) * 1e6
        print(f"{name:14s} {args.poses / t_ours:12.0f} {args.poses / t_ref:11.0f} {t_ref / t_ours:6.1f} {agree:7.4f} "
              f"{med:17.1f} {p95:8.1f} {ref_med:19.1f} {ref_med / med:6.1f} {hits / len(segs):8.2f}")
    print("ratio = shapely time / ours; agree = fraction of poses where are_free equals the shapely check; "
          "collide = fraction of segments in collision")


if __name__ == "__main__":
    main()
