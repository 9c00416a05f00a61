"""The lattice search's state: one record the compiled search keeps its counters in, and its return codes.

A search's whole state lives in arrays (wheelplan.planner.lattice.search
makes them), so that each call of the compiled search carries on where the
last one stopped; its scalars are the fields of one record (:data:`STATE`,
an array of one: the compiled code reads and writes ``state[0].heap`` and
so on, Python ``state["heap"][0]``).
"""

from __future__ import annotations

import math

import numpy as np

INF = math.inf

#: what the search returns when it stops: the open list is empty; no open state can improve on the goal; it
#: yields to the clock; it asks for an analytic expansion to be tried; its state table or open list must grow;
#: the iteration limit; the state cap; the list of states improved after their expansion must grow
EMPTY, DONE, YIELD, REQUEST, GROW_TABLE, GROW_HEAP, LIMIT, CAP, GROW_INCONS = range(9)

STATE = np.dtype([
    ("heap", np.int64),  # entries in the open list
    ("states", np.int64),  # states stored
    ("expanded", np.int64),  # states expanded
    ("since", np.int64),  # expansions since the last analytic expansion
    ("goal_key", np.int64),  # the best plan's last state
    ("req_key", np.int64),  # the state whose analytic expansion is asked for
    ("heap2", np.int64),  # the grid search's open-list entries (those of cells settled since too)
    ("limit", np.int64),  # the iteration limit
    ("cap", np.int64),  # the state cap
    ("goal_kind", np.int64),  # 1: the best plan ends by analytic expansion; 0: at a lattice state
    ("pops2", np.int64),  # the grid search's pops since it last yielded
    ("cur2", np.int64),  # the grid search's current bucket
    ("top2", np.int64),  # the grid search's pool entries used
    ("sx2", np.int64),  # the start's block, x
    ("sy2", np.int64),  # and y
    ("epoch", np.int64),  # the anytime search's iteration (ARA*'s): a state expanded in it is closed
    ("incons", np.int64),  # states improved after their expansion in this iteration (ARA*'s INCONS)
    ("goal_cost", np.float64),  # the best plan's cost (inf: none yet)
    ("weight", np.float64),  # the heuristic weight of this iteration
    ("ratio", np.float64),  # the analytic expansions' spacing (cells to go per expansion)
    ("req_g", np.float64),  # the cost of the state whose analytic expansion is asked for
])


def new_state() -> np.ndarray:
    """A zeroed search state: an array of one :data:`STATE` record."""
    return np.zeros(1, STATE)
