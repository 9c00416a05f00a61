"""An experiment: maps x robots x planners x seeds, read from YAML (or the same structure as a dict) and checked.

    name: warehouse-cars
    time_limit: 2            # s per run
    runs: 3                  # seeds 0 .. runs-1 for every (problem, robot, planner)
    maps:
      - file: maps/warehouse.yaml
        problems: 5          # random start/goal pairs in the largest free region, seeded by the experiment's name
      - file: maps/Berlin_0_256.map
        cell_size: 0.5       # any option of maps.load
        scen: maps/Berlin_0_256.map.scen
        indices: [0, 10, 20]
      - file: maps/lot.yaml
        problems: [[[1.8, 8.0, 0.0], [15.85, 1.5, 1.5708]]]
    robots:
      - {name: car, model: reeds-shepp, turning_radius: 0.5, footprint: {type: box, length: 0.6, width: 0.4}}
    planners:
      - rrtconnect
      - {name: lattice-w1.5, planner: lattice, heuristic_weight: 1.5}
    execution: {runs: 5, noise: {wheel: 0.02, slip: 0.01}}   # optional: each plan followed in the simulation

Relative paths are from the experiment file's folder.  Every key is checked:
an unknown key or a bad value is an ExperimentError naming the file, the key
and the value.  Problems are made when the experiment is read, the same on
every machine: random pairs are drawn from a generator seeded by the
experiment's name and the map's place in the list.
"""

from __future__ import annotations

import math
import os
import zlib
from dataclasses import dataclass, field

import numpy as np

from wheelplan import maps
from wheelplan.execution import DEFAULT_NOISE, Noise
from wheelplan.execution.check import MAX_RUNS as MAX_CHECK_RUNS
from wheelplan.maps.collision import CollisionWorld
from wheelplan.planner import PlannerError, Problem, Robot
from wheelplan.planner.registry import ALIASES, PLANNERS
from wheelplan.planner.robot import footprint_from
from wheelplan.steering import SteeringError


class ExperimentError(ValueError):
    """A bad experiment: names the file, the key and what is wrong."""


TOP_KEYS = ("name", "time_limit", "runs", "maps", "robots", "planners", "execution")
#: the Problem options a planner entry may set, and their types
PLANNER_OPTIONS = {"heuristic_weight": float, "smooth": str, "shortcut": str, "headings": int,
                   "non_straight_penalty": float, "max_iterations": int, "time_limit": float, "step": float}
#: bounds on what one experiment may ask (its work is their product)
MAX_RUNS, MAX_PROBLEMS, MAX_TIME_LIMIT = 1000, 10_000, 3600.0


@dataclass(frozen=True)
class PlannerConfig:
    """A planner with its options, under the name the results use."""

    name: str
    planner: str
    options: dict = field(default_factory=dict)

    def settings(self) -> list[str]:
        """OMPL's "common properties" lines of the planner's configuration."""
        return [f"planner = {self.planner}"] + [f"{k} = {v}" for k, v in sorted(self.options.items())]


@dataclass(frozen=True)
class ExecutionSpec:
    """Each solved run's plan followed ``runs`` times in the simulation on its map (execution.check_execution),
    with ``noise``, at ``rate`` Hz."""

    runs: int = 5
    noise: Noise = DEFAULT_NOISE
    rate: float = 50.0


@dataclass
class MapEntry:
    """One map of the experiment: its file, its loaded Map, and its start/goal pairs."""

    file: str
    label: str
    map: maps.Map
    problems: list[tuple[tuple[float, float, float], tuple[float, float, float]]]
    #: maps.zones.SpeedZones of the entry's ``speed_zones`` mask, which the execution check's trajectories keep to
    speed_zones: object = None


@dataclass
class Experiment:
    name: str
    time_limit: float
    runs: int
    maps: list[MapEntry]
    robots: dict[str, Robot]
    planners: list[PlannerConfig]
    source: str = ""
    execution: ExecutionSpec | None = None

    def tasks(self) -> list[dict]:
        """Every run, in a fixed order: map, problem, robot, planner, seed; each with its key."""
        out = []
        for mi, m in enumerate(self.maps):
            for pi, (start, goal) in enumerate(m.problems):
                for rname in self.robots:
                    for pc in self.planners:
                        for seed in range(self.runs):
                            out.append({"key": f"{mi}/{pi}/{rname}/{pc.name}/{seed}", "map_index": mi,
                                        "map": m.label, "problem": pi, "robot": rname, "planner": pc.name,
                                        "seed": seed, "start": list(start), "goal": list(goal)})
        return out

    def problem(self, task: dict, m: maps.Map | None = None) -> Problem:
        """The planner.Problem of a task (on ``m``, the task's map where it travelled separately)."""
        pc = next(p for p in self.planners if p.name == task["planner"])
        opts = dict(pc.options)
        opts.setdefault("time_limit", self.time_limit)
        opts.pop("step", None)
        return Problem(self.maps[task["map_index"]].map if m is None else m, self.robots[task["robot"]],
                       tuple(task["start"]), tuple(task["goal"]), planner=pc.planner, seed=task["seed"], **opts)


def _err(where: str, msg: str) -> ExperimentError:
    return ExperimentError(f"{where}: {msg}")


def _number(value, where: str, lo: float, hi: float, integer: bool = False):
    ok = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok or not (lo <= value <= hi):
        kind = "an integer" if integer else "a number"
        raise _err(where, f"must be {kind} from {lo:g} to {hi:g}, got {value!r}")
    return value


def _pose(value, where: str) -> tuple[float, float, float]:
    if not (isinstance(value, (list, tuple)) and len(value) == 3
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)):
        raise _err(where, f"must be a pose [x m, y m, theta rad], got {value!r}")
    return tuple(float(v) for v in value)


def _keys(d: dict, allowed, where: str) -> None:
    extra = [k for k in d if k not in allowed]
    if extra:
        raise _err(where, f"unknown key {extra[0]!r} (the keys are {', '.join(allowed)})")


def random_problems(m: maps.Map, robots: dict[str, Robot], n: int, seed: int) -> list:
    """n start/goal pairs in the largest connected free region of the map, free for every robot's footprint and
    apart by a quarter of the region's smaller extent; the same for the same seed."""
    from scipy import ndimage

    from wheelplan.maps.convert import rasterize
    from wheelplan.planner.lattice.primitive_cache import POLYGON_RESOLUTION

    grid = m if m.is_grid else rasterize(m, POLYGON_RESOLUTION)
    labels, count = ndimage.label(~grid.occupied)
    if count == 0:
        raise ExperimentError(f"{m.source or 'map'}: no free cell to put a problem in")
    sizes = np.bincount(labels.ravel())[1:]
    cells = np.argwhere(labels == 1 + int(np.argmax(sizes)))
    (r0, c0), (r1, c1) = cells.min(axis=0), cells.max(axis=0) + 1
    apart = 0.25 * min(r1 - r0, c1 - c0) * grid.resolution
    worlds = [CollisionWorld(m, r.footprint) for r in robots.values()]
    rng = np.random.default_rng(seed)
    out, tries = [], 0
    while len(out) < n:
        tries += 1
        if tries > 200:
            raise ExperimentError(f"{m.source or 'map'}: found {len(out)} of {n} start/goal pairs free for every "
                                  "robot's footprint in the largest free region; is the region too small?")
        pick = cells[rng.integers(len(cells), size=512)]
        q = np.column_stack([grid.origin[0] + (pick[:, 1] + rng.uniform(0, 1, 512)) * grid.resolution,
                             grid.origin[1] + (pick[:, 0] + rng.uniform(0, 1, 512)) * grid.resolution,
                             rng.uniform(-math.pi, math.pi, 512)])
        free = np.ones(len(q), dtype=bool)
        for w in worlds:
            free &= w.are_free(q)
        q = q[free]
        for a, b in zip(q[0::2], q[1::2]):
            if len(out) < n and math.dist(a[:2], b[:2]) >= apart:
                out.append((tuple(map(float, a)), tuple(map(float, b))))
    return out


def load_experiment(source) -> Experiment:
    """An Experiment from a YAML file's path or from the same structure as a dict (relative paths then from the
    working folder); ExperimentError naming what is wrong."""
    if isinstance(source, (str, os.PathLike)):
        import yaml

        from wheelplan.maps.files import load_yaml

        path = os.fspath(source)
        try:
            with open(path) as f:
                doc = load_yaml(f.read(1_000_001))
        except OSError as e:
            raise ExperimentError(f"{path}: cannot read it ({e.strerror})") from None
        except yaml.YAMLError as e:
            raise ExperimentError(f"{path}: not valid YAML ({str(e).splitlines()[0]})") from None
        base, where = os.path.dirname(os.path.abspath(path)), path
    else:
        doc, base, where = source, os.getcwd(), "experiment"
    if not isinstance(doc, dict):
        raise _err(where, "must be a mapping with name, maps, robots and planners")
    _keys(doc, TOP_KEYS, where)
    for k in ("name", "maps", "robots", "planners"):
        if k not in doc:
            raise _err(where, f"needs {k!r}")
    name = doc["name"]
    if not (isinstance(name, str) and name.strip() and len(name) <= 128 and not any(c in name for c in "/;\n\\")):
        raise _err(f"{where}: name", f"must be a word or words without / ; or \\, at most 128 characters, got {name!r}")
    time_limit = float(_number(doc.get("time_limit", 1.0), f"{where}: time_limit", 1e-3, MAX_TIME_LIMIT))
    runs = _number(doc.get("runs", 1), f"{where}: runs", 1, MAX_RUNS, integer=True)
    robots = _robots(doc["robots"], f"{where}: robots")
    planners = _planners(doc["planners"], f"{where}: planners")
    if not isinstance(doc["maps"], list) or not doc["maps"]:
        raise _err(f"{where}: maps", "must be a non-empty list")
    entries = [_map(e, f"{where}: maps[{i}]", base, name, i, robots) for i, e in enumerate(doc["maps"])]
    seen: dict[str, int] = {}
    for e in entries:  # one label a map, in the results and the plots
        seen[e.label] = seen.get(e.label, 0) + 1
        if seen[e.label] > 1:
            e.label = f"{e.label}#{seen[e.label]}"
    execution = _execution(doc["execution"], f"{where}: execution") if "execution" in doc else None
    exp = Experiment(name.strip(), time_limit, runs, entries, robots, planners, where, execution)
    first = exp.tasks()[0]
    for pc in planners:  # each configuration's options on a real problem, before any run
        try:
            exp.problem({**first, "planner": pc.name})
        except (PlannerError, SteeringError) as e:
            raise _err(f"{where}: planners: {pc.name}", str(e)) from None
    return exp


def _execution(value, where: str) -> ExecutionSpec:
    if not isinstance(value, dict):
        raise _err(where, f"must be a mapping with runs, noise and rate, got {value!r}")
    _keys(value, ("runs", "noise", "rate"), where)
    runs = _number(value.get("runs", 5), f"{where}.runs", 1, MAX_CHECK_RUNS, integer=True)
    rate = float(_number(value.get("rate", 50.0), f"{where}.rate", 1.0, 1000.0))
    noise = value.get("noise", {"wheel": DEFAULT_NOISE.wheel, "slip": DEFAULT_NOISE.slip})
    if not isinstance(noise, dict):
        raise _err(f"{where}.noise", f"must be a mapping with wheel and slip, got {noise!r}")
    _keys(noise, ("wheel", "slip"), f"{where}.noise")
    given = {k: float(_number(noise[k], f"{where}.noise.{k}", 0.0, 1.0)) for k in ("wheel", "slip") if k in noise}
    return ExecutionSpec(runs, Noise(**given), rate)


def _robots(value, where: str) -> dict[str, Robot]:
    if not isinstance(value, list) or not value:
        raise _err(where, "must be a non-empty list")
    out = {}
    for i, r in enumerate(value):
        w = f"{where}[{i}]"
        if not isinstance(r, dict) or "model" not in r or "name" not in r:
            raise _err(w, "must be a mapping with name, model, its parameters and footprint")
        rname = r["name"]
        if not (isinstance(rname, str) and rname and len(rname) <= 64 and rname.replace("-", "").replace("_", "").isalnum()):
            raise _err(f"{w}.name", f"must be letters, digits, - and _ (at most 64), got {rname!r}")
        if rname in out:
            raise _err(f"{w}.name", f"{rname!r} names two robots")
        params = {k: v for k, v in r.items() if k not in ("name", "model", "footprint")}
        try:
            fp = footprint_from(r["footprint"]) if "footprint" in r else None
            out[rname] = Robot(r["model"], params, fp)
        except KeyError as e:
            raise _err(f"{w}.footprint", f"needs {e.args[0]!r}") from None
        except (PlannerError, SteeringError, TypeError, ValueError, AttributeError) as e:
            raise _err(w, str(e)) from None
    return out


def _planners(value, where: str) -> list[PlannerConfig]:
    if not isinstance(value, list) or not value:
        raise _err(where, "must be a non-empty list")
    known = {p.lower(): p for p in PLANNERS} | {a.lower(): a for a in ALIASES}
    out: list[PlannerConfig] = []
    for i, p in enumerate(value):
        w = f"{where}[{i}]"
        if isinstance(p, str):
            p = {"planner": p}
        if not isinstance(p, dict) or not isinstance(p.get("planner"), str):
            raise _err(w, f"must be a planner's name or a mapping with 'planner', got {p!r}")
        _keys(p, ("name", "planner", *PLANNER_OPTIONS), w)
        planner = known.get(p["planner"].lower())
        if planner is None:
            raise _err(f"{w}.planner", f"must be one of {', '.join(PLANNERS)}, got {p['planner']!r}")
        opts = {}
        for k, typ in PLANNER_OPTIONS.items():
            if k in p:
                v = p[k]
                if typ is str and not isinstance(v, str) or typ is int and (isinstance(v, bool) or not isinstance(v, int)) \
                        or typ is float and (isinstance(v, bool) or not isinstance(v, (int, float))):
                    raise _err(f"{w}.{k}", f"must be {'a word' if typ is str else 'a number'}, got {v!r}")
                opts[k] = v
        pname = p.get("name") or "-".join([planner] + [f"{k}{v}" for k, v in sorted(opts.items())])
        if not isinstance(pname, str) or not pname or any(c in pname for c in " ;/\n") or len(pname) > 64:
            raise _err(f"{w}.name", f"must be one word without ; or / (at most 64 characters), got {pname!r}")
        if any(c.name == pname for c in out):
            raise _err(f"{w}.name", f"{pname!r} names two planner configurations")
        out.append(PlannerConfig(pname, planner, opts))
    return out


def _map(e, where: str, base: str, name: str, index: int, robots: dict[str, Robot]) -> MapEntry:
    if not isinstance(e, dict) or not isinstance(e.get("file"), str):
        raise _err(where, "must be a mapping with 'file'")
    file = e["file"] if os.path.isabs(e["file"]) else os.path.join(base, e["file"])
    options = {k: v for k, v in e.items() if k not in ("file", "problems", "scen", "indices", "speed_zones")}
    if isinstance(options.get("keepout"), str) and not os.path.isabs(options["keepout"]):
        options["keepout"] = os.path.join(base, options["keepout"])  # a keepout mask, beside the experiment
    zones = None
    if "speed_zones" in e:
        from wheelplan.maps.zones import load_speed_mask

        if not isinstance(e["speed_zones"], str):
            raise _err(f"{where}.speed_zones", f"must be a speed mask's file, got {e['speed_zones']!r}")
        try:
            zones = load_speed_mask(e["speed_zones"] if os.path.isabs(e["speed_zones"])
                                    else os.path.join(base, e["speed_zones"]))
        except ValueError as err:
            raise _err(f"{where}.speed_zones", str(err)) from None
    try:
        m = maps.load(file, **options)
    except ValueError as err:
        raise _err(where, str(err)) from None
    has_problems, has_scen = "problems" in e, "scen" in e
    if has_problems == has_scen:
        raise _err(where, "needs exactly one of 'problems' (a count or start/goal pairs) and 'scen' (with 'indices')")
    if "indices" in e and not has_scen:
        raise _err(f"{where}.indices", "goes with 'scen'")
    if has_scen:
        sfile = e["scen"] if os.path.isabs(e["scen"]) else os.path.join(base, e["scen"])
        try:
            scen = maps.load_scen(sfile)
        except (OSError, ValueError) as err:
            raise _err(f"{where}.scen", str(err)) from None
        idx = e.get("indices")
        if not (isinstance(idx, list) and idx and all(isinstance(i, int) and not isinstance(i, bool) for i in idx)):
            raise _err(f"{where}.indices", f"must be a list of query numbers, got {idx!r}")
        bad = [i for i in idx if not 0 <= i < len(scen)]
        if bad:
            raise _err(f"{where}.indices", f"{bad[0]} is not a query of {e['scen']} (it has {len(scen)})")
        problems = [scen[i].poses(options.get("cell_size", 1.0)) for i in idx]
    elif isinstance(e["problems"], int) and not isinstance(e["problems"], bool):
        n = _number(e["problems"], f"{where}.problems", 1, MAX_PROBLEMS, integer=True)
        problems = random_problems(m, robots, n, zlib.crc32(f"{name}/{index}".encode()))
    elif isinstance(e["problems"], list) and e["problems"]:
        if len(e["problems"]) > MAX_PROBLEMS:
            raise _err(f"{where}.problems", f"at most {MAX_PROBLEMS} pairs")
        problems = []
        for j, pair in enumerate(e["problems"]):
            if not (isinstance(pair, list) and len(pair) == 2):
                raise _err(f"{where}.problems[{j}]", f"must be [start, goal], got {pair!r}")
            problems.append((_pose(pair[0], f"{where}.problems[{j}][0]"), _pose(pair[1], f"{where}.problems[{j}][1]")))
    else:
        raise _err(f"{where}.problems", f"must be a count or a list of [start, goal] pairs, got {e['problems']!r}")
    label = os.path.basename(e["file"]).replace(";", "_").replace(" ", "_")
    return MapEntry(e["file"], label, m, problems, zones)
