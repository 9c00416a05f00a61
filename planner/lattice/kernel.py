"""The compiled lattice search: A* over (cell, heading, gear), the node expansion and the analytic expansion.

Everything here is numba and numpy arrays; wheelplan.planner.lattice.search
drives it.  The search runs until it needs Python (an analytic expansion to
try, a table to grow, the clock to look at) and returns a code
(wheelplan.planner.lattice.state); its whole state lives in the arrays it is
given, so the next call carries on where it stopped.  Its parts, as nav2 Smac
splits its search: the open list and state table
(wheelplan.planner.lattice.open_list), the heuristic
(wheelplan.planner.lattice.heuristic), and here the loop: pop, the
termination tests, the analytic expansion's trigger and its cheap refusal,
and the expansion of a state by its primitives.  A state whose cost improves
is reopened, since the heuristic is admissible but, by the grid bound's fixed
slack, not strictly consistent.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from wheelplan.maps.refusal import steer_samples_free
from wheelplan.planner.lattice.heuristic import (H2_CHUNK, H2_STRAIGHT, SETTLED, UNSEEN, cheap_h, h2_cell, h2_query,
                                                 lut_fill, lut_index)
from wheelplan.planner.lattice.open_list import find, heap_pop, heap_push, insert
from wheelplan.planner.lattice.state import (CAP, DONE, EMPTY, F_GOAL_COST, F_RATIO, F_REQ_G, F_WEIGHT, GROW_HEAP,
                                             GROW_TABLE, I_CAP, I_EXPANDED, I_GOAL_KEY, I_GOAL_KIND, I_HEAP, I_LIMIT,
                                             I_POPS2, I_REQ_KEY, I_SINCE, I_STATES, INF, LIMIT, REQUEST, YIELD)
from wheelplan.steering.compiled import steer_bound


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
        f, gp, key, I[I_HEAP] = heap_pop(hf, hg, hk, I[I_HEAP])
        if f >= F[F_GOAL_COST]:
            I[I_HEAP] = heap_push(hf, hg, hk, I[I_HEAP], f, gp, key)  # keep it for a later, looser bound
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
        hf_full = cheap_h(dd, x, y, goal[0], goal[1], slack, unit)
        li = lut_index(ix, iy, k, nx, H, win, gcx, gcy)
        if li >= 0 and hf_full < INF:
            if lut[li] == 0.0:
                lut_fill(lut, li, steer_bound(code, kp, x, y, th, goal[0], goal[1], goal[2], raw, bk, bl, spin, val),
                      filled, I)
            hf_full = max(hf_full, lut[li])
        if gp + w * hf_full > f + 1e-12:
            if gp + hf_full < F[F_GOAL_COST]:
                I[I_HEAP] = heap_push(hf, hg, hk, I[I_HEAP], gp + w * hf_full, gp, key)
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
            h = cheap_h(dd, ox + (jx + 0.5) * res, oy + (jy + 0.5) * res, goal[0], goal[1], slack, unit)
            if h == INF:
                continue  # the goal is out of reach from there
            li = lut_index(jx, jy, pend[p], nx, H, win, gcx, gcy)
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
            I[I_HEAP] = heap_push(hf, hg, hk, I[I_HEAP], gn + w * h, gn, nkey)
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
