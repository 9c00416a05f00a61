"""The state-lattice planner (``lattice``; ``lattice-anytime`` is another name for it): set-up, the search
loop, the plan.

The start pose is joined to the lattice by exact steering paths to the
nearest lattice states; the search (planner.lattice.kernel) runs ARA*
(Likhachev, Gordon and Thrun 2003) over the lattice: weighted A* with the
weights of ANYTIME_WEIGHTS, one search reused from iteration to iteration
(a state expanded once an iteration; those improved after their expansion
reopened in the next), each plan pruning what cannot beat it.  Every so
often, more often nearer the goal, it asks for an analytic expansion: the
steering path from the state it expanded straight to the exact goal, taken
when it is collision-free by the exact check.  A lattice state within the
goal tolerance ends a plan too (planner.pipeline then tries to join it to the
exact goal).  Each plan's bound is proven, not assumed: its cost over a lower
bound on every cheaper plan over the lattice and analytic expansions (the open
states' g + h).  The search ends when that bound reaches 1 (optimal) or the
``heuristic_weight`` asked for, when nothing is left open, or at the limit,
the budget or the state cap, with the best plan found (no plan: TIMEOUT).
"""

from __future__ import annotations

import dataclasses
import math
import mmap
import time
import weakref
from collections.abc import Sequence

import numpy as np

from wheelplan.maps import Map
from wheelplan.maps.collision import clearance_field
from wheelplan.planner.context import Context, Found
from wheelplan.planner.lattice import heuristic as H
from wheelplan.planner.lattice import kernel as K
from wheelplan.planner.lattice import open_list as Q
from wheelplan.planner.lattice import state as S
from wheelplan.planner.lattice.primitive_cache import Lattice, lattice_grid, problem_lattice
from wheelplan.planner.lattice.primitives import placed
from wheelplan.maps.refusal import SampledRefusal
from wheelplan.planner.outcome import Outcome
from wheelplan.planner.termination import Termination

#: the anytime search's weights, iteration after iteration (ARA*'s epsilons): a first plan as fast as a strongly
#: weighted search finds one, then each iteration at the next weight below both the last and the proven bound
#: (measured in docs/benchmarks.md: 10 finds the first plan about twice as fast as 3 on large maps, at the same
#: cost at the limit).  The steps below 1.2 are there for large maps, where a first plan's proven bound is often
#: under 1.2 and a search at 1 does not end in the limit: with them the warehouse's car plans at 5 s came to a
#: geometric mean 0.15 % cheaper (docs/lattice.md)
ANYTIME_WEIGHTS = (10.0, 5.0, 3.0, 2.0, 1.5, 1.2, 1.15, 1.1, 1.07, 1.05, 1.03, 1.02, 1.01, 1.0)
#: the first iteration's weight (with heuristic_weight w > 1 too, when w is below it: its plan prunes the rest)
GREEDY_WEIGHT = ANYTIME_WEIGHTS[0]
#: a step the clock cannot stop (_Search.unstoppable) is not begun when the time left is less than this many times
#: the last such step's time, scaled to its size
UNSTOPPABLE_MARGIN = 2.0
#: expansions between looks at the clock
CHUNK = 2048
#: analytic expansion every (grid cells to the goal) / RATIO expansions, every one within RATIO cells
ANALYTIC_RATIO = 3.5
#: default cap on stored lattice states: the table takes at most 88 bytes a state (44 a slot, half full),
#: the open list at most 24 bytes an entry, HEAP_PER_STATE entries a state, and the improved states' list 8
#: bytes an entry: 2 M states, under 400 MB
MAX_STATES = 2_000_000
HEAP_PER_STATE = 4
_INITIAL_TABLE = 1 << 12  # grown as needed: a fresh page costs a fault, and most searches are short
#: a start near obstacles: joined to at most START_EDGES of the START_TRIES cheapest lattice states around it
START_EDGES, START_TRIES = 8, 300
#: candidate start states whose edges are refused (by sampled poses) in one compiled call
JOIN_CHUNK = 32
#: the steering-cost heuristic is kept for every state of lattices up to LUT_CAP states (4 bytes
#: each), else for a window of that many about the goal
LUT_CAP = 16_000_000
#: the grid heuristic's blocks are at most the inscribed radius / H2_BLOCK to a side: on large maps the grid
#: search is most of a first plan's work (a block half the size made the first plan on a 4-million-cell
#: map twice as slow, at the same cost at the limit; docs/benchmarks.md)
H2_BLOCK = 1.0
#: the last search's arrays, made zero again, for the next one of the same sizes (a warm worker plans job after
#: job, and fresh zeroed pages cost a fault each where a search first touches them); at most one set is kept
_SPARE: dict = {}


_h2_cell = H.h2_cell.py_func  # from Python, plain arithmetic: no compiled call's start-up in a fresh fork


def zero_pages(n: int, dtype) -> np.ndarray:
    """n zeros on fresh pages of their own: the system zeroes a page when it is first touched, so an array
    a search touches sparsely costs only what it touches (np.zeros may reuse, and so clear, freed memory)."""
    dtype = np.dtype(dtype)
    return np.frombuffer(mmap.mmap(-1, max(n, 1) * dtype.itemsize), dtype=dtype)[:n]


def _arrays(n2: int, nlut: int) -> tuple:
    """A search's zeroed arrays: the grid search's d2 and seen2 (n2 each) and its open list's pool
    (heuristic.pool_size), the steering-cost table (nlut entries, rounded up to whole heuristic.LUT_PAGE pages)
    and the marks of its pages written: the last search's if it had these sizes (:meth:`_Search.release`),
    else fresh pages (the pool's and the table's are touched only as far as they are used)."""
    npages = -(-nlut // H.LUT_PAGE)
    kit = _SPARE.pop((n2, npages * H.LUT_PAGE), None)
    if kit is None:
        kit = (zero_pages(n2, np.int32), zero_pages(H.pool_size(n2), np.int32), zero_pages(n2, np.int32),
               zero_pages(npages * H.LUT_PAGE, np.float32), np.zeros(npages, np.uint8))
    return kit


def h2_scale(res: float, inscribed_radius: float) -> int:
    """Lattice cells to a side of the grid heuristic's blocks (planner.lattice.kernel): as many as fit
    H2_BLOCK times in the footprint's inscribed radius, at least 1."""
    return max(1, int(inscribed_radius / (H2_BLOCK * res) + 1e-9))


#: the lattice grids made for each collision world, by (resolution, block size): they live as long as the world
#: (the worker pool keeps its last few worlds, and forks inherit them with their grids)
_GRIDS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def grids(problem, world, res: float) -> tuple[Map, np.ndarray, np.ndarray, np.ndarray, int, int]:
    """The lattice's grid (the map, or the polygon map rasterised at ``res``), its occupancy, its clearance
    field (m, a lower bound from any point of a cell; inf where the map has no obstacle: no bound), the
    grid heuristic's blocks (flat, with the blocked border of kernel.h2_cell: open where some point has the
    footprint's inscribed radius of clearance), their number to a row, and the cells to a block's side.
    Made once per collision world, resolution and block size (:func:`h2_scale`)."""

    s2 = h2_scale(res, world.footprint.inscribed_radius)

    def make():
        grid = lattice_grid(problem, res)
        own = world.distance_field if grid is problem.map else None  # grid maps: the world has it already
        field = own if own is not None else clearance_field(grid)
        centre = field + math.sqrt(2.0) * res  # centre-to-nearest-occupied-centre distance
        ny, nx = grid.occupied.shape
        ny2, nx2 = -(-ny // s2), -(-nx // s2)
        open_cells = np.zeros((ny2 * s2, nx2 * s2), dtype=bool)
        open_cells[:ny, :nx] = centre + res / math.sqrt(2.0) >= world.footprint.inscribed_radius
        free2 = np.zeros((ny2 + 2, nx2 + 2), dtype=bool)
        free2[1:-1, 1:-1] = open_cells.reshape(ny2, s2, nx2, s2).any(axis=(1, 3))
        return (grid, np.ascontiguousarray(grid.occupied), np.ascontiguousarray(field, dtype=np.float64),
                free2.ravel(), nx2, s2)

    kept = _GRIDS.setdefault(world, {})
    key = (res, s2)
    if key not in kept:
        kept[key] = make()
    return kept[key]


class _Search:
    """One problem's kernel arrays and the loop that drives them."""

    def __init__(self, problem, ctx, lat: Lattice):
        self.problem, self.ctx, self.lat = problem, ctx, lat
        sf = ctx.sf
        self.res = lat.resolution
        grid, self.occ, self.clear, self.free2, self.nx2, self.block = grids(problem, ctx.world, lat.resolution)
        self.ny, self.nx = grid.occupied.shape
        self.ox, self.oy = grid.origin
        self.H = lat.n_headings
        self.headings = (lat.headings + math.pi) % (2 * math.pi) - math.pi
        self.pcost = lat.costs(problem.non_straight_penalty)
        self.G = 2 if sf.gear_change_penalty > 0 else 1
        self.gear_penalty = sf.gear_change_penalty
        self.slack = 2.0 * math.sqrt(2.0) * self.res * self.block
        self.unit = sf.cost_per_metre()
        if self.nx * self.ny * self.H <= LUT_CAP:
            self.win = -1  # one entry per lattice state
            nlut = self.nx * self.ny * self.H
        else:
            self.win = int((math.sqrt(LUT_CAP / self.H) - 1) // 2)
            nlut = (2 * self.win + 1) ** 2 * self.H
        self.d2, self.pool2, self.seen2, self.lut, self.pages = _arrays(len(self.free2), nlut)
        self.head2 = np.empty(H.H2_RING + 1, np.int32)
        self.state = S.new_state()  # the search's counters (planner.lattice.state)
        goal = problem.goal
        self.goal = np.array(goal, dtype=np.float64)
        self.gcx = int(math.floor((goal[0] - self.ox) / self.res))
        self.gcy = int(math.floor((goal[1] - self.oy) / self.res))
        q = problem.start
        self.scx, self.scy = int(math.floor((q[0] - self.ox) / self.res)), int(math.floor((q[1] - self.oy) / self.res))
        self.s2 = self._h2(self.scx, self.scy)
        H.h2_init(self.free2, self.d2, self.pool2, self.seen2, self.head2, self.state, self._h2(self.gcx, self.gcy),
                  self.s2, self.nx2)
        # the cheap refusal of colliding start edges and analytic expansions (grid maps only)
        self.refusal = SampledRefusal(sf, ctx.world)
        # the model's compiled kernels: its code and parameters (wheelplan.steering.compiled)
        self.code, self.kp = sf.kernel_code, sf.kernel_params()
        self.cap = int(problem.max_states or MAX_STATES)
        self.limit = int(ctx.term.max_iterations) if ctx.term.max_iterations else 2 ** 62  # the expansions budget
        self.start_paths: list = []  # the start edges' paths, by edge index (None until asked)
        self.seed_edges: list = []  # (key, cost, heuristic) of each start edge, None once it failed the exact check
        self.verified: list = []  # each start edge's exact check: None until a plan takes it
        self.ringed = False
        self.analytic: dict = {}
        self.expanded = 0
        self.rates: dict = {}  # seconds per element of the last step of each kind the clock cannot stop
        self.lb = 0.0  # the largest lower bound on the lattice optimum found so far (bound())

    def _h2(self, ix: int, iy: int) -> int:
        # the grid search's index of the lattice cell nearest to column ix, row iy
        return _h2_cell(min(max(ix, 0), self.nx - 1), min(max(iy, 0), self.ny - 1), self.nx2, self.block)

    # --- states and poses
    def key(self, ix: int, iy: int, k: int, gear: int = 0) -> int:
        return ((iy * self.nx + ix) * self.H + k) * self.G + gear

    def pose(self, key: int) -> tuple[float, float, float]:
        k = (key // self.G) % self.H
        cell = key // (self.G * self.H)
        iy, ix = divmod(cell, self.nx)
        return (self.ox + (ix + 0.5) * self.res, self.oy + (iy + 0.5) * self.res, float(self.headings[k]))

    def h_of(self, ix: int, iy: int) -> float:
        d = self._dist2(_h2_cell(ix, iy, self.nx2, self.block))
        return math.inf if d == math.inf else max(0.0, d / H.OCTILE - self.slack) * self.unit

    def _dist2(self, c: int) -> float:
        return H.h2_query(self.free2, self.nx2, self.res * self.block, self.d2, self.pool2, self.seen2, self.head2,
                          self.state, c)

    def heuristic(self, key: int) -> float:
        """The search's heuristic of lattice state ``key`` (a lower bound on its cost to the goal)."""
        k = (key // self.G) % self.H
        iy, ix = divmod(key // (self.G * self.H), self.nx)
        return float(H.state_h(ix, iy, k, self.nx, self.H, self.res, self.ox, self.oy, self.headings, self.free2,
                               self.nx2, self.block, self.d2, self.pool2, self.seen2, self.head2, self.state, self.slack, self.unit,
                               self.code, self.kp, self.goal, self.win, self.lut, self.pages, self.gcx, self.gcy, np.zeros(5),
                               np.zeros(5), np.zeros(5), np.zeros(4, dtype=np.bool_), np.zeros(4)))

    def start_edges(self) -> str:
        """Steering paths from the exact start to lattice states near it; why not, if there are none.

        First the states of the start's cell and its neighbours at the nearest
        headings; when none of those paths is free (a start close to an
        obstacle), the cheapest free ones among the states within a turning
        radius (and a couple of cells), up to START_EDGES of them.  Here a path
        is refused when sampled poses along it collide; the exact check is
        left for the one edge a plan takes (:meth:`first_leg_free`).
        """
        cx, cy = self.scx, self.scy
        k0 = self.lat.heading_index(self.problem.start[2])
        near = [self.key(ix, iy, (k0 + dk) % self.H) for iy in range(cy - 1, cy + 2) for ix in range(cx - 1, cx + 2)
                for dk in (-1, 0, 1) if 0 <= ix < self.nx and 0 <= iy < self.ny]
        self._join(near, len(near))
        if not self._seeded():
            self._ring()
        if self._seeded():
            return ""
        return self.unreachable() or "no collision-free steering path joins the start to any of the lattice states around it"

    def _ring(self) -> None:
        sf, world = self.ctx.sf, self.ctx.world
        cx, cy = self.scx, self.scy
        self.ringed = True
        reach = 2 + (math.ceil(sf.turning_radius / self.res) if sf.turning_radius > 0
                     else 2)
        ring = np.array([self.key(ix, iy, k) for iy in range(max(cy - reach, 0), min(cy + reach + 1, self.ny))
                         for ix in range(max(cx - reach, 0), min(cx + reach + 1, self.nx)) for k in range(self.H)])
        poses = np.array([self.pose(int(k)) for k in ring])
        free = world.are_free(poses)
        ring, poses = ring[free], poses[free]
        cost = sf.distance_many(np.array(self.problem.start), poses) if len(ring) else np.zeros(0)
        self._join([int(k) for k in ring[np.argsort(cost, kind="stable")][:START_TRIES]], START_EDGES)

    def start_path(self, e: int):
        """Start edge ``e``'s steering path."""
        if self.start_paths[e] is None:
            self.start_paths[e] = self.ctx.sf.path(self.problem.start, self.pose(self.seed_edges[e][0]))
        return self.start_paths[e]

    def _seeded(self) -> bool:
        return any(e is not None for e in self.seed_edges)

    def first_leg_free(self) -> bool:
        """Whether the best plan's start edge passes the exact check (checked once an edge); an edge that
        fails it is taken out of the lattice (and, if it was the last, the farther start states put in)."""
        e = -int(Q.chain(self.keys, self.par, self.prim, int(self.state["goal_key"][0]))[1][-1]) - 1
        if self.verified[e] is None:
            self.ctx.stats.motion_checks += 1
            self.verified[e] = self.ctx.world.path_free(self.start_path(e))
            if not self.verified[e]:
                self.seed_edges[e] = None
                if not self._seeded() and not self.ringed:
                    self._ring()
        return self.verified[e]

    def unreachable(self) -> str:
        """Why the goal cannot be reached, if the grid heuristic has proved it (its search ended short of the start)."""
        while self.state["heap2"][0] > 0 and self.seen2[self.s2] != H.SETTLED:
            self._dist2(self.s2)
        if self._dist2(self.s2) == math.inf:
            return (f"the goal cannot be reached: no corridor wide enough for the footprint's inscribed radius "
                    f"({self.problem.robot.footprint.inscribed_radius:.3g} m) joins the start to it")
        return ""

    def _join(self, keys, wanted: int) -> None:
        """Start edges to the first ``wanted`` of the lattice states ``keys`` that the sampled refusal passes
        and the grid heuristic does not prove cut off from the goal (taken a chunk at a time, in order)."""
        sf, q = self.ctx.sf, self.problem.start
        keys = [int(k) for k in keys]
        joined = 0
        h_cell: dict = {}
        for lo in range(0, len(keys), JOIN_CHUNK):
            chunk = keys[lo:lo + JOIN_CHUNK]
            poses = np.array([self.pose(k) for k in chunk])
            refused = self.refusal.refused(q, poses)
            take = []
            for i, key0 in enumerate(chunk):
                if refused[i]:
                    continue
                cell = key0 // (self.G * self.H)
                if cell not in h_cell:
                    h_cell[cell] = self.h_of(cell % self.nx, cell // self.nx)
                if h_cell[cell] < math.inf:
                    take.append(i)
                    if joined + len(take) >= wanted:
                        break
            if not take:
                continue
            if self.G == 2:  # the gear the edge ends in is part of the state
                paths = [sf.path(q, poses[i]) for i in take]
                costs = [p.cost for p in paths]
            else:
                paths = [None] * len(take)  # made when a plan takes the edge
                costs = sf.distance_many(np.array(q, dtype=np.float64), poses[take]).tolist()
            for i, path, cost in zip(take, paths, costs):
                key0 = chunk[i]
                gear = 1 if path is not None and path.gear < 0 else 0
                self.start_paths.append(path)
                self.seed_edges.append((key0 + gear, float(cost), h_cell[key0 // (self.G * self.H)]))
                self.verified.append(None)
            joined += len(take)
            if joined >= wanted:
                return

    def fresh(self, weight: float, goal_cost: float) -> None:
        """A new search table and open list, holding the start edges' states (again, after a start edge failed
        its exact check: the states it reached are dropped with the rest)."""
        n = _INITIAL_TABLE
        self.keys = np.full(n, -1, np.int64)
        self.g = np.empty(n)
        self.par = np.empty(n, np.int64)
        self.prim = np.empty(n, np.int64)
        self.hv = np.empty(n)
        self.ep = np.empty(n, np.int64)
        self.hf, self.hg, self.hk = np.empty(n), np.empty(n), np.empty(n, np.int64)
        self.inc = np.empty(n, np.int64)
        st = self.state
        st["heap"], st["states"], st["since"], st["incons"], st["epoch"] = 0, 0, 0, 0, 1
        st["expanded"], st["limit"], st["cap"] = self.expanded, self.limit, self.cap
        st["goal_cost"], st["weight"], st["ratio"] = goal_cost, weight, ANALYTIC_RATIO
        live = [(e, *edge) for e, edge in enumerate(self.seed_edges) if edge is not None]
        Q.seed(self.keys, self.g, self.par, self.prim, self.hv, self.ep, self.hf, self.hg, self.hk, self.state,
               np.array([x[1] for x in live], np.int64), np.array([x[2] for x in live], np.float64),
               np.array([x[3] for x in live], np.float64), np.array([x[0] for x in live], np.int64))

    def reweight(self, weight: float) -> None:
        """The next iteration, with ``weight``: what is open and what improved after its expansion, reopened."""
        st = self.state
        while len(self.hf) < int(st["heap"][0] + st["incons"][0]) + 1:
            self.grow_heap()
        st["weight"] = weight
        st["epoch"] += 1
        Q.reopen(self.keys, self.g, self.hv, self.hf, self.hg, self.hk, self.inc, self.state)

    def unstoppable(self, kind: str, size: int, term: Termination, step) -> bool:
        """Run ``step`` (a table's rehash, the open list's or the improved states' growth, the open list's
        reopening or its scan for a lower bound: each one's time grows with ``size`` and no clock stops), unless
        the last step of its kind, scaled to ``size``, says it would end past ``term``'s deadline (False: then the
        search ends there, with its best plan).  In a planning worker's fork such a step took up to 36 ms on
        maze512, the pages it writes being the fork's first copies."""
        rate = self.rates.get(kind)
        if rate is not None and term.left() < UNSTOPPABLE_MARGIN * rate * size:
            return False
        t0 = time.perf_counter()
        step()
        self.rates[kind] = (time.perf_counter() - t0) / max(size, 1)
        return True

    def open_states(self) -> int:
        """States open or improved after their expansion (0: the search has nothing left to look at)."""
        return int(self.state["heap"][0] + self.state["incons"][0])

    def bound(self, term: Termination) -> float:
        """The plan in hand's proven bound: its cost over a lower bound on any cheaper plan's (1: optimal over
        the lattice and the analytic expansions; inf: no plan).  The lower bound is the largest of those the
        search has found (each one bounds the optimum, which a start edge dropped only raises); a new one is
        looked for over the open list unless ``term`` says that scan, which no clock stops, would end past its
        deadline (on the warehouse's open lists one took up to 18 ms)."""
        cost = float(self.state["goal_cost"][0])
        if cost == math.inf:
            return math.inf
        self.unstoppable("bound", self.open_states(), term, self._lower_bound)
        return max(1.0, cost / self.lb) if self.lb > 0 else math.inf

    def _lower_bound(self) -> None:
        self.lb = max(self.lb, Q.lower_bound(self.keys, self.g, self.hv, self.hk, self.hg, self.inc, self.state))

    def grow_table(self) -> None:
        n = 2 * len(self.keys)
        new = (np.full(n, -1, np.int64), np.empty(n), np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n),
               np.empty(n, np.int64))
        Q.rehash(self.keys, self.g, self.par, self.prim, self.hv, self.ep, *new)
        self.keys, self.g, self.par, self.prim, self.hv, self.ep = new

    def grow_heap(self) -> None:
        n = 2 * len(self.hf)
        for name, dt in (("hf", np.float64), ("hg", np.float64), ("hk", np.int64)):
            a = np.empty(n, dt)
            a[:len(getattr(self, name))] = getattr(self, name)
            setattr(self, name, a)

    def grow_incons(self) -> None:
        a = np.empty(2 * len(self.inc), np.int64)
        a[:len(self.inc)] = self.inc
        self.inc = a

    def step(self, analytic: bool) -> int:
        L = self.lat
        return K.run(self.keys, self.g, self.par, self.prim, self.hv, self.ep, self.hf, self.hg, self.hk, self.inc,
                     self.state,
                     self.occ, self.clear, self.nx, self.ny, self.H, self.G, self.res, self.ox, self.oy, self.headings,
                     L.hptr, L.pdx, L.pdy, L.pend, self.pcost, L.pdir, L.pbox, L.sptr, L.scells, L.dptr, L.dcells, L.drad,
                     self.gear_penalty, self.free2, self.nx2, self.block, self.d2, self.pool2, self.seen2, self.head2,
                     self.slack, self.unit, self.code, self.kp, self.goal,
                     self.problem.goal_tolerance[0], self.problem.goal_tolerance[1],
                     self.win, self.lut, self.pages, self.gcx, self.gcy, CHUNK, analytic,
                     *self.refusal.kernel_args())

    def try_analytic(self) -> None:
        key = int(self.state["req_key"][0])
        g = self.state["req_g"][0]
        sf, world = self.ctx.sf, self.ctx.world
        path = sf.path(self.pose(key), self.problem.goal)
        if g + path.cost < self.state["goal_cost"][0] - 1e-12:
            self.ctx.stats.motion_checks += 1
            if world.path_free(path):
                self.state["goal_cost"][0] = g + path.cost
                self.state["goal_key"][0] = key
                self.state["goal_kind"][0] = 1
                self.analytic[key] = path

    def iterate(self, term: Termination, on_plan, analytic: bool = True) -> tuple[Outcome, str] | None:
        """Run the current iteration to its end or until ``on_plan()`` (called whenever the kernel stops) says
        to stop (None), or until ``term`` or a limit stops it: (TIMEOUT or CANCELLED, what stopped it)."""
        while True:
            stop = term.stop()  # before the first step too: a set-up that took the whole limit leaves no search
            if stop is not None:
                return stop, "ran out of time" if stop == Outcome.TIMEOUT else "cancelled"
            code = self.step(analytic)
            self.expanded = int(self.state["expanded"][0])
            if code == S.REQUEST:
                self.try_analytic()
            if on_plan():
                return None
            if code == S.GROW_TABLE:
                if not self.unstoppable("table", 2 * len(self.keys), term, self.grow_table):
                    return Outcome.TIMEOUT, "ran out of time"
            elif code == S.GROW_INCONS:
                if not self.unstoppable("incons", 2 * len(self.inc), term, self.grow_incons):
                    return Outcome.TIMEOUT, "ran out of time"
            elif code == S.GROW_HEAP:
                if len(self.hf) >= HEAP_PER_STATE * self.cap:
                    return Outcome.TIMEOUT, (f"stopped at the open list's cap of {len(self.hf)} entries "
                                             f"({HEAP_PER_STATE} x max_states)")
                if not self.unstoppable("heap", 2 * len(self.hf), term, self.grow_heap):
                    return Outcome.TIMEOUT, "ran out of time"
            elif code == S.LIMIT:
                return Outcome.TIMEOUT, f"stopped at the limit of {self.limit} expansions"
            elif code == S.CAP:
                return Outcome.TIMEOUT, f"stopped at the cap of {self.cap} lattice states (max_states)"
            if code in (S.DONE, S.EMPTY):
                return None

    def release(self) -> None:
        """Hand this search's arrays on to the next search of the same sizes, made zero again (the grid
        search's states, and the pages of the steering-cost table it wrote): a fresh page costs a fault where a
        search first touches it, which made maze512's first plans twice as slow (docs/lattice.md, Memory),
        while zeroing the pages written costs at most a memset of the table (under 1.1 ms there)."""
        written = np.flatnonzero(self.pages)
        self.lut.reshape(-1, H.LUT_PAGE)[written] = 0.0
        self.pages[written] = 0
        self.seen2[:] = H.UNSEEN  # d2 and pool2 are read only where seen2 says a cell was seen
        _SPARE.clear()
        _SPARE[(len(self.seen2), len(self.lut))] = (self.d2, self.pool2, self.seen2, self.lut, self.pages)

    def plan(self) -> tuple:
        """The plan in hand, as the lattice's keys and primitives (Q.chain's, goal first) and the analytic
        expansion's path at its end (None if it ends at a lattice state): what :meth:`legs` makes it of, kept
        small, since the table's parents change as the search goes on."""
        key = int(self.state["goal_key"][0])
        keys, prims = Q.chain(self.keys, self.par, self.prim, key)
        return keys, prims, self.analytic.get(key) if self.state["goal_kind"][0] == 1 else None

    def legs(self, plan: tuple) -> tuple[list, "PlacedLegs"]:
        """A plan of :meth:`plan`'s: its states (start first) and the exact path of each leg."""
        keys, prims, tail = plan
        states = [self.pose(int(k)) for k in keys[::-1]]
        legs = PlacedLegs(self.lat, self.start_path(-int(prims[-1]) - 1))
        for i in range(len(keys) - 2, -1, -1):  # from the state after the start edge's
            px, py, _ = states[len(keys) - 2 - i]
            legs.place(int(prims[i]), px, py)
        states.insert(0, self.problem.start)
        if tail is not None:
            states.append(self.problem.goal)
            legs.append(tail)
        return states, legs


class PlacedLegs(Sequence):
    """A lattice plan's legs: the start edge's path, each primitive's exact path placed at its state, and
    any appended (the analytic expansion's).  A primitive's path is placed only when first asked for, since
    the shortcut replaces most of them unseen; ``costs`` knows them all before."""

    def __init__(self, lat: Lattice, first):
        self._lat = lat
        self._items: list = [first]  # a Path, or (primitive, x, y) until asked for
        self.costs: list[float] = [first.cost]

    def place(self, p: int, x: float, y: float) -> None:
        self._items.append((p, x, y))
        self.costs.append(self._lat.primitive(p).path.cost)

    def append(self, path) -> None:
        self._items.append(path)
        self.costs.append(path.cost)

    def __len__(self) -> int:
        return len(self._items)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        item = self._items[i]
        if isinstance(item, tuple):
            p, x, y = item
            item = self._items[i] = placed(self._lat.primitive(p).path, x, y)
        return item


def search(problem, ctx: Context, first: bool = False) -> Found:
    """The lattice planner's search (wheelplan.planner.context); ``first``: end with the first plan found
    (the subdivision planner's reference)."""
    t0 = time.perf_counter()
    lat = problem_lattice(problem)
    readied = time.perf_counter() - t0  # seconds: a robot's first plan generates its primitives and sweeps
    s = _Search(problem, ctx, lat)
    try:
        return _searched(s, problem, ctx, readied, first)
    finally:
        s.release()


def next_weight(weight: float, bound: float, target: float) -> float:
    """ARA*'s next weight: the largest of ANYTIME_WEIGHTS below both the last one and the bound the plan in hand
    has been proven to meet, never below ``target`` (1, or the fixed weight asked for)."""
    below = [w for w in ANYTIME_WEIGHTS if target <= w < min(weight, bound) - 1e-9]
    return max(below) if below else target


def _searched(s: _Search, problem, ctx: Context, readied: float, first: bool = False) -> Found:
    """:func:`search` once its set-up is made (``readied``: seconds the primitives took): ARA* from
    GREEDY_WEIGHT down to the target weight, each iteration reusing the last's states, until the plan in hand
    is proven within the target's bound, nothing is left open, or the limit comes (then the best plan found)."""
    why = s.start_edges()
    if why:
        return Found.none(Outcome.NO_VALID_PATH, why)
    term = dataclasses.replace(ctx.term, deadline=time.perf_counter() + ctx.search_budget())
    target = problem.heuristic_weight  # 1: until proven optimal; w > 1: until proven within w
    best: list = []  # [cost, plan] once the search holds a plan whose start edge passed the exact check
    earlier: list = []  # the plans it replaced, oldest first
    profile = ctx.stats.improvements

    def on_plan() -> bool:
        while s.state["goal_cost"][0] < (best[0] if best else math.inf) - 1e-12:
            if s.first_leg_free():
                if best:
                    earlier.append(best[1])
                best[:] = [float(s.state["goal_cost"][0]), s.plan()]
                profile.append({"time": time.perf_counter() - ctx.started, "cost": best[0], "bound": s.bound(term)})
                return first
            s.fresh(float(s.state["weight"][0]), best[0] if best else math.inf)  # without that start edge
        return False

    weight = max(GREEDY_WEIGHT, target)
    s.fresh(weight, math.inf)
    while True:
        stopped = s.iterate(term, on_plan)
        if stopped or s.open_states() == 0 or first and best:
            break
        bound = s.bound(term)
        if bound <= target + 1e-9:
            break
        weight = next_weight(weight, bound, target)
        if not s.unstoppable("reopen", s.open_states(), term, lambda: s.reweight(weight)):
            stopped = Outcome.TIMEOUT, "ran out of time"
            break
    ctx.stats.states = int(s.state["states"][0])
    ctx.stats.expansions = s.expanded
    if not best:
        if stopped:
            setup = []  # what of the limit went before the search, where it was much of it
            if ctx.stats.setup_time > 0.1 * problem.time_limit:
                setup.append(f"building the collision world of this map and footprint took {ctx.stats.setup_time:.2g} s "
                             "of the limit (the planning workers keep it for the next plans)")
            if readied > 0.1 * problem.time_limit:
                setup.append(f"generating this robot's primitives and their swept cells took {readied:.2g} s of the "
                             "limit (they are kept for its next plans)")
            took = f" ({'; '.join(setup)})" if setup else ""
            return Found.none(stopped[0], f"{problem.planner} found no path: {stopped[1]} after {s.expanded} "
                                          f"expansions{took}")
        # the search ran to its end: the lattice holds no path (the grid bound may say why)
        return Found.none(Outcome.NO_VALID_PATH, s.unreachable() or f"{problem.planner} found no path: the lattice "
                          f"holds none from the start to the goal ({s.expanded} expansions)")
    if stopped and stopped[0] == Outcome.CANCELLED:
        return Found.none(*stopped)
    ctx.stats.suboptimality_bound = 1.0 if s.open_states() == 0 else s.bound(term)
    states, legs = s.legs(best[1])
    return Found(states, legs, alternatives=[s.legs(p) for p in earlier[::-1]])


def preload(problem, world) -> None:
    """Make what every plan of this robot on this map would make again: the robot's readied primitives
    (generated, with their swept cells, when they are not on disk: a new robot's or footprint's), all their
    exact paths, and the lattice's grids.  planner.pool_server's workers call this as they build a job's
    world, before they tell the client it is built, and keep what it makes: so a generating that outlasts
    the plan's limit goes on for the next plans, as the world's building does.  A primitive file is read
    by each plan itself (the user may change it between plans)."""
    if problem.primitives:
        return
    lat = problem_lattice(problem)
    lat.make_all()
    grids(problem, world, lat.resolution)
