"""Geometric reference paths that ignore the motion constraints: grid A* and line-of-sight shortening.

The grid is the map's occupancy inflated by a radius (cells whose centre is
within the radius of an occupied cell are blocked), searched 8-connected
without cutting corners, then shortened by skipping to the farthest waypoint
in line of sight (a supercover line over free cells), as Theta* paths look.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.ndimage import distance_transform_edt

from wheelplan.maps import Map, rasterize
from wheelplan.planner.errors import PlannerError

SQRT2 = math.sqrt(2.0)


@numba.njit(cache=True)
def grid_route(blocked: np.ndarray, start: tuple, goal: tuple) -> np.ndarray:
    """(K, 2) cells (row, col) of a shortest 8-connected route, or (0, 2) if there is none."""
    h, w = blocked.shape
    n = h * w
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    s = start[0] * w + start[1]
    t = goal[0] * w + goal[1]
    # a binary heap of (f, node)
    heap_f = np.empty(8 * n + 8)
    heap_n = np.empty(8 * n + 8, dtype=np.int64)
    size = 0
    g[s] = 0.0
    heap_f[0], heap_n[0] = 0.0, s
    size = 1
    gr, gc = goal
    while size > 0:
        u = heap_n[0]
        size -= 1
        heap_f[0], heap_n[0] = heap_f[size], heap_n[size]
        i = 0
        while True:  # sift down
            l, r, m = 2 * i + 1, 2 * i + 2, i
            if l < size and heap_f[l] < heap_f[m]:
                m = l
            if r < size and heap_f[r] < heap_f[m]:
                m = r
            if m == i:
                break
            heap_f[i], heap_f[m] = heap_f[m], heap_f[i]
            heap_n[i], heap_n[m] = heap_n[m], heap_n[i]
            i = m
        if closed[u]:
            continue
        closed[u] = True
        if u == t:
            break
        ur, uc = u // w, u % w
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                if dr == 0 and dc == 0:
                    continue
                vr, vc = ur + dr, uc + dc
                if vr < 0 or vr >= h or vc < 0 or vc >= w or blocked[vr, vc]:
                    continue
                if dr != 0 and dc != 0 and (blocked[ur + dr, uc] or blocked[ur, uc + dc]):
                    continue  # no corner cutting
                v = vr * w + vc
                nd = g[u] + (SQRT2 if dr != 0 and dc != 0 else 1.0)
                if nd < g[v]:
                    g[v] = nd
                    parent[v] = u
                    ddr, ddc = abs(vr - gr), abs(vc - gc)
                    hh = max(ddr, ddc) + (SQRT2 - 1.0) * min(ddr, ddc)  # octile: admissible
                    j = size
                    size += 1
                    heap_f[j], heap_n[j] = nd + hh, v
                    while j > 0:  # sift up
                        p = (j - 1) // 2
                        if heap_f[p] <= heap_f[j]:
                            break
                        heap_f[p], heap_f[j] = heap_f[j], heap_f[p]
                        heap_n[p], heap_n[j] = heap_n[j], heap_n[p]
                        j = p
    if not closed[t]:
        return np.zeros((0, 2), dtype=np.int64)
    k, u = 0, t
    while u != -1:
        k += 1
        u = parent[u]
    out = np.empty((k, 2), dtype=np.int64)
    u = t
    for i in range(k - 1, -1, -1):
        out[i, 0], out[i, 1] = u // w, u % w
        u = parent[u]
    return out


@numba.njit(cache=True)
def line_free(blocked: np.ndarray, r0: int, c0: int, r1: int, c1: int) -> bool:
    """Whether every cell the segment between two cell centres touches is free (supercover)."""
    dr, dc = r1 - r0, c1 - c0
    n = 4 * (abs(dr) + abs(dc)) + 2
    for i in range(n + 1):
        t = i / n
        y, x = r0 + 0.5 + dr * t, c0 + 0.5 + dc * t
        for yy in (y - 0.499, y + 0.499):
            for xx in (x - 0.499, x + 0.499):
                if blocked[int(math.floor(yy)), int(math.floor(xx))]:
                    return False
    return True


@numba.njit(cache=True)
def shorten(blocked: np.ndarray, route: np.ndarray) -> np.ndarray:
    """The route's waypoints from which each next is the farthest in line of sight."""
    keep = [0]
    i = 0
    n = route.shape[0]
    while i < n - 1:
        j = n - 1
        while j > i + 1 and not line_free(blocked, route[i, 0], route[i, 1], route[j, 0], route[j, 1]):
            j -= 1
        keep.append(j)
        i = j
    out = np.empty((len(keep), 2), dtype=np.int64)
    for k in range(len(keep)):
        out[k] = route[keep[k]]
    return out


def inflated(m: Map, radius: float) -> np.ndarray:
    """The grid's cells within ``radius`` (m) of an occupied cell, or of the map's edge, are blocked."""
    occ = np.pad(m.occupied, 1, constant_values=True)  # the edge blocks too
    d = distance_transform_edt(~occ) * m.resolution
    return (d <= radius)[1:-1, 1:-1]


def reference_path(m: Map, start, goal, radius: float, resolution: float = 0.05) -> np.ndarray | None:
    """(K, 2) waypoints (m) from start to goal, clear of obstacles by ``radius``, or None if there is none.

    Polygon maps are rasterised at ``resolution`` first.  The first and last
    waypoints are the start's and goal's exact positions.
    """
    g = m if m.is_grid else rasterize(m, resolution)
    blocked = inflated(g, radius)
    (sr, sc), (tr, tc) = g.cell_of([start[:2], goal[:2]])
    h, w = blocked.shape
    for r, c in ((sr, sc), (tr, tc)):
        if not (0 <= r < h and 0 <= c < w):
            raise PlannerError(f"the cell ({r}, {c}) is outside the {w} x {h} grid")
    if blocked[sr, sc] or blocked[tr, tc]:
        return None
    route = grid_route(blocked, (int(sr), int(sc)), (int(tr), int(tc)))
    if not len(route):
        return None
    cells = shorten(blocked, route)
    pts = np.column_stack([g.origin[0] + (cells[:, 1] + 0.5) * g.resolution, g.origin[1] + (cells[:, 0] + 0.5) * g.resolution])
    pts[0], pts[-1] = start[:2], goal[:2]
    return pts
