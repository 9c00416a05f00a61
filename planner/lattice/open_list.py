"""The lattice search's state table and open list, compiled.

States are int64 keys ((cell * H + heading) * G + gear), cell = row * nx + col.
A hash table with linear probing maps a key to its slot (g, parent key,
primitive, the best heuristic known for the state, the iteration that last
expanded it); it is sized to what the search touches, not to the whole
lattice.  The open list is a binary heap of (f, g, key) with stale entries
skipped; beside it, the keys of states improved after their expansion in the
current iteration (ARA*'s INCONS list), which the next iteration reopens.
"""

from __future__ import annotations

import numba
import numpy as np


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
def rehash(keys, g, par, prim, hv, ep, nkeys, ng, npar, nprim, nhv, nep):
    """Move every entry into the (larger, empty) new table."""
    for i in range(keys.shape[0]):
        if keys[i] != -1:
            j, _ = insert(nkeys, keys[i])
            ng[j], npar[j], nprim[j], nhv[j], nep[j] = g[i], par[i], prim[i], hv[i], ep[i]


@numba.njit(cache=True, inline="always")
def heap_push(hf, hg, hk, n, f, g, key):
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
def heap_pop(hf, hg, hk, n):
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
def seed(keys, g, par, prim, hv, ep, hf, hg, hk, state, skeys, costs, hs, edges):
    """Put the start states (skeys[i] reached by start edge edges[i] at costs[i], heuristic hs[i]) in the
    (empty) table and the open list (which hold at least as many entries)."""
    for i in range(skeys.shape[0]):
        key, cost = skeys[i], costs[i]
        s, new = insert(keys, key)
        if new:
            state[0].states += 1
            ep[s], hv[s] = 0, hs[i]
        elif cost >= g[s]:
            continue
        g[s], par[s], prim[s] = cost, -1, -(edges[i] + 1)
        state[0].heap = heap_push(hf, hg, hk, state[0].heap, cost + state[0].weight * hs[i], cost, key)


@numba.njit(cache=True)
def reopen(keys, g, hv, hf, hg, hk, inc, state):
    """Begin the next iteration (ARA*'s): the open list and the improved-after-expansion states (``inc``) become
    one open list keyed with the new ``state.weight``, without stale entries or states that cannot beat the
    plan in hand (g + h >= goal_cost); the open list's arrays hold at least heap + incons entries."""
    st = state[0]
    w, best = st.weight, st.goal_cost
    m = 0
    for i in range(st.heap + st.incons):
        key = hk[i] if i < st.heap else inc[i - st.heap]
        s = find(keys, key)
        if i < st.heap and hg[i] > g[s]:
            continue  # stale
        if g[s] + hv[s] >= best:
            continue
        f, gs = g[s] + w * hv[s], g[s]
        m = heap_push(hf, hg, hk, m, f, gs, key)  # in place: slot m is read (above) before it is written
    st.heap, st.incons = m, 0


@numba.njit(cache=True)
def lower_bound(keys, g, hv, hk, hg, inc, state):
    """A lower bound on the cost of every plan cheaper than the one in hand: min(goal_cost, g + h over the open
    list and the improved-after-expansion states).  Every cheaper plan's first state not yet expanded with
    its final cost is one of those, at its final cost, and h is admissible; no consistency is needed."""
    st = state[0]
    lb = st.goal_cost
    for i in range(st.heap + st.incons):
        key = hk[i] if i < st.heap else inc[i - st.heap]
        s = find(keys, key)
        if i < st.heap and hg[i] > g[s]:
            continue
        lb = min(lb, g[s] + hv[s])
    return lb
