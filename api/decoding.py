"""Large request bodies read in a process of the service's own, so that the event loop answers meanwhile.

Decoding a 12 MB JSON inline map, validating its 4 million values and making
them a grid are single calls that hold the GIL for hundreds of milliseconds:
a thread does not keep them from the event loop (``/livez`` waited 0.3 to
0.5 s), a process does.  ``Decoder`` keeps one such process (spawned, so it
shares no lock or thread with the service), started with the service.  What
comes back is small (the request without its grid) or cheap to unpickle (the
grid as a Map of numpy arrays).  A body the process cannot read is answered
as one that is not valid; a process that dies (out of memory) is replaced.
"""

from __future__ import annotations

import asyncio
import json
import multiprocessing
import os
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool


def decode_json(raw: bytes, model: str, max_cells: int):
    """A JSON body as ``model`` (PlanRequest, SimulateRequest or OccupancyGrid) with its grid made a Map:
    ("ok", the model without its grid's cells (PlanRequest's map None, OccupancyGrid's data empty), the Map or
    None), or what is wrong: ("json", position, message), ("invalid", pydantic's errors: type, loc, msg),
    ("problem", status, title, detail, field), ("deep",).  The service calls it in the decoding process for a
    large body, itself for a small one."""
    from pydantic import ValidationError

    from wheelplan.api import service

    try:
        body = json.loads(raw)
        cls = {"PlanRequest": service.PlanRequest, "SimulateRequest": service.SimulateRequest,
               "OccupancyGrid": service.OccupancyGrid}[model]
        obj = cls.model_validate(body)
    except json.JSONDecodeError as e:
        return ("json", e.pos, e.msg)
    except RecursionError:
        return ("deep",)
    except ValidationError as e:
        return ("invalid", [{"type": x["type"], "loc": tuple(x["loc"]), "msg": x["msg"]} for x in e.errors()[:20]])
    grid = obj if model == "OccupancyGrid" else getattr(obj, "map", None)
    m = None
    if grid is not None:
        try:
            m = service.grid_from_msg(grid, max_cells)
        except service.Problem9457 as e:
            return ("problem", e.status, e.title, e.detail, e.field)
        # what goes back is small: the cells are in the Map
        obj = obj.model_copy(update={"data": []}) if model == "OccupancyGrid" else obj.model_copy(update={"map": None})
    return ("ok", obj, m)


def load_map(path: str, options: dict):
    """In the process: maps.load(path, **options), as ("ok", Map) or ("invalid", too large?, message)."""
    from wheelplan import maps

    try:
        return ("ok", maps.load(path, **options))
    except ValueError as e:  # MapFormatError and the readers' others
        return ("invalid", isinstance(e, maps.MapTooLarge), str(e))
    except RecursionError:
        return ("invalid", False, "the file nests too deeply to read")


#: how often the process looks whether the service is still there (s)
PARENT_POLL = 0.5


def _die_with_the_service() -> None:
    """The process's initializer: it leaves when the service has gone, however it went (SIGKILL too).  Not
    Linux's parent-death signal: that comes when the service's thread that started the process ends."""
    parent = os.getppid()

    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_POLL)
        os._exit(0)

    threading.Thread(target=watch, daemon=True).start()


def _ready() -> bool:
    from wheelplan.api import service  # noqa: F401  (imported once, before the first body)

    return True


class Decoder:
    """The service's body-reading process (``run`` awaits a function of this module in it)."""

    def __init__(self):
        self._pool: ProcessPoolExecutor | None = None
        self._lock = threading.Lock()

    def _executor(self) -> ProcessPoolExecutor:
        with self._lock:
            if self._pool is None:
                self._pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                                 initializer=_die_with_the_service)
            return self._pool

    def start(self) -> None:
        """Start the process and import the service in it (the service's start-up does, off the loop)."""
        self._executor().submit(_ready).result()

    async def run(self, fn, *args):
        """``fn(*args)`` in the process; RuntimeError if the process died doing it (it is replaced)."""
        pool = self._executor()
        try:
            return await asyncio.get_running_loop().run_in_executor(pool, fn, *args)
        except BrokenProcessPool:
            with self._lock:
                if self._pool is pool:
                    self._pool = None
            pool.shutdown(wait=False, cancel_futures=True)
            raise RuntimeError("the process reading it stopped (out of memory?)") from None

    def close(self) -> None:
        with self._lock:
            pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
