"""The service's storage: maps and plans in one SQLite file (WAL mode), surviving restarts."""

from __future__ import annotations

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
from wheelplan.api.documents import failed_document

SCHEMA = """
CREATE TABLE IF NOT EXISTS maps (id TEXT PRIMARY KEY, name TEXT, created REAL, meta TEXT, data BLOB);
CREATE TABLE IF NOT EXISTS plans (id TEXT PRIMARY KEY, created REAL, finished REAL, map_id TEXT, state TEXT,
                                  request TEXT, result TEXT);
CREATE INDEX IF NOT EXISTS plans_created ON plans (created);
"""


def encode_map(m: Map) -> tuple[dict, bytes]:
    """A map as JSON-ready metadata and a compressed blob (grids as arrays, polygons as WKB)."""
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


class Store:
    """Thread-safe access to the SQLite file at ``path`` (':memory:' for a throwaway one)."""

    def __init__(self, path: str):
        self._db = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
        self._lock = threading.Lock()
        with self._lock:
            if path != ":memory:":
                self._db.execute("PRAGMA journal_mode=WAL")
                self._db.execute("PRAGMA synchronous=NORMAL")  # WAL's usual setting: no fsync per statement
            self._db.executescript(SCHEMA)
        self._maps: dict[str, Map] = {}

    def _q(self, sql, args=()):
        with self._lock:
            return self._db.execute(sql, args).fetchall()

    # maps
    def add_map(self, m: Map, name: str, info: dict) -> str:
        mid = uuid.uuid4().hex[:12]
        meta, blob = encode_map(m)
        meta["info"] = info
        self._q("INSERT INTO maps VALUES (?, ?, ?, ?, ?)", (mid, name, time.time(), json.dumps(meta), blob))
        self._maps[mid] = m
        return mid

    def map_info(self, mid: str) -> dict | None:
        rows = self._q("SELECT name, created, meta FROM maps WHERE id = ?", (mid,))
        if not rows:
            return None
        name, created, meta = rows[0]
        return {"id": mid, "name": name, "created": iso(created), **_finite(json.loads(meta)["info"])}

    def get_map(self, mid: str) -> Map | None:
        if mid not in self._maps:
            rows = self._q("SELECT meta, data FROM maps WHERE id = ?", (mid,))
            if not rows:
                return None
            self._maps[mid] = decode_map(json.loads(rows[0][0]), rows[0][1])
        return self._maps[mid]

    def list_maps(self) -> list[dict]:
        return [self.map_info(r[0]) for r in self._q("SELECT id FROM maps ORDER BY created")]

    def delete_map(self, mid: str) -> bool:
        self._maps.pop(mid, None)
        with self._lock:
            return self._db.execute("DELETE FROM maps WHERE id = ?", (mid,)).rowcount > 0

    # plans
    def add_plan(self, map_id: str | None, request: dict) -> str:
        pid = uuid.uuid4().hex[:12]
        self._q("INSERT INTO plans VALUES (?, ?, NULL, ?, 'queued', ?, NULL)", (pid, time.time(), map_id, json.dumps(request)))
        return pid

    def set_plan(self, pid: str, state: str, result: dict | None = None) -> None:
        done = time.time() if state in ("done", "failed", "cancelled") else None
        self._q("UPDATE plans SET state = ?, result = COALESCE(?, result), finished = COALESCE(?, finished) WHERE id = ?",
                (state, None if result is None else json.dumps(result), done, pid))

    def get_plan(self, pid: str) -> dict | None:
        rows = self._q("SELECT id, created, finished, map_id, state, request, result FROM plans WHERE id = ?", (pid,))
        if not rows:
            return None
        i, created, finished, map_id, state, req, res = rows[0]
        return {"id": i, "created": iso(created), "finished": iso(finished), "map_id": map_id, "state": state,
                "request": json.loads(req), "result": None if res is None else json.loads(res)}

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
        rows = self._q(f"SELECT id, created, finished, map_id, state, json_extract(result, '$.status'), "
                       f"json_extract(result, '$.error_code'), json_extract(request, '$.planner') FROM plans{cond} "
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
