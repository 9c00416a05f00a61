"""The lattice search's admissible heuristic, compiled.

The heuristic is the largest of three lower bounds on the cost to the goal:
- h2d, obstacle-aware: the grid distance from the goal over an 8-connected grid of
  square blocks of s2 x s2 lattice cells (s2 from planner.lattice.search.h2_scale),
  a block open when some point of it can be the reference point of a free
  footprint (the inscribed disc fits), computed lazily as the search asks, by a
  search from the goal directed at the start (A* with the octile distance to the
  start's block, resumed for each block asked: Silver's reverse resumable A*), so
  it settles the blocks about the way between them, not every block nearer the
  goal than the start.  The robot's reference point moves through open blocks
  only, and a path of length L through them lets the grid go from its first
  block to its last in at most OCTILE * L + 2 blocks' diagonals (the
  8-connected metric overestimates Euclidean length by at most
  1 / cos(pi / 8) = 1.0824), so D / OCTILE - SLACK is a lower bound on the
  distance to drive, and times the cheapest cost per metre a lower bound on the
  cost.  Blocks larger than a cell trade a looser bound (a larger SLACK, narrow
  gaps between obstacles open) for a grid search s2^2 times smaller.
- the straight-line distance, times the same cost per metre.
- the obstacle-free steering cost from the state to the exact goal, computed
  once per state as asked (kept for every state of lattices up to
  planner.lattice.search.LUT_CAP states, else in a window around the goal): no motion among
  obstacles beats the optimal one without them (for omni, whose constant
  twist is not a proven optimum, the time at the fastest speed and turn rate
  the wheels allow instead).
"""

from __future__ import annotations

import math

import numba

from wheelplan.planner.lattice.state import INF
from wheelplan.steering.compiled import steer_bound

OCTILE = 1.0 / math.cos(math.pi / 8.0)
#: cells the lazy grid search settles at most per query, and per call of the lattice search before it
#: yields to the clock, so that a large map's grid search does not hold the clock up
H2_BUDGET = 4096
H2_CHUNK = 200_000
#: the grid search's step costs in units of a cell / H2_STRAIGHT: 41 / 29 = 1.41379 is just under sqrt(2),
#: so a distance in these units times res / 29 never exceeds the 8-connected path's length (a lower bound,
#: 0.03 % short of it), and integer costs let the open list be Dial's ring of buckets, one per value of
#: distance + octile distance to the start (H2_RING + 1 of them: a step raises that by at most twice the
#: largest step cost, so the ring never wraps onto a bucket in use)
H2_STRAIGHT, H2_DIAGONAL, H2_RING = 29, 41, 127
#: a cell's state in seen2: UNSEEN is 0, so the arrays may start as zeroed pages, untouched (no cell in the
#: open list is cell 0, a border cell); OPEN; SETTLED
UNSEEN, OPEN, SETTLED = 0, 1, -2
#: entries of the open list's pool a grid cell may need: one each time its distance falls, which is when one
#: of its 8 neighbours is settled (and the goal's own)
POOL_PER_CELL = 8


def pool_size(n2: int) -> int:
    """The int32 entries of the open list's pool for a grid of n2 cells: two each (the cell, the next entry)."""
    return 2 * (POOL_PER_CELL * n2 + 1)


# ---- the lazy 2-D grid search from the goal -----------------------------------------------------------
# Reverse resumable A*: from the goal towards the start cell, ordered by d2 + octile distance to the start
# (consistent, so a settled cell's d2 is its exact distance), resumed whenever a cell not yet settled is
# asked.  Integer step costs: the open list is Dial's ring of buckets, one per value of that sum, each a
# stack of entries in pool2 (an entry: the cell, the bucket's entry below it), pushed in order, so its
# writes go to one place and its pops read what was written last.  A cell whose distance falls is pushed
# again and its older entry left where it is (lazy deletion: an entry popped for a settled cell is passed
# over), which costs no unlinking of lists (on maze512 the search to a start settled as many cells in half
# the time as with doubly linked buckets).  d2 is read only where seen2 says the cell has been seen.

@numba.njit(cache=True, inline="always")
def _push(head2, pool2, state, c, b):
    e = state[0].top2
    pool2[2 * e], pool2[2 * e + 1] = c, head2[b]
    head2[b] = e
    state[0].top2 = e + 1


@numba.njit(cache=True, inline="always")
def _octile(dx, dy):
    # the octile distance in step units over (dx, dy) cells: no grid path is shorter
    dx, dy = abs(dx), abs(dy)
    return H2_DIAGONAL * min(dx, dy) + H2_STRAIGHT * abs(dx - dy)


@numba.njit(cache=True, inline="always")
def _to_start(c, w, sx, sy):
    return _octile(c % w - sx, c // w - sy)


@numba.njit(cache=True)
def h2_init(free2, d2, pool2, seen2, head2, state, goal_cell, start_cell, nx):
    """Start the grid search at the goal's cell, directed at the start's (h2_cell indices); seen2 must be
    all UNSEEN (zeros), pool2 of :func:`pool_size`."""
    head2[:] = -1
    w = nx + 2
    state[0].heap2 = 0
    state[0].top2 = 0
    state[0].sx2, state[0].sy2 = start_cell % w, start_cell // w
    if free2[goal_cell]:
        d2[goal_cell] = 0
        seen2[goal_cell] = OPEN
        f = _to_start(goal_cell, w, state[0].sx2, state[0].sy2)
        _push(head2, pool2, state, goal_cell, f & H2_RING)
        state[0].heap2 = 1
        state[0].cur2 = f


@numba.njit(cache=True, inline="always")
def h2_cell(jx, jy, nx2, s2):
    """The grid search's index of the cell holding lattice cell (column jx, row jy): its cells are s2 x s2
    lattice cells, nx2 to a row, with a border of blocked cells."""
    return (jy // s2 + 1) * (nx2 + 2) + jx // s2 + 1


@numba.njit(cache=True)
def h2_query(free2, nx, res, d2, pool2, seen2, head2, state, c):
    """The grid distance (m) from the goal to cell ``c`` (an h2_cell index), settling up to H2_BUDGET cells
    to learn it; when that is not enough, a lower bound from the search's frontier (every path from the
    goal to ``c`` crosses it), so the bound stays admissible while the search, which yields to the clock,
    completes it; inf when the search has ended without reaching ``c``."""
    n, cur = state[0].heap2, state[0].cur2  # n: entries in the ring, those of settled cells too
    w = nx + 2
    sx, sy = state[0].sx2, state[0].sy2
    unit = res / H2_STRAIGHT
    pops = 0
    while seen2[c] != SETTLED and n > 0 and pops < H2_BUDGET:
        e = head2[cur & H2_RING]
        while e < 0:
            cur += 1
            e = head2[cur & H2_RING]
        head2[cur & H2_RING] = pool2[2 * e + 1]
        n -= 1
        u = pool2[2 * e]
        if seen2[u] == SETTLED:
            continue  # an older entry of a cell settled since
        seen2[u] = SETTLED
        pops += 1
        du = d2[u]
        ex, ey = u % w - sx, u // w - sy  # u's offset from the start's cell
        for j in range(8):  # the border is blocked: every settled cell's neighbours are on the grid
            jx, jy = (1, -1, 0, 0, 1, -1, 1, -1)[j], (0, 0, 1, -1, 1, 1, -1, -1)[j]
            v = u + jx + jy * w
            nd = du + (H2_STRAIGHT if j < 4 else H2_DIAGONAL)
            sv = seen2[v]
            if sv == SETTLED or not free2[v] or (sv == OPEN and nd >= d2[v]):
                continue
            d2[v] = nd
            seen2[v] = OPEN
            _push(head2, pool2, state, v, (nd + _octile(ex + jx, ey + jy)) & H2_RING)
            n += 1
    state[0].pops2 += pops
    if n > 0:
        while head2[cur & H2_RING] < 0:
            cur += 1
    state[0].heap2, state[0].cur2 = n, cur
    if seen2[c] == SETTLED:
        return d2[c] * unit
    if n == 0:
        return INF
    # the way from the goal to c leaves the frontier at some open cell u, whose newest entry is at or above the
    # current bucket: d(c) >= d2[u] + octile(u, c), and octile(u, c) >= octile(u, start) - octile(c, start),
    # so d(c) >= cur - octile(c, start)
    return max(cur - _to_start(c, w, sx, sy), 0) * unit


@numba.njit(cache=True, inline="always")
def cheap_h(dd, x, y, gx, gy, slack, unit):
    """The grid bound (from the grid search's distance dd, m) and the straight line from (x, y) to the goal:
    the heuristic before the steering cost; inf when the goal is out of reach."""
    if dd == INF:
        return INF
    ex, ey = x - gx, y - gy
    return max(max(0.0, dd / OCTILE - slack), math.sqrt(ex * ex + ey * ey)) * unit


@numba.njit(cache=True, inline="always")
def lut_index(jx, jy, k, nx, H, win, gcx, gcy):
    """The steering-cost table's entry of lattice state (jx, jy, k), -1 outside its window."""
    if win < 0:  # one entry per lattice state
        return (jy * nx + jx) * H + k
    wx, wy = jx - gcx, jy - gcy
    if abs(wx) <= win and abs(wy) <= win:
        return (((wy + win) * (2 * win + 1)) + (wx + win)) * H + k
    return -1


@numba.njit(cache=True)
def state_h(jx, jy, k, nx, H, res, ox, oy, headings, free2, nx2, s2, d2, pool2, seen2, head2, state,
            slack, unit, code, kp, goal, win, lut, pages, gcx, gcy, raw, bk, bl, spin, val):
    """The heuristic of lattice state (column jx, row jy, heading k): the largest of the lower bounds
    of the module text (the steering cost computed and kept in ``lut`` if it is not yet, its page marked
    in ``pages``: :func:`lut_fill`), inf when the goal is out of reach.  The search's loop does the same in
    line."""
    x, y = ox + (jx + 0.5) * res, oy + (jy + 0.5) * res
    h = cheap_h(h2_query(free2, nx2, res * s2, d2, pool2, seen2, head2, state, h2_cell(jx, jy, nx2, s2)), x, y,
                 goal[0], goal[1], slack, unit)
    li = lut_index(jx, jy, k, nx, H, win, gcx, gcy)
    if h == INF or li < 0:
        return h
    if lut[li] == 0.0:
        lut_fill(lut, li, steer_bound(code, kp, x, y, headings[k], goal[0], goal[1], goal[2], raw, bk, bl, spin, val),
              pages)
    return max(h, lut[li])


#: entries of the steering-cost table to a page of its memory (4 KiB of float32), the unit in which a search
#: marks what it wrote, so that the table is made zero again by clearing those pages only
LUT_PAGE = 1024


@numba.njit(cache=True, inline="always")
def lut_fill(lut, li, bound, pages):
    """Keep the steering-cost bound of ``lut`` entry li (:func:`_kept`) and mark its page (LUT_PAGE entries) in
    ``pages``, so that the table can be made zero again by clearing the pages written only
    (planner.lattice.search reuses it)."""
    lut[li] = _kept(bound)
    pages[li // LUT_PAGE] = 1


@numba.njit(cache=True, inline="always")
def _kept(bound):
    # 0 in the table is "not yet computed" (it starts zero: fresh pages, or cleared by the search before);
    # kept in float32, shaved so the rounding never lifts it above the bound, and a bound of 0 kept as 1e-30,
    # which no cost comparison of the search (1e-12 apart) can tell from 0
    return max(bound * (1.0 - 1e-6), 1e-30)
