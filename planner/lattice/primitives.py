"""Motion primitives: exact steering paths between lattice states, generated for any robot model.

A lattice state is a grid cell centre and one of ``n`` headings (world frame).
A primitive starts at the centre of a cell with heading index ``start`` and
ends ``cells = (dx, dy)`` cells away (x along columns, y along rows) with
heading index ``end``; its ``path`` starts at (0, 0, headings[start]) in metres.
Translating it by a whole number of cells puts it anywhere on the grid, so a
plan made of primitives is an exact steering path, not an approximation.

Generated sets (:func:`generate`) hold, per start heading, the moves a model
can make, each the steering function's own optimal path to its end state:
- every model: the shortest straight along the heading that ends on a cell
  centre (at least MIN_STRAIGHT cells long); reversing models the same backwards;
- cars: for each turn of 1 .. MAX_TURN headings left and right, the cheapest
  path to any cell that turns one way only (no wiggle, no gear change), forward,
  and backward too for Reeds-Shepp;
- diff drive: spins in place to the neighbouring headings;
- omni: sideways and diagonal translations and spins in place.
Pruning (:func:`prune`) then drops a primitive that another primitive, or a
pair of them end to end, nearly reproduces: the same end heading, an end
within PRUNE_CELLS cells, at no more than PRUNE_COST times its cost.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass, field

import numpy as np

from wheelplan.planner.errors import PlannerError
from wheelplan.steering import Path, SteeringFunction
from wheelplan.steering.base import wrap_angle
from wheelplan.steering.path import Segment

#: shortest straight primitive, in cells
MIN_STRAIGHT = 3.0
#: the largest turn of a car primitive, in headings either way
MAX_TURN = 2
#: pruning: an end this close (cells) at this cost ratio counts as reproduced
PRUNE_CELLS = 1.0
PRUNE_COST = 1.05
#: bump when generation changes, so cached sets are made anew
GENERATOR_VERSION = 1


def lattice_headings(n: int) -> np.ndarray:
    """(n,) heading angles (rad, in [0, 2 pi)) of a lattice with ``n`` headings.

    16 headings are nav2's: the directions of the cell vectors (1, 0), (2, 1),
    (1, 1), (1, 2), ... so that straight moves end on cell centres.  Any other
    multiple of 4 is spaced evenly (8 and 4 are cell-aligned too).
    """
    if not isinstance(n, (int, np.integer)) or n < 4 or n % 4:
        raise PlannerError(f"the number of headings must be a multiple of 4 (>= 4), got {n!r}")
    if n == 16:
        q = [0.0, math.atan2(1, 2), math.pi / 4, math.atan2(2, 1)]
        return np.array([a + k * math.pi / 2 for k in range(4) for a in q])
    return np.arange(n) * (2 * math.pi / n)


def heading_vector(theta: float, limit: int = 4) -> tuple[int, int]:
    """The smallest integer cell vector (a, b) pointing along ``theta`` (rad), within 1e-9 rad,
    or the nearest with components up to ``limit`` when none is exact."""
    best, err = (1, 0), math.inf
    for a in range(-limit, limit + 1):
        for b in range(-limit, limit + 1):
            if (a, b) == (0, 0) or math.gcd(abs(a), abs(b)) != 1:
                continue
            e = abs(wrap_angle(math.atan2(b, a) - theta))
            if e < err - 1e-12:
                best, err = (a, b), e
    return best


@dataclass(frozen=True)
class Primitive:
    """One move from the centre of a cell: heading ``start`` -> heading ``end``, ``cells`` (dx, dy) away.

    path: the exact motion from (0, 0, headings[start]) (m, rad); cost: its
    steering cost times ``cost_factor`` (SBPL's additional action cost);
    direction: +1 forward, -1 reverse, 0 in place; turning: it changes heading.
    """

    start: int
    end: int
    cells: tuple[int, int]
    path: Path
    cost_factor: float = 1.0
    poses: tuple | None = None  # an imported primitive's own poses (K, 3), which an export writes back

    @property
    def cost(self) -> float:
        return self.path.cost * self.cost_factor

    @property
    def direction(self) -> int:
        dirs = {s.direction for s in self.path.segments if s.length > 1e-12}
        return 0 if not dirs else (dirs.pop() if len(dirs) == 1 else 2)

    @property
    def turning(self) -> bool:
        return any(abs(s.angle) > 1e-12 for s in self.path.segments)


@dataclass
class PrimitiveSet:
    """Primitives for one robot on one lattice: ``resolution`` (m per cell), ``headings`` (rad)."""

    model: str
    resolution: float
    headings: np.ndarray
    primitives: list[Primitive]
    params: dict = field(default_factory=dict)
    source: str = "generated"

    @property
    def n_headings(self) -> int:
        return len(self.headings)

    def heading_index(self, theta: float) -> int:
        """The index of the lattice heading nearest to ``theta`` (rad)."""
        d = np.abs((self.headings - theta + math.pi) % (2 * math.pi) - math.pi)
        return int(np.argmin(d))

    def origin_pose(self, k: int) -> tuple[float, float, float]:
        return (0.0, 0.0, wrap_angle(float(self.headings[k])))

    def end_pose(self, p: Primitive) -> tuple[float, float, float]:
        """The exact lattice end of ``p`` relative to its start cell centre (m, m, rad)."""
        return (p.cells[0] * self.resolution, p.cells[1] * self.resolution, wrap_angle(float(self.headings[p.end])))

    def from_heading(self, k: int) -> list[Primitive]:
        return [p for p in self.primitives if p.start == k]


def steered(sf: SteeringFunction, headings: np.ndarray, resolution: float, start: int, end: int,
            cells: tuple[int, int], cost_factor: float = 1.0) -> Primitive:
    """The primitive that is the steering function's own optimal path from heading ``start`` to the state
    ``cells`` away at heading ``end``."""
    path = sf.path((0.0, 0.0, headings[start]), (cells[0] * resolution, cells[1] * resolution, headings[end]))
    return Primitive(start, end, (int(cells[0]), int(cells[1])), path, cost_factor)


def _monotone_single_gear(path: Path, gear: int) -> bool:
    """The path drives in one gear only and turns one way only (its turning adds up to its heading change)."""
    segs = [s for s in path.segments if s.length > 1e-12 or abs(s.angle) > 1e-12]
    if not segs or any(s.direction != gear for s in segs if s.length > 1e-12):
        return False
    turn = sum(abs(s.angle) for s in segs)
    net = abs(wrap_angle(path.end[2] - path.start[2]))
    return turn <= net + 1e-9


def _straight_multiple(vec: tuple[int, int]) -> int:
    return max(1, math.ceil(MIN_STRAIGHT / math.hypot(*vec) - 1e-9))


def _rotate(d: tuple[int, int], quarter: int) -> tuple[int, int]:
    x, y = d
    for _ in range(quarter % 4):
        x, y = -y, x
    return (x, y)


def _car_turn(sf: SteeringFunction, res: float, th0: float, th1: float, gear: int, reach: int) -> tuple[int, int] | None:
    """The cell (dx, dy) of the cheapest one-way, one-gear path from heading th0 to th1, within ``reach`` cells."""
    ax = np.arange(-reach, reach + 1)
    gx, gy = np.meshgrid(ax, ax)
    cells = np.column_stack([gx.ravel(), gy.ravel()])
    c, s = math.cos(th0), math.sin(th0)
    ahead = gear * (cells[:, 0] * c + cells[:, 1] * s) > 0
    cells = cells[ahead]
    goals = np.column_stack([cells * res, np.full(len(cells), wrap_angle(th1))])
    cost = sf.distance_many(np.array([0.0, 0.0, wrap_angle(th0)]), goals)
    for i in np.argsort(cost, kind="stable")[:400]:
        if _monotone_single_gear(sf.path((0.0, 0.0, th0), goals[i]), gear):
            return (int(cells[i, 0]), int(cells[i, 1]))
    return None


def _moves(sf: SteeringFunction, res: float, headings: np.ndarray, k: int) -> list[tuple[tuple[int, int], int]]:
    """(cells, end heading) targets of the moves from heading k, before pruning: straight ahead (and back, for
    a robot that reverses); a car's turns into the neighbouring headings, in each of its gears; a robot that
    turns in place, its spins; an omnidirectional one, its sideways and diagonal moves."""
    n = len(headings)
    th = float(headings[k])
    u = heading_vector(th)
    m = _straight_multiple(u)
    out = [((m * u[0], m * u[1]), k)]
    if sf.reverses:
        out.append(((-m * u[0], -m * u[1]), k))
    if sf.turning_radius > 0:
        reach = max(4, math.ceil(3.0 * sf.turning_radius / res) + 2)
        gears = (1, -1) if sf.reverses else (1,)
        for gear in gears:
            for dk in range(1, MAX_TURN + 1):
                for sign in (1, -1):
                    k1 = (k + sign * dk) % n
                    d = _car_turn(sf, res, th, float(headings[k1]), gear, reach)
                    if d is not None:
                        out.append((d, k1))
    else:
        out += [((0, 0), (k + 1) % n), ((0, 0), (k - 1) % n)]
    if sf.holonomic:
        v = (-u[1], u[0])
        for a, b in ((0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)):
            out.append(((m * (a * u[0] + b * v[0]), m * (a * u[1] + b * v[1])), k))
    return out


def generate(robot, resolution: float, n_headings: int = 16) -> PrimitiveSet:
    """A pruned primitive set for ``robot`` (planner.Robot) on a lattice of ``resolution`` m and ``n_headings``."""
    if not (isinstance(resolution, (int, float)) and math.isfinite(resolution) and resolution > 0):
        raise PlannerError(f"the lattice resolution must be > 0 m, got {resolution!r}")
    headings = lattice_headings(n_headings)
    sf = robot.steering
    quarter = n_headings // 4
    prims = []
    for k in range(quarter):  # the other quadrants are exact quarter-turn rotations of these
        for cells, k1 in _moves(sf, resolution, headings, k):
            for q in range(4):
                prims.append(steered(sf, headings, resolution, k + q * quarter, (k1 + q * quarter) % n_headings,
                                     _rotate(cells, q)))
    out = PrimitiveSet(robot.model, float(resolution), headings, prims, dict(robot.params))
    return prune(out)


def _close(a: tuple[int, int], b: tuple[int, int]) -> bool:
    return math.hypot(a[0] - b[0], a[1] - b[1]) <= PRUNE_CELLS + 1e-9


def prune(ps: PrimitiveSet) -> PrimitiveSet:
    """``ps`` without the primitives another one, or a pair end to end, nearly reproduces (see the module text).

    Cheaper primitives are considered first, so of two near-duplicates the cheaper stays.
    """
    order = sorted(ps.primitives, key=lambda p: (p.start, p.cost))
    kept: list[Primitive] = []
    seen: set = set()
    for p in order:
        key = (p.start, p.end, p.cells)
        if key in seen:
            continue
        rep = False
        for q in kept:
            if q.start != p.start:
                continue
            if q.end == p.end and _close(q.cells, p.cells) and q.cost <= PRUNE_COST * p.cost:
                rep = True
                break
            for r in kept:
                if r.start == q.end and r.end == p.end and q.cost + r.cost <= PRUNE_COST * p.cost and \
                        _close((q.cells[0] + r.cells[0], q.cells[1] + r.cells[1]), p.cells) and \
                        q.direction == r.direction == p.direction:
                    rep = True
                    break
            if rep:
                break
        if not rep:
            kept.append(p)
            seen.add(key)
    return PrimitiveSet(ps.model, ps.resolution, ps.headings, kept, ps.params, ps.source)


def cache_dir() -> str:
    """Where generated sets and sweeps are kept: WHEELPLAN_CACHE, default ~/.cache/wheelplan."""
    return os.environ.get("WHEELPLAN_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "wheelplan")


def cache_key(robot, resolution: float, n_headings: int) -> str:
    """A file name for the set of these parameters (the model's parameters, the lattice, the generator)."""
    spec = {"model": robot.model, "params": {k: robot.params[k] for k in sorted(robot.params)},
            "resolution": round(float(resolution), 12), "headings": int(n_headings), "version": GENERATOR_VERSION}
    return hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()).hexdigest()[:20]


def cached_primitives(robot, resolution: float, n_headings: int = 16) -> PrimitiveSet:
    """:func:`generate`, kept on disk (WHEELPLAN_CACHE, default ~/.cache/wheelplan) by its parameters.

    The file keeps the moves only; their exact paths are made anew from the
    steering function on loading, which takes milliseconds.
    """
    path = os.path.join(cache_dir(), "primitives", cache_key(robot, resolution, n_headings) + ".json")
    headings = lattice_headings(n_headings)
    try:
        with open(path) as f:
            moves = json.load(f)["moves"]
        sf = robot.steering
        prims = [steered(sf, headings, resolution, s, e, (dx, dy)) for s, e, dx, dy in moves]
        return PrimitiveSet(robot.model, float(resolution), headings, prims, dict(robot.params), "cache")
    except (OSError, ValueError, KeyError, TypeError):
        pass
    ps = generate(robot, resolution, n_headings)

    def write(tmp):
        with open(tmp, "w") as f:
            json.dump({"moves": [[p.start, p.end, p.cells[0], p.cells[1]] for p in ps.primitives]}, f)

    cache_write(path, write)
    return ps


def cache_write(path: str, write) -> None:
    """``write(tmp)`` a cache file, then move it to ``path`` at once (concurrent planners never read half a file);
    a cache that cannot be written only costs the work again next time."""
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        root, ext = os.path.splitext(path)
        tmp = f"{root}.{os.getpid()}.tmp{ext}"  # the extension kept: numpy's savez would append one
        write(tmp)
        os.replace(tmp, path)
    except OSError:
        pass


def placed(path: Path, dx: float, dy: float) -> Path:
    """``path`` translated by (dx, dy) metres: the same motion from another cell."""
    segs = tuple(Segment(s.kind, s.direction, s.length, s.angle, s.duration,
                         (s.start[0] + dx, s.start[1] + dy, s.start[2]), (s.end[0] + dx, s.end[1] + dy, s.end[2]), s.twist)
                 for s in path.segments)
    return Path(segs, path.cost, path.word, (path.start[0] + dx, path.start[1] + dy, path.start[2]),
                (path.end[0] + dx, path.end[1] + dy, path.end[2]))
