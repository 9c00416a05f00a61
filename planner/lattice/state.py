"""The lattice search's state: the layout of the arrays the compiled search keeps it in, and its return codes.

A search's whole state lives in arrays (wheelplan.planner.lattice.search
makes them), so that each call of the compiled search carries on where the
last one stopped: the integer counters ``I`` and the floats ``F`` are indexed
by the names here.
"""

from __future__ import annotations

import math

INF = math.inf

#: what the search returns when it stops: the open list is empty; no open state can improve on the goal; it
#: yields to the clock; it asks for an analytic expansion to be tried; its state table or open list must grow;
#: the iteration limit; the state cap
EMPTY, DONE, YIELD, REQUEST, GROW_TABLE, GROW_HEAP, LIMIT, CAP = range(8)
#: I[...]: the open list's size, the states stored, the states expanded, expansions since the last analytic
#: expansion, the goal's key, the key whose analytic expansion is asked for, the grid search's open cells,
#: the iteration limit, the state cap, whether the goal was reached by analytic expansion (1) or a lattice
#: state (0), the grid search's pops, its current bucket, the start's block (x, y), the steering-cost table's
#: entries logged
(I_HEAP, I_STATES, I_EXPANDED, I_SINCE, I_GOAL_KEY, I_REQ_KEY, I_HEAP2, I_LIMIT, I_CAP, I_GOAL_KIND, I_POPS2,
 I_CUR2, I_SX2, I_SY2, I_FILLED) = range(15)
I_SIZE = 15
#: F[...]: the goal's cost, the heuristic weight, the analytic expansions' ratio, the asked state's cost
F_GOAL_COST, F_WEIGHT, F_RATIO, F_REQ_G = range(4)
F_SIZE = 4
