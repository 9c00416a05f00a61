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
and the expansion of a state by its primitives.  As ARA* does, a state is
expanded at most once an iteration: one whose cost improves after that waits
for the next iteration (the heuristic is admissible but, by the grid bound's
fixed slack, not strictly consistent, so the plan's bound is certified from
the open states, wheelplan.planner.lattice.open_list.lower_bound, not
assumed from the weight).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from wheelplan.maps.refusal import steer_samples_free
from wheelplan.planner.lattice.heuristic import (H2_CHUNK, H2_STRAIGHT, SETTLED, UNSEEN, cheap_h, h2_cell, h2_query,
                                                 lut_fill, lut_index)
from wheelplan.planner.lattice.open_list import find, heap_pop, heap_push, insert
from wheelplan.planner.lattice.state import (CAP, DONE, EMPTY, GROW_HEAP, GROW_INCONS, GROW_TABLE, INF, LIMIT, REQUEST,
                                             YIELD)
from wheelplan.steering.compiled import steer_bound


# ---- the search -------------------------------------------------------------------------------------

@numba.njit(cache=True)
def run(keys, g, par, prim, hv, ep, hf, hg, hk, inc, state,
        occ, clear, nx, ny, H, G, res, ox, oy, headings,
        hptr, pdx, pdy, pend, pcost, pdir, pbox, sptr, scells, dptr, dcells, drad, gear_penalty,
        free2, nx2, s2, d2, pool2, seen2, head2, slack, unit,
        code, kp, goal, tol_pos, tol_head, win, lut, pages, gcx, gcy,
        chunk, analytic, bounds, pieces, counts, radius, masks, mcounts, reach, prefilter):
    """Expand states until the open list is empty (EMPTY) or no open state's f can improve on the goal
    (DONE): one iteration of ARA*, whose weight and number are ``state.weight`` and ``state.epoch``; or
    until Python is needed (YIELD after ``chunk`` expansions, REQUEST, GROW_*, LIMIT, CAP)."""
    st = state[0]  # the search's counters: a record, written through (planner.lattice.state)
    raw, bk, bl = np.zeros(5), np.zeros(5), np.zeros(5)
    spin, val = np.zeros(4, dtype=np.bool_), np.zeros(4)
    mask_states = keys.shape[0]
    w = st.weight
    maxb = 0
    for k in range(H):
        maxb = max(maxb, hptr[k + 1] - hptr[k])
    done_here = 0
    pops0 = st.pops2
    res2 = res * s2
    h2u = res2 / H2_STRAIGHT
    while st.heap > 0:
        if st.expanded >= st.limit:
            return LIMIT
        if st.states >= st.cap:
            return CAP
        if 2 * (st.states + maxb) > mask_states:
            return GROW_TABLE
        if st.heap + maxb >= hf.shape[0]:
            return GROW_HEAP
        if st.incons + maxb >= inc.shape[0]:
            return GROW_INCONS
        if done_here >= chunk or st.pops2 - pops0 > H2_CHUNK:
            return YIELD
        f, gp, key, st.heap = heap_pop(hf, hg, hk, st.heap)
        if f >= st.goal_cost:
            st.heap = heap_push(hf, hg, hk, st.heap, f, gp, key)  # keep it for a later, looser bound
            return DONE
        s = find(keys, key)
        if gp > g[s] or ep[s] == st.epoch:
            continue  # stale, or expanded in this iteration already (ARA* expands a state once an iteration)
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
        dd = d2[c0] * h2u if seen2[c0] == SETTLED else h2_query(free2, nx2, res2, d2, pool2, seen2, head2, state, c0)
        hf_full = cheap_h(dd, x, y, goal[0], goal[1], slack, unit)
        li = lut_index(ix, iy, k, nx, H, win, gcx, gcy)
        if li >= 0 and hf_full < INF:
            if lut[li] == 0.0:
                lut_fill(lut, li, steer_bound(code, kp, x, y, th, goal[0], goal[1], goal[2], raw, bk, bl, spin, val),
                      pages)
            hf_full = max(hf_full, lut[li])
        hv[s] = max(hv[s], hf_full)
        if gp + w * hf_full > f + 1e-12:
            if gp + hf_full < st.goal_cost:
                st.heap = heap_push(hf, hg, hk, st.heap, gp + w * hf_full, gp, key)
            continue
        done_here += 1
        st.expanded += 1
        ep[s] = st.epoch
        # a lattice state within the goal tolerance is a goal
        dth = abs((th - goal[2] + math.pi) % (2 * math.pi) - math.pi)
        if math.hypot(x - goal[0], y - goal[1]) <= tol_pos and dth <= tol_head and gp < st.goal_cost:
            st.goal_cost = gp
            st.goal_key = key
            st.goal_kind = 0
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
            if gn >= st.goal_cost:
                continue
            # the heuristic without the steering cost unless it is known (it is computed at the pop)
            c2 = h2_cell(jx, jy, nx2, s2)
            dd = d2[c2] * h2u if seen2[c2] == SETTLED else h2_query(free2, nx2, res2, d2, pool2, seen2, head2, state, c2)
            h = cheap_h(dd, ox + (jx + 0.5) * res, oy + (jy + 0.5) * res, goal[0], goal[1], slack, unit)
            if h == INF:
                continue  # the goal is out of reach from there
            li = lut_index(jx, jy, pend[p], nx, H, win, gcx, gcy)
            if li >= 0:
                h = max(h, lut[li])
            if gn + h >= st.goal_cost:
                continue
            nkey = ((jy * nx + jx) * H + pend[p]) * G + ngear
            t, new = insert(keys, nkey)
            if new:
                st.states += 1
                ep[t], hv[t] = 0, h
            elif gn >= g[t] - 1e-12:
                continue
            else:
                hv[t] = max(hv[t], h)
            g[t], par[t], prim[t] = gn, key, p
            if ep[t] == st.epoch:  # expanded in this iteration: the next one reopens it (ARA*'s INCONS)
                inc[st.incons] = nkey
                st.incons += 1
            else:
                st.heap = heap_push(hf, hg, hk, st.heap, gn + w * hv[t], gn, nkey)
        # the analytic expansion: more often nearer the goal
        if analytic:
            st.since += 1
            cells_to_go = d2[c0] * s2 / H2_STRAIGHT if seen2[c0] != UNSEEN else 0.0
            if st.since >= max(1.0, cells_to_go / st.ratio) and gp + steer_bound(
                    code, kp, x, y, th, goal[0], goal[1], goal[2], raw, bk, bl, spin, val) < st.goal_cost:
                st.since = 0
                if prefilter and not steer_samples_free(code, kp, x, y, th, goal, occ, clear, res, ox, oy, bounds, pieces,
                                                        counts, radius, masks, mcounts, reach, raw, bk, bl, spin, val):
                    continue
                st.req_key = key
                st.req_g = gp
                return REQUEST
    return EMPTY
