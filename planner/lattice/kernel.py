"""The compiled core of the lattice search: A* over (cell, heading, gear) with lazy admissible heuristics.

Everything here is numba and numpy arrays; planner.lattice.search drives it.
The kernel runs until it needs Python (an analytic expansion to try, a table
to grow, the clock to look at) and returns a code; its whole state lives in
the arrays it is given, so the next call carries on where it stopped.

States are int64 keys ((cell * H + heading) * G + gear), cell = row * nx + col.
A hash table with linear probing maps a key to its slot (g, parent key,
primitive); it is sized to what the search touches, not to the whole lattice.
The open list is a binary heap of (f, g, key) with stale entries skipped; a
state whose cost improves is reopened, since the maximum below is admissible
but, by the grid bound's fixed slack, not strictly consistent.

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
import numpy as np

from wheelplan.maps.refusal import steer_samples_free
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
#: a cell's state in prv2: UNSEEN is 0, so the arrays may start as zeroed pages, untouched (no cell in the
#: open list is cell 0, a border cell); SETTLED; else open, prv2 its predecessor in its bucket, or -1
UNSEEN, SETTLED = 0, -2
INF = math.inf

# return codes
EMPTY, DONE, YIELD, REQUEST, GROW_TABLE, GROW_HEAP, LIMIT, CAP = range(8)
# int counters I[...]
(I_HEAP, I_STATES, I_EXPANDED, I_SINCE, I_GOAL_KEY, I_REQ_KEY, I_HEAP2, I_LIMIT, I_CAP, I_GOAL_KIND, I_POPS2,
 I_CUR2, I_SX2, I_SY2, I_FILLED) = range(15)
# float values F[...]
F_GOAL_COST, F_WEIGHT, F_RATIO, F_REQ_G = range(4)


@numba.njit(cache=True, inline="always")
def _hash(key, mask):
    h = np.uint64(key) * np.uint64(11400714819323198485)
    return np.int64(h >> np.uint64(40)) & mask


@numba.njit(cache=True, inline="always")
def _probe(keys, key):
    # linear probing: the slot holding key, or the empty slot where it would go
    mask = keys.shape[0] - 1
    i = _hash(key, mask)
    while keys[i] != key and keys[i] != -1:
        i = (i + 1) & mask
    return i


@numba.njit(cache=True, inline="always")  # in line: a call increfs and decrefs the table
def find(keys, key):
    """The slot holding ``key``, or -1."""
    i = _probe(keys, key)
    return i if keys[i] == key else -1


@numba.njit(cache=True)
def chain(keys, par, prim, key):
    """The states of the plan ending at ``key``, back to its start edge: (their keys, the primitive that
    reached each), ``key`` first; the last primitive is -(start edge + 1)."""
    ks, ps = np.empty(64, np.int64), np.empty(64, np.int64)
    n = 0
    while True:
        if n == ks.shape[0]:
            ks, ps = np.concatenate((ks, np.empty(n, np.int64))), np.concatenate((ps, np.empty(n, np.int64)))
        s = _probe(keys, key)
        ks[n], ps[n] = key, prim[s]
        n += 1
        if prim[s] < 0:
            return ks[:n], ps[:n]
        key = par[s]


@numba.njit(cache=True, inline="always")  # in line: a call increfs and decrefs the table
def insert(keys, key):
    """The slot of ``key``, claiming an empty one if it is new: (slot, new)."""
    i = _probe(keys, key)
    if keys[i] == key:
        return i, False
    keys[i] = key
    return i, True


@numba.njit(cache=True)
def rehash(keys, g, par, prim, nkeys, ng, npar, nprim):
    """Move every entry into the (larger, empty) new table."""
    for i in range(keys.shape[0]):
        if keys[i] != -1:
            j, _ = insert(nkeys, keys[i])
            ng[j], npar[j], nprim[j] = g[i], par[i], prim[i]


@numba.njit(cache=True, inline="always")
def _push(hf, hg, hk, n, f, g, key):
    i = n
    while i > 0:
        p = (i - 1) >> 1
        if hf[p] <= f:
            break
        hf[i], hg[i], hk[i] = hf[p], hg[p], hk[p]
        i = p
    hf[i], hg[i], hk[i] = f, g, key
    return n + 1


@numba.njit(cache=True, inline="always")
def _pop(hf, hg, hk, n):
    f, g, key = hf[0], hg[0], hk[0]
    n -= 1
    lf, lg, lk = hf[n], hg[n], hk[n]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and hf[c + 1] < hf[c]:
            c += 1
        if hf[c] >= lf:
            break
        hf[i], hg[i], hk[i] = hf[c], hg[c], hk[c]
        i = c
    if n > 0:
        hf[i], hg[i], hk[i] = lf, lg, lk
    return f, g, key, n


@numba.njit(cache=True)
def seed(keys, g, par, prim, hf, hg, hk, I, F, skeys, costs, hs, edges):
    """Put the start states (skeys[i] reached by start edge edges[i] at costs[i], heuristic hs[i]) in the
    table and the open list (which hold at least as many entries)."""
    for i in range(skeys.shape[0]):
        key, cost = skeys[i], costs[i]
        s, new = insert(keys, key)
        if new:
            I[I_STATES] += 1
        elif cost >= g[s]:
            continue
        g[s], par[s], prim[s] = cost, -1, -(edges[i] + 1)
        I[I_HEAP] = _push(hf, hg, hk, I[I_HEAP], cost + F[F_WEIGHT] * hs[i], cost, key)


# ---- the lazy 2-D grid search from the goal -----------------------------------------------------------
# Reverse resumable A*: from the goal towards the start cell, ordered by d2 + octile distance to the start
# (consistent, so a settled cell's d2 is its exact distance), resumed whenever a cell not yet settled is
# asked.  Integer step costs: the open list is Dial's ring of buckets, one per value of that sum, each a
# doubly linked list of cells (nxt2, prv2); prv2 also holds a cell's state: UNSEEN, SETTLED, else open.
# d2 and nxt2 are read only where prv2 says the cell has been seen.

@numba.njit(cache=True, inline="always")
def _link(head, nxt, prv, c, b):
    h = head[b]
    nxt[c], prv[c] = h, -1
    if h >= 0:
        prv[h] = c
    head[b] = c


@numba.njit(cache=True, inline="always")
def _unlink(head, nxt, prv, c, b):
    p, q = prv[c], nxt[c]
    if p >= 0:
        nxt[p] = q
    else:
        head[b] = q
    if q >= 0:
        prv[q] = p


@numba.njit(cache=True, inline="always")
def _octile(dx, dy):
    # the octile distance in step units over (dx, dy) cells: no grid path is shorter
    dx, dy = abs(dx), abs(dy)
    return H2_DIAGONAL * min(dx, dy) + H2_STRAIGHT * abs(dx - dy)


@numba.njit(cache=True, inline="always")
def _to_start(c, w, sx, sy):
    return _octile(c % w - sx, c // w - sy)


@numba.njit(cache=True)
def h2_init(free2, d2, nxt2, prv2, head2, I, goal_cell, start_cell, nx):
    """Start the grid search at the goal's cell, directed at the start's (h2_cell indices); prv2 must be
    all UNSEEN (zeros)."""
    head2[:] = -1
    w = nx + 2
    I[I_HEAP2] = 0
    I[I_SX2], I[I_SY2] = start_cell % w, start_cell // w
    if free2[goal_cell]:
        d2[goal_cell] = 0
        f = _to_start(goal_cell, w, I[I_SX2], I[I_SY2])
        _link(head2, nxt2, prv2, goal_cell, f & H2_RING)
        I[I_HEAP2] = 1
        I[I_CUR2] = f


@numba.njit(cache=True, inline="always")
def h2_cell(jx, jy, nx2, s2):
    """The grid search's index of the cell holding lattice cell (column jx, row jy): its cells are s2 x s2
    lattice cells, nx2 to a row, with a border of blocked cells."""
    return (jy // s2 + 1) * (nx2 + 2) + jx // s2 + 1


@numba.njit(cache=True)
def h2_query(free2, nx, res, d2, nxt2, prv2, head2, I, c):
    """The grid distance (m) from the goal to cell ``c`` (an h2_cell index), settling up to H2_BUDGET cells
    to learn it; when that is not enough, a lower bound from the search's frontier (every path from the
    goal to ``c`` crosses it), so the bound stays admissible while the search, which yields to the clock,
    completes it; inf when the search has ended without reaching ``c``."""
    n, cur = I[I_HEAP2], I[I_CUR2]
    w = nx + 2
    sx, sy = I[I_SX2], I[I_SY2]
    unit = res / H2_STRAIGHT
    pops = 0
    while prv2[c] != SETTLED and n > 0 and pops < H2_BUDGET:
        while head2[cur & H2_RING] < 0:
            cur += 1
        u = head2[cur & H2_RING]
        _unlink(head2, nxt2, prv2, u, cur & H2_RING)
        prv2[u] = SETTLED
        n -= 1
        pops += 1
        du = d2[u]
        ex, ey = u % w - sx, u // w - sy  # u's offset from the start's cell
        for j in range(8):  # the border is blocked: every settled cell's neighbours are on the grid
            jx, jy = (1, -1, 0, 0, 1, -1, 1, -1)[j], (0, 0, 1, -1, 1, 1, -1, -1)[j]
            v = u + jx + jy * w
            nd = du + (H2_STRAIGHT if j < 4 else H2_DIAGONAL)
            pv = prv2[v]
            if not free2[v] or pv == SETTLED or (pv != UNSEEN and nd >= d2[v]):
                continue
            hv = _octile(ex + jx, ey + jy)
            if pv == UNSEEN:
                n += 1
            else:
                _unlink(head2, nxt2, prv2, v, (d2[v] + hv) & H2_RING)
            d2[v] = nd
            _link(head2, nxt2, prv2, v, (nd + hv) & H2_RING)
    I[I_POPS2] += pops
    if n > 0:
        while head2[cur & H2_RING] < 0:
            cur += 1
    I[I_HEAP2], I[I_CUR2] = n, cur
    if prv2[c] == SETTLED:
        return d2[c] * unit
    if n == 0:
        return INF
    # the way from the goal to c leaves the frontier at some open cell u: d(c) >= d2[u] + octile(u, c), and
    # octile(u, c) >= octile(u, start) - octile(c, start), so d(c) >= cur - octile(c, start)
    return max(cur - _to_start(c, w, sx, sy), 0) * unit


@numba.njit(cache=True, inline="always")
def _cheap_h(dd, x, y, gx, gy, slack, unit):
    """The grid bound (from the grid search's distance dd, m) and the straight line from (x, y) to the goal:
    the heuristic before the steering cost; inf when the goal is out of reach."""
    if dd == INF:
        return INF
    ex, ey = x - gx, y - gy
    return max(max(0.0, dd / OCTILE - slack), math.sqrt(ex * ex + ey * ey)) * unit


@numba.njit(cache=True, inline="always")
def _lut_index(jx, jy, k, nx, H, win, gcx, gcy):
    """The steering-cost table's entry of lattice state (jx, jy, k), -1 outside its window."""
    if win < 0:  # one entry per lattice state
        return (jy * nx + jx) * H + k
    wx, wy = jx - gcx, jy - gcy
    if abs(wx) <= win and abs(wy) <= win:
        return (((wy + win) * (2 * win + 1)) + (wx + win)) * H + k
    return -1


@numba.njit(cache=True)
def state_h(jx, jy, k, nx, H, res, ox, oy, headings, free2, nx2, s2, d2, nxt2, prv2, head2, I,
            slack, unit, code, kp, goal, win, lut, filled, gcx, gcy, raw, bk, bl, spin, val):
    """The heuristic of lattice state (column jx, row jy, heading k): the largest of the lower bounds
    of the module text (the steering cost computed and kept in ``lut`` if it is not yet, its entry logged
    in ``filled``: :func:`_fill`), inf when the goal is out of reach.  The search's loop does the same in
    line."""
    x, y = ox + (jx + 0.5) * res, oy + (jy + 0.5) * res
    h = _cheap_h(h2_query(free2, nx2, res * s2, d2, nxt2, prv2, head2, I, h2_cell(jx, jy, nx2, s2)), x, y,
                 goal[0], goal[1], slack, unit)
    li = _lut_index(jx, jy, k, nx, H, win, gcx, gcy)
    if h == INF or li < 0:
        return h
    if lut[li] == 0.0:
        _fill(lut, li, steer_bound(code, kp, x, y, headings[k], goal[0], goal[1], goal[2], raw, bk, bl, spin, val),
              filled, I)
    return max(h, lut[li])


@numba.njit(cache=True, inline="always")
def _fill(lut, li, bound, filled, I):
    """Keep the steering-cost bound of ``lut`` entry li (:func:`_kept`) and log li in ``filled`` (its first
    I[I_FILLED] entries, while they fit: I[I_FILLED] counts on), so the table can be made zero again by
    clearing those entries only (planner.lattice.search reuses it)."""
    lut[li] = _kept(bound)
    n = I[I_FILLED]
    if n < filled.shape[0]:
        filled[n] = li
    I[I_FILLED] = n + 1


@numba.njit(cache=True, inline="always")
def _kept(bound):
    # 0 in the table is "not yet computed" (it starts zero: fresh pages, or cleared by the search before);
    # kept in float32, shaved so the rounding never lifts it above the bound, and a bound of 0 kept as 1e-30,
    # which no cost comparison of the search (1e-12 apart) can tell from 0
    return max(bound * (1.0 - 1e-6), 1e-30)


# ---- the search -------------------------------------------------------------------------------------

@numba.njit(cache=True)
def run(keys, g, par, prim, hf, hg, hk, I, F,
        occ, clear, nx, ny, H, G, res, ox, oy, headings,
        hptr, pdx, pdy, pend, pcost, pdir, pbox, sptr, scells, dptr, dcells, drad, gear_penalty,
        free2, nx2, s2, d2, nxt2, prv2, head2, slack, unit,
        code, kp, goal, tol_pos, tol_head, win, lut, filled, gcx, gcy,
        chunk, analytic, bounds, pieces, counts, radius, masks, mcounts, reach, prefilter):
    """Expand states until the open list is empty or no open state can improve on the goal (DONE),
    or Python is needed (YIELD after ``chunk`` expansions, REQUEST, GROW_*, LIMIT, CAP)."""
    raw, bk, bl = np.zeros(5), np.zeros(5), np.zeros(5)
    spin, val = np.zeros(4, dtype=np.bool_), np.zeros(4)
    mask_states = keys.shape[0]
    w = F[F_WEIGHT]
    maxb = 0
    for k in range(H):
        maxb = max(maxb, hptr[k + 1] - hptr[k])
    done_here = 0
    pops0 = I[I_POPS2]
    res2 = res * s2
    h2u = res2 / H2_STRAIGHT
    while I[I_HEAP] > 0:
        if I[I_EXPANDED] >= I[I_LIMIT]:
            return LIMIT
        if I[I_STATES] >= I[I_CAP]:
            return CAP
        if 2 * (I[I_STATES] + maxb) > mask_states:
            return GROW_TABLE
        if I[I_HEAP] + maxb >= hf.shape[0]:
            return GROW_HEAP
        if done_here >= chunk or I[I_POPS2] - pops0 > H2_CHUNK:
            return YIELD
        f, gp, key, I[I_HEAP] = _pop(hf, hg, hk, I[I_HEAP])
        if f >= F[F_GOAL_COST]:
            I[I_HEAP] = _push(hf, hg, hk, I[I_HEAP], f, gp, key)  # keep it for a later, looser bound
            return DONE
        s = find(keys, key)
        if gp > g[s]:
            continue  # stale
        gear = key % G
        k = (key // G) % H
        cell = key // (G * H)
        iy, ix = cell // nx, cell % nx
        x = ox + (ix + 0.5) * res
        y = oy + (iy + 0.5) * res
        th = headings[k]
        # the steering-cost heuristic, computed now that the state is popped: back in with it if it raised f
        # (state_h, written out: a call would incref and decref every array it is given)
        c0 = h2_cell(ix, iy, nx2, s2)
        dd = d2[c0] * h2u if prv2[c0] == SETTLED else h2_query(free2, nx2, res2, d2, nxt2, prv2, head2, I, c0)
        hf_full = _cheap_h(dd, x, y, goal[0], goal[1], slack, unit)
        li = _lut_index(ix, iy, k, nx, H, win, gcx, gcy)
        if li >= 0 and hf_full < INF:
            if lut[li] == 0.0:
                _fill(lut, li, steer_bound(code, kp, x, y, th, goal[0], goal[1], goal[2], raw, bk, bl, spin, val),
                      filled, I)
            hf_full = max(hf_full, lut[li])
        if gp + w * hf_full > f + 1e-12:
            if gp + hf_full < F[F_GOAL_COST]:
                I[I_HEAP] = _push(hf, hg, hk, I[I_HEAP], gp + w * hf_full, gp, key)
            continue
        done_here += 1
        I[I_EXPANDED] += 1
        # a lattice state within the goal tolerance is a goal
        dth = abs((th - goal[2] + math.pi) % (2 * math.pi) - math.pi)
        if math.hypot(x - goal[0], y - goal[1]) <= tol_pos and dth <= tol_head and gp < F[F_GOAL_COST]:
            F[F_GOAL_COST] = gp
            I[I_GOAL_KEY] = key
            I[I_GOAL_KIND] = 0
        for p in range(hptr[k], hptr[k + 1]):
            jx, jy = ix + pdx[p], iy + pdy[p]
            if jx < 0 or jy < 0 or jx >= nx or jy >= ny:
                continue
            inside = ix + pbox[p, 0] >= 0 and iy + pbox[p, 1] >= 0 and ix + pbox[p, 2] < nx and iy + pbox[p, 3] < ny
            quick = inside
            if quick:
                for q in range(dptr[p], dptr[p + 1]):
                    cx, cy = ix + dcells[q, 0], iy + dcells[q, 1]
                    if cx < 0 or cy < 0 or cx >= nx or cy >= ny or clear[cy, cx] <= drad[q]:
                        quick = False
                        break
            if not quick:
                blocked = not inside
                if inside:  # every swept cell is on the grid: no bounds to check
                    for q in range(sptr[p], sptr[p + 1]):
                        if occ[iy + scells[q, 1], ix + scells[q, 0]]:
                            blocked = True
                            break
                if blocked:
                    continue
            c = pcost[p]
            ngear = gear
            if pdir[p] == 1:
                ngear = 0
            elif pdir[p] == -1:
                ngear = 1 % G
            if G == 2 and pdir[p] != 0 and ngear != gear:
                c += gear_penalty
            gn = gp + c
            if gn >= F[F_GOAL_COST]:
                continue
            # the heuristic without the steering cost unless it is known (it is computed at the pop)
            c2 = h2_cell(jx, jy, nx2, s2)
            dd = d2[c2] * h2u if prv2[c2] == SETTLED else h2_query(free2, nx2, res2, d2, nxt2, prv2, head2, I, c2)
            h = _cheap_h(dd, ox + (jx + 0.5) * res, oy + (jy + 0.5) * res, goal[0], goal[1], slack, unit)
            if h == INF:
                continue  # the goal is out of reach from there
            li = _lut_index(jx, jy, pend[p], nx, H, win, gcx, gcy)
            if li >= 0:
                h = max(h, lut[li])
            if gn + h >= F[F_GOAL_COST]:
                continue
            nkey = ((jy * nx + jx) * H + pend[p]) * G + ngear
            t, new = insert(keys, nkey)
            if new:
                I[I_STATES] += 1
            elif gn >= g[t] - 1e-12:
                continue
            g[t], par[t], prim[t] = gn, key, p
            I[I_HEAP] = _push(hf, hg, hk, I[I_HEAP], gn + w * h, gn, nkey)
        # the analytic expansion: more often nearer the goal
        if analytic:
            I[I_SINCE] += 1
            cells_to_go = d2[c0] * s2 / H2_STRAIGHT if prv2[c0] != UNSEEN else 0.0
            if I[I_SINCE] >= max(1.0, cells_to_go / F[F_RATIO]) and gp + steer_bound(
                    code, kp, x, y, th, goal[0], goal[1], goal[2], raw, bk, bl, spin, val) < F[F_GOAL_COST]:
                I[I_SINCE] = 0
                if prefilter and not steer_samples_free(code, kp, x, y, th, goal, occ, clear, res, ox, oy, bounds, pieces,
                                                        counts, radius, masks, mcounts, reach, raw, bk, bl, spin, val):
                    continue
                I[I_REQ_KEY] = key
                F[F_REQ_G] = gp
                return REQUEST
    return EMPTY
