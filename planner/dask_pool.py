"""Planning on a Dask cluster: ``DaskPool(address).solve(problem)``, with pool_client.solve's contract.

It always returns a Result and never raises for the planner's failure:

- a map shared with ``share_map`` travels to every worker once (a worker
  plugin: workers that join later, or that a nanny starts again after a
  crash, get it too); a problem on it then travels without it;
- cancel: a ``distributed.Event`` the worker's watcher polls every 0.1 s
  stops the plan (pool_client.solve kills its process), whose outcome is CANCELLED;
- the time limit, counted from when a worker takes the plan, as
  pool_client.solve keeps it (TIMEOUT); a Dask worker that stops answering
  is given up 2 GRACE s past it (TIMEOUT too);
- a plan that crashes: CRASHED, naming the signal; its Dask worker goes on.

A plan runs in the Dask worker's own planning workers (pool_client.solve, the
pool every plan of this project uses: an OMPL plan in a fresh fork, so its
seed takes effect and a crash takes only that fork; the others in warm
workers that keep the collision worlds they build), which a worker plugin
starts when the Dask worker does.  So no plan takes a Dask worker down, and
the scheduler's ``allowed-failures`` never comes into it, whatever it is set
to.  One thread a worker: a plan uses a core.
"""

from __future__ import annotations

import copy
import threading
import time
import uuid

from wheelplan.planner.outcome import Outcome
from wheelplan.planner.problem import Problem, Result, Stats

#: seconds past a plan's time limit before the caller stops waiting for it
GRACE = 2.0
#: how often a worker looks at its plan's cancel event (s)
CANCEL_POLL = 0.1
#: how often the caller looks at the cancel event and the clock while a plan runs (s)
WAIT = 0.2
#: seconds a plan may wait for a worker to take it (a worker starting again after a crash, a busy cluster)
START_TIMEOUT = 120.0


def _plugins():
    from distributed.diagnostics.plugin import WorkerPlugin

    class WarmUp(WorkerPlugin):
        """Every compiled kernel a plan uses, loaded when a worker starts."""

        name = "wheelplan-warm-up"

        def setup(self, worker):
            from wheelplan.planner import pool_client

            pool_client.start()  # its planning workers: imports and compiled kernels loaded once

    class SharedMap(WorkerPlugin):
        """A map kept on every worker under its key."""

        def __init__(self, key: str, m):
            self.key, self.map = key, m
            self.name = f"wheelplan-map-{key}"

    return WarmUp, SharedMap


def _plan_on_worker(problem: Problem, map_plugin: str | None, cancel_name: str, fault: str | None) -> Result:
    """A plan in a Dask worker's planning workers: the map from its plugin, the cancel event watched."""
    from distributed import Event, get_worker

    from wheelplan.planner.pool_client import solve

    t0 = time.perf_counter()
    Event(cancel_name + "-started").set()  # the caller's clock for the time limit starts now
    if map_plugin is not None:
        object.__setattr__(problem, "map", get_worker().plugins[map_plugin].map)
    remote, local, done = Event(cancel_name), threading.Event(), threading.Event()

    def watch():
        while not done.wait(CANCEL_POLL):  # a plan shorter than a poll asks the scheduler nothing
            try:
                if remote.is_set():
                    local.set()
                    return
            except Exception:  # the scheduler is away: the plan's own limit still holds
                return

    threading.Thread(target=watch, daemon=True).start()
    try:
        r = solve(problem, cancel=local, _fault=fault)
    finally:
        done.set()
    r.stats.wall_time = time.perf_counter() - t0
    return r


class DaskPool:
    """Plans on the Dask cluster at ``address`` (tcp://HOST:PORT), or on ``client`` when one is given."""

    def __init__(self, address: str | None = None, client=None):
        from distributed import Client

        self.client = client if client is not None else Client(address, timeout=30)
        self._own = client is None
        warm, self._SharedMap = _plugins()
        self.client.register_plugin(warm(), name=warm.name)
        self._shared: set[str] = set()
        self._lock = threading.Lock()

    def share_map(self, key: str, m) -> str:
        """Send map ``m`` to every worker once, under ``key``; returns the plugin's name to plan with."""
        plugin = self._SharedMap(key, m)
        with self._lock:
            if plugin.name not in self._shared:
                self.client.register_plugin(plugin, name=plugin.name)
                self._shared.add(plugin.name)
        return plugin.name

    def workers(self) -> int:
        """The cluster's worker threads now."""
        return max(1, sum(self.client.nthreads().values()))

    def solve(self, problem: Problem, cancel: threading.Event | None = None, map_key: str | None = None,
              _fault: str | None = None) -> Result:
        """Plan ``problem`` on the cluster (on the shared map ``map_key`` when given): pool_client.solve's
        contract (module docstring)."""
        from distributed import Event, wait

        t0 = time.perf_counter()
        sent = problem
        plugin = None
        if map_key is not None:
            plugin = f"wheelplan-map-{map_key}"
            sent = copy.copy(problem)
            object.__setattr__(sent, "map", None)
        cancel_name = f"wheelplan-cancel-{uuid.uuid4().hex}"
        remote = Event(cancel_name, client=self.client)
        started = Event(cancel_name + "-started", client=self.client)
        future = self.client.submit(_plan_on_worker, sent, plugin, cancel_name, _fault, pure=False,
                                    key=f"wheelplan-plan-{uuid.uuid4().hex}")
        deadline = None  # the time limit counts from when a worker takes the plan
        result = None
        try:
            while not future.done():
                try:  # back at once when the plan is done; else every WAIT s to look at cancel and the clock
                    wait(future, timeout=WAIT)
                    continue
                except TimeoutError:
                    pass
                now = time.perf_counter()
                if cancel is not None and cancel.is_set():
                    remote.set()
                    try:  # the worker kills the plan at its next look, and says so
                        result = future.result(timeout=GRACE)
                    except Exception:
                        result = Result(Outcome.CANCELLED, "cancelled by the caller", None, problem.planner)
                    break
                if deadline is None:
                    if started.is_set():  # the worker's planning workers stop an overrun at GRACE: this is for a
                        deadline = now + problem.time_limit + 2 * GRACE  # Dask worker that stopped answering
                    elif now - t0 > START_TIMEOUT:
                        future.cancel()
                        result = Result(Outcome.FAILED, f"no worker of the cluster took the plan within "
                                        f"{START_TIMEOUT:g} s", None, problem.planner)
                        break
                elif now > deadline:
                    remote.set()
                    result = Result(Outcome.TIMEOUT, f"the planner overran its {problem.time_limit:g} s limit by "
                                    f"{GRACE:g} s and was stopped", None, problem.planner)
                    break
            if result is None:
                try:
                    result = future.result()
                except Exception as e:  # KilledWorker: its Dask worker died (out of memory, killed) as often as Dask allows
                    result = Result(Outcome.CRASHED, f"the planning worker crashed ({type(e).__name__})", None,
                                    problem.planner)
        finally:
            future.release()

            def forget():  # an event cleared with no one waiting is dropped by the scheduler; off the answer's path
                for ev in (remote, started):
                    try:
                        ev.clear()
                    except Exception:
                        pass

            threading.Thread(target=forget, daemon=True).start()
        if result.stats is None:
            result.stats = Stats()
        result.stats.wall_time = time.perf_counter() - t0
        return result

    def close(self) -> None:
        if self._own:
            self.client.close()
