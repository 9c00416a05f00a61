"""A primitive set readied for one footprint: the arrays the lattice kernel reads, kept in memory and on disk.

Readying a generated set (its primitives' paths made from the steering
function, their swept cells loaded, the arrays built) takes milliseconds that
every plan would pay again; the arrays do not depend on the map or the goal,
only on the robot, the lattice and the footprint.  So a generated set's
arrays are kept on disk (WHEELPLAN_CACHE/lattice, next to the generated sets
and sweeps) and in this process (the last MEMO_SIZE of them), and a
primitive's exact path is made again from the steering function only when a
plan uses it.  A primitive file is read, and readied, for every plan, since
the user may change it between plans.
"""

from __future__ import annotations

import hashlib
import math
import os
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from wheelplan.maps import Map
from wheelplan.maps.convert import rasterize
from wheelplan.planner.errors import PlannerError
from wheelplan.planner.lattice.formats import load_primitives
from wheelplan.planner.lattice.primitives import (Primitive, PrimitiveSet, cache_dir, cache_key, cache_write, cached_primitives,
                                        lattice_headings, steered)
from wheelplan.planner.lattice.swept import SWEEP_VERSION, swept_cells

#: the grid of a polygon map, when no primitive file says otherwise (m)
POLYGON_RESOLUTION = 0.05
#: readied generated sets kept in this process
MEMO_SIZE = 8
_ARRAYS = ("hptr", "pstart", "pdx", "pdy", "pend", "pcost", "pturn", "pdir", "pbox", "sptr", "scells", "dptr",
           "dcells", "drad")
_MEMO: OrderedDict = OrderedDict()
_KEYS: dict = {}  # (model, parameters, resolution, headings, footprint key) -> the memo's key


@dataclass
class Lattice:
    """Primitives sorted by start heading, as arrays: primitive p moves (pdx[p], pdy[p]) cells from heading
    pstart[p] to pend[p] at cost pcost[p] (turning: pturn[p]; gear pdir[p], +1 forward, -1 back, 0 in
    place), sweeps the cells scells[sptr[p]:sptr[p + 1]] and lies within the discs of
    planner.lattice.swept; hptr[k]:hptr[k + 1] are heading k's primitives, pbox their swept cells' extent."""

    model: str
    resolution: float
    headings: np.ndarray
    hptr: np.ndarray
    pstart: np.ndarray
    pdx: np.ndarray
    pdy: np.ndarray
    pend: np.ndarray
    pcost: np.ndarray
    pturn: np.ndarray
    pdir: np.ndarray
    pbox: np.ndarray
    sptr: np.ndarray
    scells: np.ndarray
    dptr: np.ndarray
    dcells: np.ndarray
    drad: np.ndarray
    primitives: list | None = None  # the Primitive objects, when they were at hand
    sf: object = None  # else the steering function that makes them again, as asked
    made: dict = field(default_factory=dict)  # those made again, by index
    all_made: bool = False

    @property
    def n_headings(self) -> int:
        return len(self.headings)

    def heading_index(self, theta: float) -> int:
        """The index of the lattice heading nearest to ``theta`` (rad)."""
        return int(np.argmin(np.abs((self.headings - theta + math.pi) % (2 * math.pi) - math.pi)))

    def primitive(self, p: int) -> Primitive:
        """Primitive ``p`` with its exact path."""
        if self.primitives is not None:
            return self.primitives[p]
        if p not in self.made:
            self.made[p] = steered(self.sf, self.headings, self.resolution, int(self.pstart[p]), int(self.pend[p]),
                                   (int(self.pdx[p]), int(self.pdy[p])))
        return self.made[p]

    def make_all(self) -> None:
        """Make every primitive's exact path now (once), so that a plan finds them made."""
        if not self.all_made:
            for p in range(len(self.pstart)):
                self.primitive(p)
            self.all_made = True

    def costs(self, non_straight_penalty: float = 1.0) -> np.ndarray:
        """The primitives' costs with turning ones times ``non_straight_penalty``."""
        return np.where(self.pturn, self.pcost * non_straight_penalty, self.pcost)


def build_lattice(ps: PrimitiveSet, footprint) -> Lattice:
    """The kernel's arrays for ``ps`` and ``footprint``."""
    order = sorted(ps.primitives, key=lambda p: p.start)
    ptr, cells, dptr, dcells, drad = swept_cells(PrimitiveSet(ps.model, ps.resolution, ps.headings, order), footprint)
    starts = np.array([p.start for p in order], np.int64)
    hptr = np.searchsorted(starts, np.arange(ps.n_headings + 1), side="left").astype(np.int64)
    box = np.zeros((len(order), 4), np.int64)
    for i, (a, b) in enumerate(zip(ptr[:-1], ptr[1:])):
        if b > a:
            box[i] = (*cells[a:b].min(axis=0), *cells[a:b].max(axis=0))
    return Lattice(ps.model, float(ps.resolution), np.asarray(ps.headings, dtype=np.float64), hptr, starts,
                   np.array([p.cells[0] for p in order], np.int64), np.array([p.cells[1] for p in order], np.int64),
                   np.array([p.end for p in order], np.int64), np.array([p.cost for p in order]),
                   np.array([p.turning for p in order], dtype=bool), np.array([p.path.gear for p in order], np.int64),
                   box, ptr, cells, dptr, dcells, drad, primitives=order)


def grid_resolution(problem) -> float:
    """The lattice's cell size: the grid map's own, else POLYGON_RESOLUTION."""
    return problem.map.resolution if problem.map.is_grid else POLYGON_RESOLUTION


def lattice_grid(problem, res: float) -> Map:
    """The grid the lattice searches: the map itself, or a polygon map rasterised at ``res``."""
    m = problem.map
    if m.is_grid:
        if not math.isclose(m.resolution, res, rel_tol=1e-6):
            raise PlannerError(f"the primitives' grid resolution {res:g} m is not the map's {m.resolution:g} m")
        return m
    return rasterize(m, res)


def problem_primitives(problem) -> PrimitiveSet:
    """The problem's primitives: its file, or a generated set for its robot at the map's resolution."""
    if problem.primitives:
        return load_primitives(problem.primitives, problem.robot)
    return cached_primitives(problem.robot, grid_resolution(problem), problem.headings)


def problem_lattice(problem, make: bool = True) -> Lattice | None:
    """The problem's primitives readied for its footprint (see the module text); with ``make`` False, only
    a generated set readied before (in this process or on disk), else None."""
    if problem.primitives:
        return build_lattice(problem_primitives(problem), problem.robot.footprint) if make else None
    return robot_lattice(problem.robot, grid_resolution(problem), problem.headings, make)


def robot_lattice(robot, res: float, headings: int = 16, make: bool = True) -> Lattice | None:
    """The set generated for ``robot`` on ``res`` m cells with ``headings`` headings, readied for the robot's
    footprint: kept in this process and on disk, made (with the set, if need be) when ``make``, else None
    when it is not kept."""
    fast = (robot.model, tuple(sorted((k, repr(v)) for k, v in robot.params.items())), round(float(res), 12),
            int(headings), robot.footprint.key())
    key = _KEYS.get(fast)
    if key is None:  # the set's own key holds the generator's version
        h = hashlib.sha256(repr((cache_key(robot, res, headings), SWEEP_VERSION)).encode())
        h.update(robot.footprint.key())
        key = h.hexdigest()[:24]
        if len(_KEYS) >= 64 * MEMO_SIZE:
            _KEYS.clear()
        _KEYS[fast] = key
    lat = _MEMO.get(key)
    if lat is None:
        path = os.path.join(cache_dir(), "lattice", key + ".npz")
        try:
            with np.load(path) as z:
                arrays = {n: z[n] for n in _ARRAYS}
            lat = Lattice(robot.model, float(res), lattice_headings(headings), **arrays, sf=robot.steering)
        except (OSError, ValueError, KeyError):
            if not make:
                return None
            lat = build_lattice(cached_primitives(robot, res, headings), robot.footprint)
            cache_write(path, lambda tmp: np.savez(tmp, **{n: getattr(lat, n) for n in _ARRAYS}))
        _MEMO[key] = lat
        while len(_MEMO) > MEMO_SIZE:
            _MEMO.popitem(last=False)
    _MEMO.move_to_end(key)
    return lat
