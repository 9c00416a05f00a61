"""The service's storage: maps and plans in one SQLite file (WAL mode), surviving restarts."""

from __future__ import annotations

import collections
import datetime
import io
import json
import math
import sqlite3
import threading
import time
import uuid

import numpy as np
import shapely

from wheelplan.maps import Map
from wheelplan.maps.zones import SpeedZones
from wheelplan.api.documents import failed_document

SCHEMA = """
CREATE TABLE IF NOT EXISTS maps (id TEXT PRIMARY KEY, name TEXT, created REAL, meta TEXT, data BLOB);
CREATE TABLE IF NOT EXISTS plans (id TEXT PRIMARY KEY, created REAL, finished REAL, map_id TEXT, state TEXT,
                                  request TEXT, result TEXT);
CREATE INDEX IF NOT EXISTS plans_created ON plans (created);
"""


def encode_map(m: Map, zones: SpeedZones | None = None) -> tuple[dict, bytes]:
    """A map (and its speed zones) as JSON-ready metadata and a compressed blob (grids as arrays, polygons as
    WKB)."""
    meta = {"bounds": list(m.bounds), "source": m.source}
    buf = io.BytesIO()
    arrays = {}
    if m.is_grid:
        meta.update(resolution=m.resolution, origin=list(m.origin))
        arrays["occupied"] = m.occupied
        if m.unknown is not None:
            arrays["unknown"] = m.unknown
    if m.polygons:
        arrays["wkb"] = np.frombuffer(b"".join(len(w).to_bytes(4, "little") + w for w in
                                               (shapely.to_wkb(p) for p in m.polygons)), dtype=np.uint8)
    if zones is not None:
        arrays["speed"] = zones.percent
        meta["speed"] = {"resolution": zones.resolution, "origin": list(zones.origin)}
    np.savez_compressed(buf, **arrays)
    return meta, buf.getvalue()


def decode_map(meta: dict, blob: bytes) -> Map:
    z = np.load(io.BytesIO(blob))
    polys = []
    if "wkb" in z:
        raw, i = z["wkb"].tobytes(), 0
        while i < len(raw):
            n = int.from_bytes(raw[i:i + 4], "little")
            polys.append(shapely.from_wkb(raw[i + 4:i + 4 + n]))
            i += 4 + n
    if "occupied" in z:
        return Map(tuple(meta["bounds"]), z["occupied"], meta["resolution"], tuple(meta["origin"]),
                   z["unknown"] if "unknown" in z else None, tuple(polys), meta.get("source", ""))
    return Map(tuple(meta["bounds"]), polygons=tuple(polys), source=meta.get("source", ""))


def iso(t: float | None) -> str | None:
    """Unix seconds as ISO 8601 in UTC (None stays None)."""
    if t is None:
        return None
    return datetime.datetime.fromtimestamp(t, datetime.timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def _finite(doc):
    """``doc`` with every non-finite float replaced by None (JSON has none; a row stored before maps were checked
    must not break a listing)."""
    if isinstance(doc, dict):
        return {k: _finite(v) for k, v in doc.items()}
    if isinstance(doc, list):
        return [_finite(v) for v in doc]
    return None if isinstance(doc, float) and not math.isfinite(doc) else doc


#: the maps whose speed zones are kept decoded (their geometries take a while to make)
ZONES_KEPT = 8


def dumps(doc) -> str:
    """``doc`` as strict JSON (RFC 8259: no NaN or Infinity, which SQLite's JSON functions and other readers
    refuse); a non-finite number becomes null."""
    return json.dumps(_finite(doc), allow_nan=False)


def map_bytes(m: Map) -> int:
    """About how much memory a decoded map holds (bytes): its arrays, and 16 bytes a polygon vertex."""
    n = sum(a.nbytes for a in (m.occupied, m.unknown) if a is not None)
    if m.polygons:
        n += 16 * int(shapely.get_num_coordinates(np.array(m.polygons, dtype=object)).sum())
    return n


class StoreFull(Exception):
    """A map the store's quota has no room for: ``limit`` names the quota ("max_maps", "max_stored_bytes")."""

    def __init__(self, limit: str, detail: str):
        super().__init__(detail)
        self.limit = limit


class Store:
    """Thread-safe access to the SQLite file at ``path`` (':memory:' for a throwaway one).  Decoded maps are
    kept in memory, the least recently used dropped past ``cache_bytes``."""

    def __init__(self, path: str, cache_bytes: int = 512 << 20):
        self._db = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
        self._lock = threading.Lock()
        with self._lock:
            if path != ":memory:":
                self._db.execute("PRAGMA journal_mode=WAL")
                self._db.execute("PRAGMA synchronous=NORMAL")  # WAL's usual setting: no fsync per statement
            self._db.executescript(SCHEMA)
        self._maps: collections.OrderedDict[str, tuple[Map, int]] = collections.OrderedDict()
        self._cache_bytes = cache_bytes
        self._zones: dict[str, SpeedZones | None] = {}  # the last ZONES_KEPT maps' speed zones, as read
        self._cached = 0

    def _cache(self, mid: str, m: Map) -> None:
        with self._lock:
            if mid in self._maps:
                self._maps.move_to_end(mid)
                return
            size = map_bytes(m)
            self._maps[mid] = (m, size)
            self._cached += size
            while self._cached > self._cache_bytes and len(self._maps) > 1:
                _, (_, dropped) = self._maps.popitem(last=False)
                self._cached -= dropped

    def _uncache(self, mid: str) -> None:
        with self._lock:
            got = self._maps.pop(mid, None)
            if got is not None:
                self._cached -= got[1]

    def cached_bytes(self) -> int:
        """What the decoded maps kept in memory hold (bytes, as map_bytes counts)."""
        return self._cached

    def _q(self, sql, args=()):
        with self._lock:
            return self._db.execute(sql, args).fetchall()

    # maps
    def add_map(self, m: Map, name: str, info: dict, max_maps: int | None = None,
                max_bytes: int | None = None, zones: SpeedZones | None = None) -> str:
        """Store ``m`` (with its speed ``zones``); StoreFull when ``max_maps`` are stored already or its data
        would take the stored bytes past ``max_bytes``."""
        mid = uuid.uuid4().hex[:12]
        meta, blob = encode_map(m, zones)
        meta["info"] = info
        with self._lock:  # the quota's check and the insert in one step
            n, size = self._db.execute("SELECT COUNT(*), COALESCE(SUM(LENGTH(data)), 0) FROM maps").fetchone()
            if max_maps is not None and n >= max_maps:
                raise StoreFull("max_maps", f"{n} maps are stored, the limit; delete one (DELETE /v1/maps/ID)")
            if max_bytes is not None and size + len(blob) > max_bytes:
                raise StoreFull("max_stored_bytes", f"the map's {len(blob)} bytes (compressed) would take the store "
                                f"past its limit of {max_bytes} bytes ({size} used); delete a map")
            self._db.execute("INSERT INTO maps VALUES (?, ?, ?, ?, ?)",
                             (mid, name, time.time(), dumps(meta), blob))
        self._cache(mid, m)
        return mid

    def map_info(self, mid: str) -> dict | None:
        rows = self._q("SELECT name, created, meta FROM maps WHERE id = ?", (mid,))
        if not rows:
            return None
        name, created, meta = rows[0]
        return {"id": mid, "name": name, "created": iso(created), **_finite(json.loads(meta)["info"])}

    def get_speed_zones(self, mid: str) -> SpeedZones | None:
        """The speed zones stored with map ``mid``, or None."""
        with self._lock:
            if mid in self._zones:
                return self._zones[mid]
        # the metadata first: most maps have no zones, and their data need not be read for it
        rows = self._q("SELECT meta FROM maps WHERE id = ?", (mid,))
        meta = json.loads(rows[0][0]).get("speed") if rows else None
        zones = None
        if meta is not None:
            data = self._q("SELECT data FROM maps WHERE id = ?", (mid,))
            if data:  # not deleted meanwhile
                zones = SpeedZones(np.load(io.BytesIO(data[0][0]))["speed"], meta["resolution"], tuple(meta["origin"]))
        with self._lock:
            self._zones[mid] = zones
            while len(self._zones) > ZONES_KEPT:
                self._zones.pop(next(iter(self._zones)))
        return zones

    def get_map(self, mid: str) -> Map | None:
        with self._lock:
            got = self._maps.get(mid)
            if got is not None:
                self._maps.move_to_end(mid)
                return got[0]
        rows = self._q("SELECT meta, data FROM maps WHERE id = ?", (mid,))
        if not rows:
            return None
        m = decode_map(json.loads(rows[0][0]), rows[0][1])
        self._cache(mid, m)
        return m

    def list_maps(self) -> list[dict]:
        return [self.map_info(r[0]) for r in self._q("SELECT id FROM maps ORDER BY created")]

    def delete_map(self, mid: str) -> bool:
        self._uncache(mid)
        with self._lock:
            self._zones.pop(mid, None)
            return self._db.execute("DELETE FROM maps WHERE id = ?", (mid,)).rowcount > 0

    # plans
    def add_plan(self, map_id: str | None, request: dict) -> str:
        pid = uuid.uuid4().hex[:12]
        self._q("INSERT INTO plans VALUES (?, ?, NULL, ?, 'queued', ?, NULL)", (pid, time.time(), map_id, dumps(request)))
        return pid

    def set_plan(self, pid: str, state: str, result: dict | None = None) -> None:
        done = time.time() if state in ("done", "failed", "cancelled") else None
        self._q("UPDATE plans SET state = ?, result = COALESCE(?, result), finished = COALESCE(?, finished) WHERE id = ?",
                (state, None if result is None else dumps(result), done, pid))

    def get_plan(self, pid: str) -> dict | None:
        rows = self._q("SELECT id, created, finished, map_id, state, request, result FROM plans WHERE id = ?", (pid,))
        if not rows:
            return None
        i, created, finished, map_id, state, req, res = rows[0]
        return {"id": i, "created": iso(created), "finished": iso(finished), "map_id": map_id, "state": state,
                "request": _finite(json.loads(req)), "result": None if res is None else _finite(json.loads(res))}

    def list_plans(self, limit: int = 50, offset: int = 0, state: str | None = None,
                   map_id: str | None = None) -> tuple[list[dict], int]:
        """The plans, newest first, ``offset`` of them skipped, at most ``limit``; only those in ``state`` and on
        ``map_id`` when given; and how many match in all.  Each with its outcome (``status``, ``error_code``) once
        it has one, and its times in ISO 8601 (UTC)."""
        where, args = [], []
        for col, v in (("state", state), ("map_id", map_id)):
            if v is not None:
                where.append(f"{col} = ?")
                args.append(v)
        cond = f" WHERE {' AND '.join(where)}" if where else ""
        total = self._q(f"SELECT COUNT(*) FROM plans{cond}", args)[0][0]
        # a row that is not strict JSON (one stored before documents were) lists with its fields null
        rows = self._q(f"SELECT id, created, finished, map_id, state, "
                       f"CASE WHEN json_valid(result) THEN json_extract(result, '$.status') END, "
                       f"CASE WHEN json_valid(result) THEN json_extract(result, '$.error_code') END, "
                       f"CASE WHEN json_valid(request) THEN json_extract(request, '$.planner') END FROM plans{cond} "
                       f"ORDER BY created DESC, id LIMIT ? OFFSET ?", (*args, limit, offset))
        return [{"id": i, "created": iso(c), "finished": iso(f), "map_id": m, "state": st, "status": status,
                 "error_code": code, "planner": planner}
                for i, c, f, m, st, status, code, planner in rows], total

    def fail_unfinished(self, reason: str) -> int:
        """Mark plans left queued or running by a stopped service as failed, with ``reason``."""
        rows = self._q("SELECT id FROM plans WHERE state IN ('queued', 'starting', 'running')")
        for (pid,) in rows:
            self.set_plan(pid, "failed", failed_document(reason))
        return len(rows)
