"""An experiment's results in OMPL's benchmark formats, a summary table and plots.

- ``<experiment>-<robot>.log``: one OMPL benchmark log per robot (the grammar
  ``ompl_benchmark_statistics`` reads: its parser is ``ompl/_benchmark_statistics.py``).
  Each planner configuration is an OMPL planner; every (map, problem, seed) is
  one of its runs, with ``map``, ``problem`` and ``seed`` among the run
  properties.  The anytime planners' plans on the way are progress properties
  (``time``, ``best cost``, ``bound``).
- ``results.db``: those logs read by OMPL's own parser (``readBenchmarkLog``),
  so it has exactly the tables and columns ``ompl_benchmark_statistics``
  makes (experiments, plannerConfigs, enums, runs, progress) and Planner Arena
  reads.
- ``plots/``: success rate, planning-time and cost box plots per planner and
  map, and the anytime planners' cost over time, as PNG and SVG.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import platform
import socket
import statistics
import time

from wheelplan import __version__
from wheelplan.batch.experiment import Experiment
from wheelplan.planner import Outcome

DB_FILE = "results.db"
STATUS = [o.value for o in Outcome]
#: run properties: (OMPL's name, type, the runs.jsonl field); the first seven are those OMPL's Benchmark writes
RUN_PROPERTIES = [
    ("time", "REAL", "time"), ("solved", "BOOLEAN", "solved"), ("approximate solution", "BOOLEAN", "approximate"),
    ("status", "ENUM", "outcome"), ("solution length", "REAL", "length"), ("solution clearance", "REAL", "clearance"),
    ("solution smoothness", "REAL", "smoothness"), ("graph states", "INTEGER", "states"),
    ("cost", "REAL", "cost"), ("cusps", "INTEGER", "cusps"), ("solution duration", "REAL", "duration"),
    ("max curvature", "REAL", "max_curvature"), ("normalized curvature", "REAL", "normalized_curvature"),
    ("aol", "REAL", "aol"), ("mean clearance", "REAL", "mean_clearance"), ("wall time", "REAL", "wall_time"),
    ("collision checks", "INTEGER", "collision_checks"), ("expansions", "INTEGER", "expansions"),
    ("suboptimality bound", "REAL", "suboptimality_bound"), ("attempts", "INTEGER", "attempts"),
    ("map", "VARCHAR(128)", "map"), ("problem", "INTEGER", "problem"), ("seed", "INTEGER", "seed"),
    # the experiment's `execution`: the plan followed in the simulation (nan where it was not)
    ("execution share", "REAL", "execution_share"), ("execution clearance", "REAL", "execution_clearance"),
    ("execution error", "REAL", "execution_error"),
]
PROGRESS_PROPERTIES = [("time", "REAL", "time"), ("best cost", "REAL", "cost"), ("bound", "REAL", "bound")]


def _value(row: dict, field: str, kind: str) -> str:
    v = row.get(field)
    if field == "outcome":
        return str(STATUS.index(v))
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "nan"
    if kind == "BOOLEAN":
        return "1" if v else "0"
    return str(v).replace(";", ",").replace("\n", " ")


def log_name(exp: Experiment, robot: str) -> str:
    """The OMPL experiment name of one robot's runs (its log file's name without .log)."""
    return f"{exp.name.replace(' ', '_')}-{robot}"


def log_text(exp: Experiment, robot: str, rows: list[dict], total_time: float) -> str:
    """The OMPL benchmark log of one robot's runs."""
    cpu = platform.processor() or platform.machine()
    lines = [f"wheelplan version {__version__}", f"Experiment {log_name(exp, robot)}",
             f"Running on {socket.gethostname() or 'localhost'}",
             f"Starting at {time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime())}", "<<<|",
             f"wheelplan experiment {exp.name}: robot {robot} ({exp.robots[robot].describe()}); maps "
             + ", ".join(f"{m.label} ({len(m.problems)} problems)" for m in exp.maps), "|>>>", "<<<|",
             f"{cpu}, {os.cpu_count()} cores", "|>>>", "0 is the random seed",
             f"{exp.time_limit} seconds per run", "0 MB per run",
             f"{sum(len(m.problems) for m in exp.maps) * exp.runs} runs per planner",
             f"{total_time:.3f} seconds spent to collect the data", "1 enum types",
             "status|" + "|".join(STATUS), f"{len(exp.planners)} planners"]
    for pc in exp.planners:
        mine = [r for r in rows if r["robot"] == robot and r["planner"] == pc.name]
        mine.sort(key=lambda r: (r["map_index"], r["problem"], r["seed"]))
        lines.append(pc.name)
        settings = pc.settings()
        lines.append(f"{len(settings)} common properties")
        lines += settings
        lines.append(f"{len(RUN_PROPERTIES)} properties for each run")
        lines += [f"{name} {kind}" for name, kind, _ in RUN_PROPERTIES]
        lines.append(f"{len(mine)} runs")
        lines += ["".join(_value(r, f, k) + "; " for _, k, f in RUN_PROPERTIES) for r in mine]
        if any(r.get("improvements") for r in mine):
            lines.append(f"{len(PROGRESS_PROPERTIES)} progress properties for each run")
            lines += [f"{name} {kind}" for name, kind, _ in PROGRESS_PROPERTIES]
            lines.append(f"{len(mine)} runs")
            for r in mine:
                samples = {}
                for p in r.get("improvements") or []:  # OMPL's progress table keys a run's samples by time
                    samples.setdefault(round(p["time"], 9), p)
                lines.append("".join(",".join(_value(p, f, k) for _, k, f in PROGRESS_PROPERTIES) + ",;"
                                     for p in samples.values()))
        lines.append(".")
    return "\n".join(lines) + "\n"


def write_outputs(exp: Experiment, rows: list[dict], out: str, total_time: float) -> None:
    """The logs, results.db (by OMPL's parser, from the logs) and the plots, made anew from ``rows``."""
    from ompl._benchmark_statistics import readBenchmarkLog

    logs = []
    for robot in exp.robots:
        path = os.path.join(out, f"{log_name(exp, robot)}.log")
        with open(path, "w") as f:
            f.write(log_text(exp, robot, rows, total_time))
        logs.append(path)
    db = os.path.join(out, DB_FILE)
    if os.path.exists(db):
        os.remove(db)
    with contextlib.redirect_stdout(io.StringIO()):  # it prints a line a file and a planner
        readBenchmarkLog(db, logs, False)
    from wheelplan.batch.plots import save_plots

    save_plots(exp, rows, os.path.join(out, "plots"))


def summary(rows: list[dict]) -> list[dict]:
    """Per map, robot and planner: runs, success rate, median and p95 planning time (s), median cost, and the
    median over its solved runs of cost / the least cost any planner found on the same problem and robot."""
    def problem(r):
        return r["map_index"], r["problem"], r["robot"]

    best: dict[tuple, float] = {}
    for r in rows:
        if r["solved"] and r["cost"] is not None:
            best[problem(r)] = min(best.get(problem(r), math.inf), r["cost"])
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["map"], r["robot"], r["planner"]), []).append(r)
    out = []
    for (m, robot, planner), rs in groups.items():
        times = sorted(r["time"] for r in rs)
        solved = [r for r in rs if r["solved"] and r["cost"] is not None]
        ratios = [r["cost"] / best[problem(r)] for r in solved if best[problem(r)] > 0]
        out.append({"map": m, "robot": robot, "planner": planner, "runs": len(rs),
                    "success": len(solved) / len(rs), "crashed": sum(r["outcome"] == "crashed" for r in rs),
                    "time_median": statistics.median(times), "time_p95": times[min(len(times) - 1, math.ceil(0.95 * len(times)) - 1)],
                    "cost_median": statistics.median([r["cost"] for r in solved]) if solved else None,
                    "cost_ratio_median": statistics.median(ratios) if ratios else None,
                    **executions(rs)})
    return out


def executions(rs: list[dict]) -> dict:
    """Over a group's followed plans (the experiment's ``execution``): the share of runs that touched nothing,
    and the worst clearance (m); None where no plan was followed."""
    followed = [r for r in rs if r.get("execution_free") is not None]
    if not followed:
        return {"execution_share": None, "execution_clearance": None}
    return {"execution_share": sum(r["execution_free"] for r in followed) / sum(r["execution_runs"] for r in followed),
            "execution_clearance": min(r["execution_clearance"] for r in followed)}


def print_summary(rows: list[dict], console=None) -> None:
    """The summary as one rich table."""
    from rich.console import Console
    from rich.table import Table

    t = Table(title="wheelplan bench", show_lines=False)
    groups = summary(rows)
    followed = any(s["execution_share"] is not None for s in groups)
    for col in ("map", "robot", "planner", "runs", "success", "time median s", "time p95 s", "cost median",
                "cost / best") + (("executed free", "worst clearance m") if followed else ()):
        t.add_column(col, justify="left" if col in ("map", "robot", "planner") else "right")
    for s in groups:
        cells = [s["map"], s["robot"], s["planner"], str(s["runs"]),
                 f"{s['success']:.2f}" + (f" ({s['crashed']} crashed)" if s["crashed"] else ""),
                 f"{s['time_median']:.3f}", f"{s['time_p95']:.3f}",
                 "-" if s["cost_median"] is None else f"{s['cost_median']:.3f}",
                 "-" if s["cost_ratio_median"] is None else f"{s['cost_ratio_median']:.3f}"]
        if followed:
            cells += ["-" if s["execution_share"] is None else f"{s['execution_share']:.2f}",
                      "-" if s["execution_clearance"] is None else f"{s['execution_clearance']:.3f}"]
        t.add_row(*cells)
    (console or Console()).print(t)
