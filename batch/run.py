"""Running an experiment on an executor, resumably, into runs.jsonl; then OMPL's log and database, and plots.

Executors:

- ``local`` (the default): the runs go through ``planner.solve``, the worker
  pool every plan of this project uses (an OMPL plan in a fork of its own, the
  others in warm workers; a crash is that run's CRASHED outcome, an overrun is
  killed), ``workers`` at a time.
- ``dask-local``: a ``dask.distributed`` LocalCluster of ``workers`` processes,
  one thread each (OMPL holds the GIL).
- ``tcp://HOST:PORT``: an existing Dask scheduler.  Each map travels to
  the workers once, in a worker plugin (a worker that joins later, or that
  its nanny starts again, gets it too); a run plans in its Dask worker's own
  planning workers (``planner.dask_pool``, the service's way to a cluster
  too), so a crash is that run's CRASHED outcome and no Dask worker goes
  down with it, whatever the scheduler's settings.  A Dask worker that dies
  of something else (out of memory, killed) takes its run with it: CRASHED
  once the scheduler gives up on it (``allowed-failures``, which our
  LocalCluster sets to 0, with ``worker-saturation`` 1.0 so that a worker
  holds one run at a time).

A run that crashed is tried once more, on every executor.  Each finished
run is one line of ``runs.jsonl``, written and flushed as it finishes; the same
command on the same folder skips the runs already there, so after Ctrl-C, a
kill or a crash it completes only what is missing.  The tasks, their problems
and seeds are the same everywhere (experiment.py).
"""

from __future__ import annotations

import json
import os
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from typing import Callable

from wheelplan.batch.experiment import Experiment, ExperimentError, load_experiment
from wheelplan.planner import Outcome, Result

RUNS_FILE = "runs.jsonl"
EXPERIMENT_FILE = "experiment.json"


def record(exp: Experiment, task: dict, result: Result, attempts: int, keep_path: bool) -> dict:
    """One run's line of runs.jsonl: the task, its outcome and figures (SI units)."""
    m, st, path = result.metrics or {}, result.stats, result.path

    def num(v):
        return None if v is None or (isinstance(v, float) and (v != v or v in (float("inf"), float("-inf")))) else v

    row = {**task, "experiment": exp.name, "outcome": result.status.value, "reason": result.reason,
           "solved": result.status == Outcome.EXACT, "approximate": result.status == Outcome.APPROXIMATE,
           "time": st.planning_time, "wall_time": st.wall_time,
           "cost": None if path is None else path.cost, "length": None if path is None else path.length,
           "duration": None if path is None else path.duration, "cusps": None if path is None else path.cusps,
           "clearance": num(m.get("min_clearance")), "mean_clearance": num(m.get("mean_clearance")),
           "smoothness": num(m.get("smoothness")), "max_curvature": num(m.get("max_curvature")),
           "normalized_curvature": num(m.get("normalized_curvature")), "aol": num(m.get("aol")),
           "states": st.states, "collision_checks": st.collision_checks, "expansions": st.expansions,
           "suboptimality_bound": st.suboptimality_bound, "improvements": [dict(p) for p in st.improvements],
           "attempts": attempts}
    if keep_path:
        from wheelplan.api.documents import plan_document

        row["plan"] = plan_document(exp.problem(task), result)
    return row


def _crashed(reason: str) -> Result:
    return Result(Outcome.CRASHED, reason)


class Journal:
    """runs.jsonl: the finished runs, one JSON line each, appended and flushed as they come; read back on a
    resume (a line cut short by a kill is dropped, and its run done again)."""

    def __init__(self, folder: str, exp: Experiment):
        os.makedirs(folder, exist_ok=True)
        self.path = os.path.join(folder, RUNS_FILE)
        ident = json.loads(json.dumps({"name": exp.name, "problems": [m.problems for m in exp.maps]}))
        stamp = os.path.join(folder, EXPERIMENT_FILE)
        if os.path.exists(stamp):
            with open(stamp) as f:
                old = json.load(f)
            if old.get("name") != ident["name"] or old.get("problems") != ident["problems"]:
                raise ExperimentError(f"{folder} holds the results of another experiment ({old.get('name')!r}, or "
                                      "other problems): give another --out")
        with open(stamp, "w") as f:
            json.dump(ident, f)
        self.rows: dict[str, dict] = {}
        if os.path.exists(self.path):
            with open(self.path) as f:
                for line in f:
                    try:
                        row = json.loads(line)
                    except json.JSONDecodeError:
                        continue  # the last line of a killed run
                    self.rows[row["key"]] = row
            with open(self.path, "w") as f:  # rewritten without a broken tail
                for row in self.rows.values():
                    f.write(json.dumps(row) + "\n")
        self._f = open(self.path, "a")
        self._lock = threading.Lock()

    def add(self, row: dict) -> None:
        with self._lock:
            if row["key"] in self.rows:
                return
            self.rows[row["key"]] = row
            self._f.write(json.dumps(row) + "\n")
            self._f.flush()
            os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()


# -- executors -------------------------------------------------------------------------------------------

def execution_checker(exp: Experiment) -> Callable[[dict, Result], dict] | None:
    """With the experiment's ``execution``: a function giving a run's execution columns (its plan followed
    ``runs`` times on its map, execution.check_execution, seeds from the run's seed times ``runs``): runs, free,
    share, worst clearance (m) and worst tracking error (m); None columns for a run without a path."""
    spec = exp.execution
    if spec is None:
        return None
    from wheelplan.execution import check_execution
    from wheelplan.maps.collision import CollisionWorld

    worlds: dict[tuple, object] = {}
    lock = threading.Lock()

    def check(task: dict, result: Result) -> dict:
        row = {"execution_runs": spec.runs, "execution_free": None, "execution_share": None,
               "execution_clearance": None, "execution_error": None}
        if result.status != Outcome.EXACT or result.path is None:
            return row
        robot = exp.robots[task["robot"]]
        with lock:  # one world a map and robot, made once
            key = (task["map_index"], task["robot"])
            if key not in worlds:
                worlds[key] = CollisionWorld(exp.maps[task["map_index"]].map, robot.footprint)
            world = worlds[key]
        got = check_execution(result.path, robot.steering, world, spec.runs, spec.noise, spec.rate,
                              seed=task["seed"] * spec.runs, zones=exp.maps[task["map_index"]].speed_zones)
        return {**row, "execution_free": got.collision_free, "execution_share": got.share,
                "execution_clearance": got.worst_clearance, "execution_error": got.worst_position_error}

    return check


def _run(exp: Experiment, todo: list[dict], workers: int, done: Callable, keep_path: bool,
         solve_task: Callable[[dict], Result]) -> None:
    """The runs ``workers`` at a time through ``solve_task``; a run that crashed is tried once more.  With the
    experiment's ``execution``, each solved run's plan is followed in the simulation here (execution_checker)."""
    check = execution_checker(exp)

    def one(task):
        attempts, r = 0, None
        for attempts in (1, 2):
            r = solve_task(task)
            if r.status != Outcome.CRASHED:
                break
        row = record(exp, task, r, attempts, keep_path)
        return row if check is None else {**row, **check(task, r)}

    with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="bench") as pool:
        pending = set()
        for task in todo:  # a bounded window: a Ctrl-C leaves at most `workers` runs unfinished
            pending.add(pool.submit(one, task))
            if len(pending) >= 2 * workers:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in finished:
                    done(f.result())
        for f in pending:
            done(f.result())


def fault_of(fault: str | None, task: dict) -> str | None:
    """The fault (tests only: "segfault:CONFIG") for this task's planner configuration, or None."""
    kind, _, config = (fault or "").partition(":")
    return kind if fault and task["planner"] == config else None


def _run_local(exp: Experiment, todo: list[dict], workers: int, done: Callable, fault: str | None,
               keep_path: bool) -> None:
    from wheelplan.planner import solve

    _run(exp, todo, workers, done, keep_path, lambda t: solve(exp.problem(t), _fault=fault_of(fault, t)))


def _run_dask(exp: Experiment, todo: list[dict], executor: str, workers: int, done: Callable, fault: str | None,
              keep_path: bool) -> None:
    from distributed import Client, LocalCluster

    from wheelplan.planner.dask_pool import DaskPool

    cluster = None
    if executor == "dask-local":
        import dask

        # a worker that dies gives up its run at once (we try it once more ourselves), and holds one run at a
        # time, so that a crash takes no queued run with it
        dask.config.set({"distributed.scheduler.allowed-failures": 0, "distributed.scheduler.worker-saturation": 1.0})
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                               host="127.0.0.1")
        client = Client(cluster)
    else:
        client = Client(executor, timeout=30)
    try:
        pool = DaskPool(client=client)
        keys = [f"{exp.name}-{i}-{os.getpid()}" for i in range(len(exp.maps))]
        for key, m in zip(keys, exp.maps):
            pool.share_map(key, m.map)
        # runs waiting at the scheduler beside those running, so that a worker that finishes gets the next at once
        # (a run's time limit counts from when a worker takes it)
        _run(exp, todo, 3 * (pool.workers() if executor != "dask-local" else workers), done, keep_path,
             lambda t: pool.solve(exp.problem(t), map_key=keys[t["map_index"]], _fault=fault_of(fault, t)))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# -- the experiment --------------------------------------------------------------------------------------

def run_experiment(experiment, out: str | None = None, executor: str = "local", workers: int = 2,
                   keep_paths: bool = False, progress: bool = False, _fault: str | None = None):
    """Run ``experiment`` (a YAML file's path, the same structure as a dict, or an Experiment) on ``executor``
    (local, dask-local or tcp://HOST:PORT) with ``workers`` at a time; with ``out``, resumably into that folder
    with OMPL's log and database and the plots.  Returns the runs as a pandas DataFrame, one row a run.
    ``_fault`` (tests only): "segfault:CONFIG" crashes every run of that planner configuration."""
    import pandas as pd

    exp = experiment if isinstance(experiment, Experiment) else load_experiment(experiment)
    if executor not in ("local", "dask-local") and not executor.startswith("tcp://"):
        raise ExperimentError(f"executor must be local, dask-local or tcp://HOST:PORT, got {executor!r}")
    if not (isinstance(workers, int) and 1 <= workers <= 256):
        raise ExperimentError(f"workers must be from 1 to 256, got {workers!r}")
    tasks = exp.tasks()
    journal = Journal(out, exp) if out else None
    rows: dict[str, dict] = journal.rows if journal else {}  # the journal's own, as it adds them
    todo = [t for t in tasks if t["key"] not in rows]
    t0 = time.perf_counter()
    bar = _Progress(len(tasks), len(tasks) - len(todo), exp.name) if progress else None

    def done(row):
        if journal:
            journal.add(row)
        else:
            rows[row["key"]] = row
        if bar:
            bar.advance(row)

    try:
        if todo:
            if executor == "local":
                _run_local(exp, todo, workers, done, _fault, keep_paths)
            else:
                _run_dask(exp, todo, executor, workers, done, _fault, keep_paths)
    finally:
        if bar:
            bar.stop()
        if journal:
            journal.close()
    ordered = [rows[t["key"]] for t in tasks if t["key"] in rows]
    if out:
        from wheelplan.batch.outputs import write_outputs

        write_outputs(exp, ordered, out, time.perf_counter() - t0)
    frame = pd.DataFrame(ordered)  # one row a run: runs.jsonl's fields (improvements, start, goal, plan as objects)
    frame.attrs["experiment"] = exp.name
    return frame


class _Progress:
    """A rich progress bar: runs done, failures, time left."""

    def __init__(self, total: int, done: int, name: str):
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self.failed = 0
        self.p = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                          TextColumn("{task.fields[failed]} not solved"), TimeRemainingColumn(), transient=False)
        self.p.start()
        self.task = self.p.add_task(name, total=total, completed=done, failed=0)

    def advance(self, row: dict) -> None:
        self.failed += not row["solved"]
        self.p.update(self.task, advance=1, failed=self.failed)

    def stop(self) -> None:
        self.p.stop()
