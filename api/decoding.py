"""Large request bodies read in a process of the service's own, so that the event loop answers meanwhile.

Decoding a 12 MB JSON inline map, validating its 4 million values and making
them a grid are single calls that hold the GIL for hundreds of milliseconds:
a thread does not keep them from the event loop (``/livez`` waited 0.3 to
0.5 s), a process does.  ``Decoder`` keeps one such process (spawned, so it
shares no lock or thread with the service), started with the service.  What
comes back is small (the request without its grid) or cheap to unpickle (the
grid as a Map of numpy arrays).  A body the process cannot read is answered
as one that is not valid.  Each call has a time limit and a memory limit: a
call past its time is killed, one past its memory stopped, and the process
replaced, so that no body holds the next one up for longer than the limit.
"""

from __future__ import annotations

import asyncio
import json
import multiprocessing
import os
import threading
import time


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


def map_summary(m) -> dict:
    """What the service tells of a stored map (MapInfo's fields but id and name); for a polygon map it unions
    the obstacles, so the service has it made here, with the map."""
    out = {"bounds": list(m.bounds), "occupancy": m.occupancy(), "kind": "grid" if m.is_grid else "polygons"}
    if m.is_grid:
        out.update(resolution=m.resolution, origin=list(m.origin), cells=[m.shape[1], m.shape[0]],
                   occupied_cells=int(m.occupied.sum()))
    else:
        out["polygons"] = len(m.polygons)
    return out


def load_map(path: str, options: dict, speed_zones: str | None = None):
    """In the process: maps.load(path, **options), its summary and the speed mask ``speed_zones`` (read confined
    as the map is, or None), as ("ok", Map, summary, SpeedZones or None) or ("invalid", too large?, message)."""
    import shapely

    from wheelplan import maps
    from wheelplan.maps.zones import load_speed_mask

    try:
        m = maps.load(path, **options)
        zones = None if speed_zones is None else load_speed_mask(speed_zones, options.get("confined", False))
        summary = map_summary(m)
        if zones is not None:
            summary["speed_zones"] = zones.levels
        return ("ok", m, summary, zones)
    except ValueError as e:  # MapFormatError and the readers' others
        return ("invalid", isinstance(e, maps.MapTooLarge), str(e))
    except shapely.errors.GEOSException as e:
        return ("invalid", False, f"{os.path.basename(path)}: the geometry cannot be read ({str(e)[:200]})")
    except RecursionError:
        return ("invalid", False, "the file nests too deeply to read")


#: how often the process looks whether the service is still there (s)
PARENT_POLL = 0.5


def _die_with_the_service(parent: int) -> None:
    """The process leaves when the service has gone, however it went (SIGKILL too).  Not Linux's parent-death
    signal: that comes when the service's thread that started the process ends."""

    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_POLL)
        os._exit(0)

    threading.Thread(target=watch, daemon=True).start()


def _serve(conn, parent: int, memory: int) -> None:
    """The decoding process: imports the service once, caps its own address space at what it has then plus
    ``memory`` bytes, then answers one call at a time: (function name, args, which args follow as bytes) and
    those bytes in, ("ok", value) or ("error", message) out."""
    import resource

    _die_with_the_service(parent)
    from wheelplan.api import service  # noqa: F401  (imported once, before the first body)

    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[0])
    cap = pages * resource.getpagesize() + memory
    resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    conn.send(("ready", None))
    while True:
        try:
            name, args, raw = conn.recv()
            args = [conn.recv_bytes() if k in raw else a for k, a in enumerate(args)]
        except EOFError:
            return
        try:
            answer = ("ok", globals()[name](*args))
        except MemoryError:
            answer = ("memory", None)
        except Exception as e:  # a bug of ours, not the body's: said as one, and the process goes on
            answer = ("error", f"{type(e).__name__}: {e}"[:500])
        conn.send(answer)


class DecodeError(RuntimeError):
    """A decode the process did not finish: ``kind`` "time" (killed at the limit), "memory" (over its memory
    limit) or "died"; the process is replaced."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind


class Decoder:
    """The service's body-reading process: ``run`` awaits a function of this module in it, one call at a time,
    each within ``seconds`` (the process is killed and replaced past it) and ``memory`` bytes more than the
    process holds once it has started."""

    def __init__(self, seconds: float = 20.0, memory: int = 2 << 30):
        self.seconds, self.memory = seconds, memory
        self._proc = None
        self._conn = None
        self._lock = threading.Lock()  # one call in the process at a time
        self._queue: asyncio.Lock | None = None  # callers wait their turn here, holding no thread

    def _started(self):
        """The process and its end of the pipe, started (and its service imported) when there is none."""
        if self._proc is None or not self._proc.is_alive():
            ctx = multiprocessing.get_context("spawn")  # shares no lock or thread with the service
            here, there = ctx.Pipe()
            proc = ctx.Process(target=_serve, args=(there, os.getpid(), self.memory), daemon=True,
                               name="wheelplan-decoder")
            proc.start()
            there.close()
            try:
                ready = here.poll(120) and here.recv()[0] == "ready"
            except (EOFError, OSError):
                ready = False
            if not ready:
                proc.kill()
                proc.join()
                here.close()
                raise DecodeError("died", "the process reading it did not start")
            self._proc, self._conn = proc, here
        return self._conn

    def _kill(self) -> None:
        proc, self._proc = self._proc, None
        if proc is not None:
            proc.kill()
            proc.join()
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def start(self) -> None:
        """Start the process and import the service in it (the service's start-up does, off the loop)."""
        with self._lock:
            self._started()

    def call(self, fn, *args):
        """``fn(*args)`` in the process, from a thread; DecodeError if it was not done within the limits."""
        with self._lock:
            conn = self._started()
            try:
                # bytes (a request's body) go as they are, after the call: pickling would copy them holding the GIL
                raw = [k for k, a in enumerate(args) if isinstance(a, bytes)]
                conn.send((fn.__name__, [None if k in raw else a for k, a in enumerate(args)], raw))
                for k in raw:
                    conn.send_bytes(args[k])
                if not conn.poll(self.seconds):
                    self._kill()
                    raise DecodeError("time", f"reading it took more than the limit of {self.seconds:g} s")
                kind, value = conn.recv()
            except (EOFError, OSError, BrokenPipeError):
                self._kill()
                raise DecodeError("died", "the process reading it stopped") from None
            if kind == "memory":
                self._kill()  # a MemoryError may leave the process's heap in any state
                raise DecodeError("memory", f"reading it needs more than the limit of {self.memory >> 20} MiB")
            if kind == "error":
                raise DecodeError("error", value)
            return value

    async def run(self, fn, *args):
        """``fn(*args)`` in the process, awaited (the callers queue on the loop, not in threads)."""
        if self._queue is None:
            self._queue = asyncio.Lock()
        async with self._queue:
            return await asyncio.to_thread(self.call, fn, *args)

    def close(self) -> None:
        with self._lock:
            self._kill()
