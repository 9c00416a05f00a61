"""The planning service: a FastAPI application over the planner, with stored maps and plans.

Plans run in worker processes (planner.pool_client: a crash or an overrun ends
that plan, never the service) on a pool of threads, one per concurrent plan.
Errors are RFC 9457 problem documents (application/problem+json).
"""

from __future__ import annotations

import asyncio
import urllib.parse
import contextlib
import hmac
import logging
import math
import os
import shutil
import tempfile
import threading
import time
from collections import defaultdict
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from collections.abc import Iterable
from typing import Annotated, Any, Literal

import numpy as np
import shapely
import swagger_ui_bundle
from fastapi import Depends, FastAPI, Header, Query, Request, Security
from fastapi.security import HTTPBearer
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, JSONResponse, PlainTextResponse, Response
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, ConfigDict, Field
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

from wheelplan import maps
from wheelplan.api.decoding import DecodeError, Decoder, decode_json, load_map, map_summary
from wheelplan.api.guard import CSP, LOCAL_HOSTS, Guard, problem_body
from wheelplan.api.documents import failed_document, path_of, plan_document, robot_of, stats_of
from wheelplan.execution import DEFAULT_MARGIN, DEFAULT_NOISE, Noise, TimeScaling
from wheelplan.execution.check import MAX_RUNS
from wheelplan.api.store import Store, StoreFull, dumps
from wheelplan.maps import Map
from wheelplan.maps.files import quoted
from wheelplan.maps.map import RESOLUTION_RANGE
from wheelplan.planner import PLANNERS, Outcome, Problem, Robot, solve
from wheelplan.maps.gridcheck import check_footprint
from wheelplan.planner.pool_client import is_ready
from wheelplan.planner.pool_client import start as start_workers
from wheelplan.planner.robot import footprint_from
from wheelplan.planner.registry import ALIASES, DEFAULT_PLANNER
from wheelplan.steering import MODELS
from wheelplan.planner.lattice.primitive_cache import POLYGON_RESOLUTION  # the planners rasterise polygon maps at it
from wheelplan.planner.outcome import NAV2_INVALID_PLANNER

log = logging.getLogger("wheelplan.service")
#: one line a request: client, method, path, status, milliseconds
access = logging.getLogger("wheelplan.access")

#: a finished plan's state in the store and in GET /v1/plans, from its outcome (every other outcome: "done")
PLAN_STATE = {Outcome.CANCELLED: "cancelled", Outcome.CRASHED: "failed", Outcome.FAILED: "failed"}


#: the web page's files (index.html, app.js, style.css)
STATIC = os.path.join(os.path.dirname(os.path.abspath(__file__)), "static")


@dataclass
class Limits:
    """What one request may ask of the service: ``upload_bytes`` any request body (bytes), ``map_cells`` a map's
    cells (16 million: 4,000 x 4,000, the largest maps the planners are benchmarked on), ``time_limit`` a plan's
    seconds, ``poses`` an answer's poses (and a trajectory's samples), ``queue`` the plans queued or running,
    ``sim_periods`` the control periods of one simulation (60,000: 20 minutes at 50 Hz, about 5 s of work);
    ``decode_seconds`` and ``decode_memory`` (bytes) one upload's or large body's reading in the decoding process
    (api.decoding: killed and replaced past them); ``max_maps`` and ``max_stored_bytes`` the store's quota (507
    past it); ``map_cache_bytes`` the decoded maps kept in memory; ``trajectory_samples`` a plan's trajectory
    (its rate lowered to fit)."""

    upload_bytes: int = 64 * 1024 * 1024
    map_cells: int = 16_000_000
    time_limit: float = 60.0
    poses: int = 200_000
    queue: int = 64
    sim_periods: int = 60_000
    decode_seconds: float = 20.0
    decode_memory: int = 2 << 30
    max_maps: int = 1000
    max_stored_bytes: int = 4 << 30
    map_cache_bytes: int = 512 << 20
    trajectory_samples: int = 20_000


class ProblemDetails(BaseModel):
    """RFC 9457 problem details: what went wrong, and the request field at fault where there is one."""

    model_config = ConfigDict(extra="allow")
    type: str
    title: str
    status: int
    detail: str
    field: str | None = None


PROBLEM = {"model": ProblemDetails, "content": {"application/problem+json": {}}}
ERRORS = {code: {**PROBLEM, "description": text} for code, text in (
    (400, "bad request"), (401, "missing or wrong bearer token"), (404, "no such map or plan"),
    (409, "the plan is not finished"), (410, "the plan's map is gone"), (413, "upload or map too large"),
    (415, "unsupported media type"), (422, "invalid input: the detail and field say what"),
    (421, "the Host header names none of the service's allowed hosts"),
    (403, "a page on another origin may not change the service's state"),
    (429, "the queue is full: retry after Retry-After seconds"),
    (507, "the store's quota of maps or bytes is used up: `limit` names it"))}


class Problem9457(Exception):
    def __init__(self, status: int, title: str, detail: str, field: str | None = None, headers: dict | None = None, **extra):
        self.status, self.title, self.detail, self.field, self.headers, self.extra = status, title, detail, field, headers, extra


def json_response(doc: dict, status: int = 200) -> Response:
    """``doc`` as strict JSON, encoded where this is called (a route's thread, not the event loop)."""
    return Response(dumps(doc).encode(), status_code=status, media_type="application/json")


def problem_response(status: int, title: str, detail: str, field: str | None = None, headers=None, **extra) -> JSONResponse:
    return JSONResponse(problem_body(status, title, detail, field, **extra), status_code=status,
                        media_type="application/problem+json", headers=headers)


# -- request and response shapes (units SI; poses [x m, y m, theta rad] in the map frame) --------------

class Body(BaseModel):
    """A request's JSON: every number finite (JSON's 1e309 reads as infinity, and Python's JSON reader takes NaN
    and Infinity), each bounded by its field."""

    model_config = ConfigDict(allow_inf_nan=False)


#: a coordinate in metres (10,000 km either way: anything beyond is a unit mistake, and stays finite through the
#: planners' arithmetic), or an angle in radians
Coordinate = Annotated[float, Field(ge=-1e7, le=1e7)]
#: a robot's dimension in metres
Dimension = Annotated[float, Field(gt=0, le=1e3)]
#: a point of a footprint, [x m, y m] in the chassis frame
FootprintPoint = Annotated[list[Annotated[float, Field(ge=-1e3, le=1e3)]], Field(min_length=2, max_length=2)]
#: the longest name a map may have (characters)
MAX_NAME = 200


class Position(Body):
    x: Coordinate = 0.0
    y: Coordinate = 0.0
    z: Coordinate = 0.0


class Quaternion(Body):
    x: float = Field(0.0, ge=-1.0001, le=1.0001)  # a unit quaternion's parts, with room for rounding
    y: float = Field(0.0, ge=-1.0001, le=1.0001)
    z: float = Field(0.0, ge=-1.0001, le=1.0001)
    w: float = Field(1.0, ge=-1.0001, le=1.0001)


class PoseMsg(Body):
    position: Position = Position()
    orientation: Quaternion = Quaternion()


class GridInfo(Body):
    resolution: float = Field(ge=RESOLUTION_RANGE[0], le=RESOLUTION_RANGE[1], description="metres per cell")
    width: int = Field(gt=0, le=10**7, description="cells along x")
    height: int = Field(gt=0, le=10**7, description="cells along y")
    origin: PoseMsg = Field(default_factory=PoseMsg, description="pose of cell (0, 0)'s corner; yaw must be 0")


class OccupancyGrid(Body):
    """nav_msgs/OccupancyGrid as JSON: ``data`` row-major from cell (0, 0), -1 unknown, 0..100 occupancy."""

    info: GridInfo
    data: list[Annotated[int, Field(ge=-1, le=100)]]
    name: str | None = Field(None, max_length=MAX_NAME)
    unknown: Literal["blocked", "free"] = "blocked"
    occupied_thresh: float = Field(0.65, ge=0, le=1)


#: a 4 x 3 grid at 0.5 m with one wall cell: the upload's JSON example
GRID_EXAMPLE = {"name": "tiny", "info": {"resolution": 0.5, "width": 4, "height": 3,
                                         "origin": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}}},
                "data": [0, 0, 0, 0, 0, 100, 0, 0, 0, 0, 0, 0]}


class FootprintIn(Body):
    """circle (radius), box (length, width, rear: back edge to reference point) or polygon (points), metres."""

    type: Literal["circle", "box", "polygon"]
    radius: Dimension | None = None
    length: Dimension | None = None
    width: Dimension | None = None
    rear: float | None = Field(None, ge=-1e3, le=1e3)
    points: list[FootprintPoint] | None = Field(None, max_length=1000)


class RobotIn(Body):
    """``model`` and its parameters (SI units) as in GET /v1/robots, and a footprint (default: the model's,
    a 0.6 x 0.4 m box for the built-in ones)."""

    model_config = ConfigDict(extra="allow")
    model: Literal[tuple(MODELS)]  # the registered models (wheelplan.steering.models)
    footprint: FootprintIn | None = None


#: the README's example: the shipped parking lot's car parks in its free bay (map_id: the id POST /v1/maps gave)
PLAN_EXAMPLE = {"map_id": "0123456789ab", "robot": {"model": "reeds-shepp", "turning_radius": 2.5, "footprint": {
    "type": "box", "length": 3.6, "width": 1.6, "rear": 0.7}}, "start": [1.8, 8.0, 0.0], "goal": [15.85, 1.5, 1.5708],
    "planner": "lattice", "time_limit": 2.0}


class PlanRequest(Body):
    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [PLAN_EXAMPLE]})
    map_id: str | None = Field(None, max_length=64, description="a stored map's id (exactly one of map_id and map)")
    map: OccupancyGrid | None = Field(None, description="or an inline map (exactly one of map_id and map)")
    robot: RobotIn
    start: list[Coordinate] = Field(min_length=3, max_length=3, description="[x m, y m, theta rad]")
    goal: list[Coordinate] = Field(min_length=3, max_length=3, description="[x m, y m, theta rad]")
    planner: str = Field(DEFAULT_PLANNER, max_length=64)
    time_limit: float = Field(1.0, gt=0, le=86400, description="s (at most the server's limit)")
    seed: int = Field(1, ge=0, le=2**63 - 1)
    step: float = Field(0.05, ge=1e-6, le=1e3, description="m (and rad) between returned poses; made coarser where "
                        "it would return more poses than the server's limit (the answer's `step` is the one used)")
    goal_tolerance: list[Annotated[float, Field(ge=0, le=1e3)]] = Field([0.01, 0.01], min_length=2, max_length=2,
                                                                        description="[m, rad]")
    smooth: Literal["subdivision"] | None = None
    shortcut: Literal["deterministic", "random"] = "deterministic"
    headings: int = Field(16, ge=4, le=1024, description="lattice planners: headings of the generated primitive set")
    heuristic_weight: float = Field(1.0, ge=1.0, le=1e3, description="lattice: stop once the plan is proven within "
                                    "this factor of the lattice optimum (1: improve it until proven optimal or the "
                                    "time limit)")
    non_straight_penalty: float = Field(1.0, ge=1.0, le=1e3, description="lattice: cost factor on turning primitives")
    max_iterations: int | None = Field(None, ge=1, le=10**12, description="lattice: stop after this many expansions")
    trajectory: "TrajectoryIn | None" = Field(None, description="add the path's trajectory to the answer")
    check_execution: "CheckExecutionIn | None" = Field(
        None, description="follow the plan in the simulation on the map and report it in stats.execution")


class TimeScalingIn(Body):
    model_config = ConfigDict(extra="forbid")
    margin: float = Field(DEFAULT_MARGIN, ge=0.0, lt=1.0, description="share of the speed limits kept free for "
                          "the controller (13.3.4)")
    max_accel: float | None = Field(None, ge=1e-6, le=1e6, description="m/s^2 (none: speed changes at once)")
    max_angular_accel: float | None = Field(None, ge=1e-6, le=1e6, description="rad/s^2")

    def scaling(self) -> TimeScaling:
        return TimeScaling(self.margin, self.max_accel, self.max_angular_accel)


class TrajectoryIn(TimeScalingIn):
    rate: float = Field(10.0, ge=1e-3, le=1e4, description="Hz; made lower where it would give more samples than "
                        "the server's pose limit (the answer's `rate` is the one used)")


class NoiseIn(Body):
    model_config = ConfigDict(extra="forbid")
    wheel: float = Field(0.0, ge=0.0, le=1.0, description="relative standard deviation of each wheel's speed per "
                         "control period (the encoders see it)")
    slip: float = Field(0.0, ge=0.0, le=1.0, description="relative standard deviation of the ground's motion "
                        "against each wheel's (the encoders do not see it)")


class CheckExecutionIn(Body):
    """The plan followed ``runs`` times in the simulation on its map (execution.check_execution): the model's
    tracking law, odometry feedback, seeds from ``seed``."""

    model_config = ConfigDict(extra="forbid")
    runs: int = Field(5, ge=1, le=MAX_RUNS)
    noise: NoiseIn = Field(default_factory=lambda: NoiseIn(wheel=DEFAULT_NOISE.wheel, slip=DEFAULT_NOISE.slip))
    rate: float = Field(50.0, ge=1.0, le=1000.0, description="control rate, Hz")
    seed: int = Field(1, ge=0, le=2**62)


SIMULATE_EXAMPLE = {"controller": "nonlinear", "gains": [1.0, 1.0, 1.0], "rate": 50.0,
                    "initial_offset": [0.2, 0.1, 0.1], "noise": {"wheel": 0.02, "slip": 0.01}, "seed": 1}


class SimulateRequest(TimeScalingIn):
    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [SIMULATE_EXAMPLE]})
    controller: Literal["nonlinear", "reference-point", "feedforward-pi"] | None = Field(
        None, description="the tracking law (default: nonlinear, feedforward-pi for an omni robot)")
    gains: list[Annotated[float, Field(ge=0, le=1e4)]] | None = Field(
        None, min_length=1, max_length=3, description="nonlinear k1, k2, k3; reference-point k_p; feedforward-pi k_p, "
        "k_i (the defaults when left out)")
    reference_point: list[Annotated[float, Field(ge=-100, le=100)]] | None = Field(
        None, min_length=2, max_length=2, description="reference-point: [x_r, y_r] m in the chassis frame")
    rate: float = Field(50.0, ge=1.0, le=1000.0, description="control rate, Hz")
    initial_offset: list[Annotated[float, Field(ge=-100, le=100)]] = Field(
        [0.0, 0.0, 0.0], min_length=3, max_length=3, description="[dx m, dy m, dtheta rad] of the true start, in the "
        "start's frame")
    noise: NoiseIn = NoiseIn()
    seed: int = Field(1, ge=0, le=2**63 - 1)
    feedback: Literal["estimate", "truth"] = "estimate"


PlanRequest.model_rebuild()


class MapInfo(BaseModel):
    """A stored map: metres, the map frame (x right, y up), cell (0, 0) at the lower left."""

    model_config = ConfigDict(extra="allow")
    id: str
    name: str
    kind: Literal["grid", "polygons"]
    bounds: list[float] = Field(description="[xmin, ymin, xmax, ymax] in metres")
    occupancy: float = Field(description="fraction of the map that is obstacle")
    resolution: float | None = Field(None, description="metres per cell (grids)")
    origin: list[float] | None = Field(None, description="[x, y] in metres of cell (0, 0)'s lower-left corner (grids)")
    cells: list[int] | None = Field(None, description="[width, height] in cells (grids)")


class SegmentDoc(BaseModel):
    kind: Literal["L", "R", "S", "spin", "twist"]
    direction: int = Field(description="+1 forward, -1 reverse")
    length: float = Field(description="m travelled by the reference point")
    angle: float = Field(description="rad of heading change, counter-clockwise positive")
    duration: float = Field(description="s at the model's limits")
    start: list[float] = Field(description="[x m, y m, theta rad]")
    end: list[float] = Field(description="[x m, y m, theta rad]")
    controls: dict[str, float] = Field(description="body twist v_x, v_y (m/s) and omega (rad/s)")


class PlanDocument(BaseModel):
    """A plan's result (plan.json's schema): poses in the map frame, SI units."""

    model_config = ConfigDict(extra="allow")
    id: str | None = None
    state: str | None = Field(None, description="queued, starting (waiting for the planning workers to start), "
                              "running, done, failed, cancelled")
    status: Outcome | None = Field(None, description="how the plan ended")
    reason: str | None = None
    error_code: int | None = Field(None, description="nav2 ComputePathToPose error code (0 = NONE)")
    error_msg: str | None = None
    cost: float | None = Field(None, description="m for the cars, s for diff drive and omni")
    length: float | None = Field(None, description="m")
    duration: float | None = Field(None, description="s")
    cusps: int | None = None
    segments: list[SegmentDoc] | None = None
    poses: list | None = Field(None, description="[x m, y m, theta rad] every `step` m (and rad); nav_msgs PoseStamped with ?format=nav_msgs")


def grid_from_msg(g: OccupancyGrid, max_cells: int) -> Map:
    info = g.info
    if info.width * info.height > max_cells:
        raise Problem9457(413, "Map too large", f"{info.width} x {info.height} cells is over the limit of {max_cells}", "info")
    if len(g.data) != info.width * info.height:
        raise Problem9457(422, "Invalid map", f"data has {len(g.data)} values, width x height is {info.width * info.height}", "data")
    q = info.origin.orientation
    if abs(q.z) > 1e-9 or abs(q.x) > 1e-9 or abs(q.y) > 1e-9:
        raise Problem9457(422, "Invalid map", "only an origin without rotation is supported", "info.origin.orientation")
    d = np.asarray(g.data, dtype=np.int64).reshape(info.height, info.width)
    if d.min() < -1 or d.max() > 100:
        raise Problem9457(422, "Invalid map", "data values must be -1 (unknown) or 0..100", "data")
    unknown = d < 0
    occ = d >= 100 * g.occupied_thresh
    if g.unknown == "blocked":
        occ |= unknown
    return Map.from_grid(occ, info.resolution, (info.origin.position.x, info.origin.position.y), unknown, g.name or "occupancy grid")


def upload_name(given: str | None) -> str:
    """An uploaded part's file name as the file it is written to: its last component, 1 to MAX_NAME bytes, not
    '.' or '..', no control characters; else a 422 naming the part."""
    name = os.path.basename((given or "map").replace("\\", "/"))
    if (name in ("", ".", "..") or len(name.encode()) > MAX_NAME
            or any(ord(c) < 32 or ord(c) == 127 for c in name)):
        raise Problem9457(422, "Invalid upload", f"the part named {quoted(given)} needs a file name of 1 to "
                          f"{MAX_NAME} bytes, not '.' or '..', without control characters", "file")
    return name


def robot_from_request(r: RobotIn) -> Robot:
    params = {k: v for k, v in (r.model_extra or {}).items()}
    for k, v in params.items():  # the model's parameters come as extra fields: bounded here, named by the model
        number = isinstance(v, (int, float)) and not isinstance(v, bool)
        if len(k) > 64 or not (number and math.isfinite(v) or isinstance(v, str) and len(v) <= 64):
            raise Problem9457(422, "Invalid robot", f"robot.{k[:64]}: a model parameter must be a finite number "
                              f"(its range is the model's) or a short name, got {quoted(v)}", f"robot.{k[:64]}")
    fp = None
    if r.footprint is not None:
        f = r.footprint
        need = {"circle": ("radius",), "box": ("length", "width"), "polygon": ("points",)}[f.type]
        for k in need:
            if getattr(f, k) is None:
                raise Problem9457(422, "Invalid robot", f"a {f.type} footprint needs '{k}'", f"robot.footprint.{k}")
        fp = footprint_from(f.model_dump())
    return Robot(r.model, params, fp)


def nav_msgs_path(doc: dict) -> dict:
    """The plan's poses as nav_msgs/Path JSON (frame 'map', orientation as a quaternion about z)."""
    poses = [{"header": {"frame_id": "map"},
              "pose": {"position": {"x": x, "y": y, "z": 0.0},
                       "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(t / 2), "w": math.cos(t / 2)}}}
             for x, y, t in doc.get("poses") or []]
    return {"header": {"frame_id": "map", "stamp": {"sec": 0, "nanosec": 0}}, "poses": poses}


class Metrics:
    """Prometheus text counters: requests, request and plan durations, worker crashes, queue length."""

    def __init__(self):
        self.lock = threading.Lock()
        self.requests = defaultdict(int)
        self.req_time = defaultdict(float)
        self.req_count = defaultdict(int)
        self.plans = defaultdict(int)
        self.plan_time = defaultdict(float)
        self.crashes = 0

    def render(self, queue: int) -> str:
        lines = ["# TYPE wheelplan_http_requests_total counter"]
        with self.lock:
            for (m, p, s), n in sorted(self.requests.items()):
                lines.append(f'wheelplan_http_requests_total{{method="{m}",path="{p}",status="{s}"}} {n}')
            lines.append("# TYPE wheelplan_http_request_duration_seconds summary")
            for p, t in sorted(self.req_time.items()):
                lines.append(f'wheelplan_http_request_duration_seconds_sum{{path="{p}"}} {t:.6f}')
                lines.append(f'wheelplan_http_request_duration_seconds_count{{path="{p}"}} {self.req_count[p]}')
            lines.append("# TYPE wheelplan_plans_total counter")
            lines.append("# TYPE wheelplan_plan_duration_seconds summary")
            for (pl, st), n in sorted(self.plans.items()):
                lines.append(f'wheelplan_plans_total{{planner="{pl}",status="{st}"}} {n}')
                lines.append(f'wheelplan_plan_duration_seconds_sum{{planner="{pl}",status="{st}"}} {self.plan_time[(pl, st)]:.6f}')
                lines.append(f'wheelplan_plan_duration_seconds_count{{planner="{pl}",status="{st}"}} {n}')
            lines.append("# TYPE wheelplan_worker_crashes_total counter")
            lines.append(f"wheelplan_worker_crashes_total {self.crashes}")
        lines.append("# TYPE wheelplan_queue_length gauge")
        lines.append(f"wheelplan_queue_length {queue}")
        return "\n".join(lines) + "\n"


class BodyTooLarge(Exception):
    """A request body went past its cap while it was read."""

    def __init__(self, cap: int):
        self.cap = cap


class BodyLimit:
    """ASGI middleware: every request body capped while it streams in (chunked bodies too, which declare no
    length): a declared Content-Length over the cap is answered 413 before a byte is read; a body that grows past
    it stops being read at once (BodyTooLarge, answered 413 by the application)."""

    def __init__(self, app, cap: int):
        self.app, self.cap = app, cap

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        declared = dict(scope.get("headers") or ()).get(b"content-length", b"")
        if declared.isdigit() and int(declared) > self.cap:
            response = problem_response(413, "Request too large", f"{int(declared)} bytes is over the limit of "
                                        f"{self.cap}")
            return await response(scope, receive, send)
        seen = 0

        async def limited():
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.cap:
                    raise BodyTooLarge(self.cap)
            return message

        return await self.app(scope, limited, send)


#: JSON bodies larger than this are read in the decoding process (api/decoding.py), the others on the event loop
OFF_LOOP_BYTES = 256 * 1024


def docs_policy(page: str) -> str:
    """The Content-Security-Policy of the API documentation's page: the service's own policy, and the page's one
    inline script (Swagger UI's start) by its hash."""
    import base64
    import hashlib
    import re

    hashes = [base64.b64encode(hashlib.sha256(code.encode()).digest()).decode()
              for code in re.findall(r"<script>(.*?)</script>", page, re.S)]
    scripts = " ".join(f"'sha256-{h}'" for h in hashes)
    return CSP.replace("default-src 'self';", f"default-src 'self'; script-src 'self' {scripts}; "
                       "style-src 'self' 'unsafe-inline';")


def with_schemas(app: FastAPI, *models: type[BaseModel]) -> None:
    """Put ``models`` (and the models they use) in the app's OpenAPI components, for the routes that read their
    bodies themselves (create_app's read_body) and name them by $ref."""
    make = app.openapi

    def openapi():
        if app.openapi_schema is None:
            spec = make()
            schemas = spec.setdefault("components", {}).setdefault("schemas", {})
            for m in models:
                js = m.model_json_schema(ref_template="#/components/schemas/{model}")
                schemas.update(js.pop("$defs", {}))
                schemas[m.__name__] = js
        return app.openapi_schema

    app.openapi = openapi


def create_app(db: str = "wheelplan.db", workers: int = 2, token: str | None = None, limits: Limits | None = None,
               fault_hook: bool = False, executor: str | None = None,
               allowed_hosts: Iterable[str] = LOCAL_HOSTS) -> FastAPI:
    """The service.  ``executor``: tcp://HOST:PORT of a Dask scheduler to plan on (planner.dask_pool; a stored
    map travels to its workers once), else this machine's planning workers.  ``allowed_hosts``: the names a
    request's Host may give (api.guard; "*" for any).  ``fault_hook`` (tests only): a plan request with header
    'X-Wheelplan-Fault: segfault' crashes its worker."""
    limits = limits or Limits()
    store = Store(db, cache_bytes=limits.map_cache_bytes)
    # uploads are written beside the database, not in the system's temporary folder: what a killed service
    # left there is swept now
    uploads = f"{db}.uploads" if db != ":memory:" else tempfile.mkdtemp(prefix="wheelplan-uploads-")
    shutil.rmtree(uploads, ignore_errors=True)
    os.makedirs(uploads, exist_ok=True)
    store.fail_unfinished("the service stopped while this plan was queued or running")
    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="plan")
    decoder = Decoder(limits.decode_seconds, limits.decode_memory)  # large bodies and uploaded map files are read in its process
    state = {"pending": 0}
    cancels: dict[str, threading.Event] = {}
    lock = threading.Lock()
    metrics = Metrics()
    cluster: dict = {"pool": None, "lock": threading.Lock()}

    def planning_ready() -> bool:
        if executor:
            return cluster["pool"] is not None
        return is_ready()

    def start_planning():
        """This machine's planning workers, or the connection to the Dask cluster (once)."""
        if not executor:
            start_workers()
            return
        with cluster["lock"]:
            if cluster["pool"] is None:
                from wheelplan.planner.dask_pool import DaskPool

                cluster["pool"] = DaskPool(executor)

    def run_plan(problem: Problem, cancel: threading.Event, fault: str | None, map_id: str | None):
        if not executor:
            return solve(problem, cancel=cancel, _fault=fault)
        dask_pool = cluster["pool"]
        if map_id is not None:
            dask_pool.share_map(map_id, problem.map)
        return dask_pool.solve(problem, cancel, map_key=map_id, _fault=fault)

    @contextlib.asynccontextmanager
    async def lifespan(app):
        def warm():
            t0 = time.perf_counter()
            log.info(f"connecting to the Dask scheduler at {executor}" if executor else
                     "starting the planning workers (a first run compiles the kernels: up to a minute)")
            try:
                start_planning()
            except (RuntimeError, OSError) as e:
                log.error("the planning workers did not start: %s", e)
                return
            log.info("planning workers ready in %.1f s", time.perf_counter() - t0)

        threading.Thread(target=warm, name="zygote-start", daemon=True).start()  # warm before the first plan
        threading.Thread(target=decoder.start, name="decoder-start", daemon=True).start()
        yield
        decoder.close()
        for ev in list(cancels.values()):  # stop the running plans' workers
            ev.set()
        pool.shutdown(wait=False, cancel_futures=True)
        if cluster["pool"] is not None:
            cluster["pool"].close()
        if db == ":memory:":
            shutil.rmtree(uploads, ignore_errors=True)

    app = FastAPI(title="wheelplan", version="1.0", lifespan=lifespan, responses=ERRORS, docs_url=None,
                  redoc_url=None,
                  description="Motion planning for wheeled robots. Units are SI; poses are [x m, y m, theta rad] in the map frame.")
    # the page and the API's documentation, with every asset served from here: the service runs where there is
    # no internet
    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    app.mount("/docs-assets", StaticFiles(directory=swagger_ui_bundle.swagger_ui_path), name="docs-assets")

    @app.get("/", include_in_schema=False)
    def page():
        return FileResponse(os.path.join(STATIC, "index.html"), headers={"Cache-Control": "no-cache"})

    docs_page = get_swagger_ui_html(openapi_url="/openapi.json", title="wheelplan API",
                                    swagger_js_url="/docs-assets/swagger-ui-bundle.js",
                                    swagger_css_url="/docs-assets/swagger-ui.css",
                                    swagger_favicon_url="/docs-assets/favicon-32x32.png")

    @app.get("/docs", include_in_schema=False)
    def docs():
        return docs_page

    with_schemas(app, PlanRequest, SimulateRequest)
    app.add_middleware(BodyLimit, cap=limits.upload_bytes)
    app.add_middleware(Guard, hosts=allowed_hosts, csp={"/docs": docs_policy(docs_page.body.decode())})

    @app.exception_handler(BodyTooLarge)
    async def _big(request, e: BodyTooLarge):
        return problem_response(413, "Request too large", f"the body went past the limit of {e.cap} bytes")

    def check_token(request: Request) -> None:
        scheme, _, given = request.headers.get("authorization", "").partition(" ")
        # the scheme is case-insensitive (RFC 9110 11.1); the token is compared in constant time
        if token and not (scheme.lower() == "bearer" and hmac.compare_digest(given.strip().encode(), token.encode())):
            raise Problem9457(401, "Unauthorized", "this service needs 'Authorization: Bearer <token>'",
                              headers={"WWW-Authenticate": "Bearer"})

    if token:  # the OpenAPI document then names the scheme (Swagger UI's Authorize button sends it)
        bearer = HTTPBearer(auto_error=False, description="the token the service was started with (--token)")

        def auth(request: Request, _=Security(bearer)):
            check_token(request)
    else:
        def auth(request: Request):
            check_token(request)

    @app.exception_handler(Problem9457)
    async def _p(request, e: Problem9457):
        return problem_response(e.status, e.title, e.detail, e.field, e.headers, **e.extra)

    @app.exception_handler(RequestValidationError)
    async def _v(request, e: RequestValidationError):
        err = e.errors()[0] if e.errors() else {}
        if err.get("type") == "json_invalid":  # not JSON at all: the client's syntax, not a field's value
            at = next((x for x in err.get("loc", ()) if isinstance(x, int)), None)
            where = f" at character {at}" if at is not None else ""
            return problem_response(400, "Invalid JSON", f"the body is not valid JSON{where}: "
                                    f"{(err.get('ctx') or {}).get('error', err.get('msg', ''))}")
        if tuple(err.get("loc", ())) == ("body",):  # no body, or one that is not a JSON object
            return problem_response(422, "Invalid request", "expected a JSON object body "
                                    "(Content-Type: application/json)")
        loc = ".".join(str(x) for x in err.get("loc", ()) if x != "body")
        return problem_response(422, "Invalid request", f"{loc or 'request'}: {err.get('msg', 'invalid')}", loc or None)

    @app.exception_handler(ValueError)  # MapFormatError, PlannerError, SteeringError
    async def _e(request, e: ValueError):
        return problem_response(422, "Invalid input", str(e))

    @app.exception_handler(shapely.errors.GEOSException)
    async def _g(request, e: Exception):
        return problem_response(422, "Invalid geometry", f"the geometry cannot be read: {e}")

    @app.exception_handler(RecursionError)
    async def _r(request, e: RecursionError):
        return problem_response(400, "Invalid request", "the request nests too deeply to read")

    @app.exception_handler(Exception)
    async def _last(request, e: Exception):  # a bug of ours: logged, and answered as a problem document
        log.exception("unexpected error on %s %s", request.method, request.url.path)
        return problem_response(500, "Internal error", f"an unexpected {type(e).__name__}; the server has logged it")

    @app.exception_handler(StarletteHTTPException)
    async def _h(request, e: StarletteHTTPException):
        if isinstance(e.__cause__, BodyTooLarge):  # FastAPI wraps what stops its reading of a body in a 400
            return await _big(request, e.__cause__)
        title = {404: "Not found", 405: "Method not allowed"}.get(e.status_code, "HTTP error")
        headers = getattr(e, "headers", None)
        if e.status_code == 405:  # every method of every route at this path (Starlette names the first route's)
            allowed = set()
            for route in app.routes:
                match, _ = route.matches({**request.scope, "method": "GET"})
                if match != Match.NONE and getattr(route, "methods", None):
                    allowed |= route.methods
            headers = {"Allow": ", ".join(sorted(allowed))}
            detail = f"{request.method} is not a method of {request.url.path[:200]}; it has {headers['Allow']}"
            return problem_response(405, title, detail, headers=headers)
        return problem_response(e.status_code, title, str(e.detail), headers=headers)

    @app.middleware("http")
    async def count(request: Request, call_next):
        t = time.perf_counter()
        response = await call_next(request)
        route = request.scope.get("route")
        path = getattr(route, "path", "unmatched")
        took = time.perf_counter() - t
        client = request.client.host if request.client else "-"
        access.info("%s %s %s %d %.1f ms", client, request.method, request.url.path[:200], response.status_code,
                    1e3 * took)
        with metrics.lock:
            metrics.requests[(request.method, path, response.status_code)] += 1
            metrics.req_time[path] += time.perf_counter() - t
            metrics.req_count[path] += 1
        return response

    @app.get("/livez")
    def livez():
        return {"status": "ok"}

    @app.get("/readyz")
    def readyz():
        return {"status": "ok", "workers": workers, "queue": state["pending"],
                "planning": "ready" if planning_ready() else "starting", "token_required": bool(token),
                "executor": "dask" if executor else "local"}

    @app.get("/metrics", response_class=PlainTextResponse, dependencies=[Depends(auth)])
    def prometheus():
        return metrics.render(state["pending"])

    @app.get("/v1/planners", dependencies=[Depends(auth)])
    def planners():
        return {"planners": list(PLANNERS), "default": DEFAULT_PLANNER, "aliases": dict(ALIASES)}

    @app.get("/v1/robots", dependencies=[Depends(auth)])
    def robots():
        return {"models": [{"model": m.name, "summary": m.summary, "footprint": m.footprint,
                            "parameters": {p.name: {"default": p.default, "unit": p.unit, "help": p.help,
                                                    **({"choices": list(p.choices)} if p.choices else {})}
                                           for p in m.parameters}}
                           for m in MODELS.values()],
                "footprints": {"circle": ["radius"], "box": ["length", "width", "rear"], "polygon": ["points"]}}

    # -- maps ------------------------------------------------------------------------------------

    def _store_map(m: Map, name: str, info: dict | None = None, zones=None):
        """Check and store a map read from an upload (``info`` its summary, when the decoding process made it);
        called off the event loop: encoding a large grid takes a while."""
        b = np.asarray(m.bounds, dtype=np.float64)
        if not np.isfinite(b).all() or b[2] <= b[0] or b[3] <= b[1]:
            raise Problem9457(422, "Invalid map", f"the map's bounds must be finite and not empty, got {m.bounds}",
                              "file")
        if not m.is_grid:  # a polygon map is rasterised for the planners: its extent in cells is bounded too
            w, h = float(b[2] - b[0]), float(b[3] - b[1])  # finite differences of finite bounds may still be inf
            cells = (w / POLYGON_RESOLUTION) * (h / POLYGON_RESOLUTION) if math.isfinite(w * h) else math.inf
            if not cells <= limits.map_cells:
                raise Problem9457(413, "Map too large", f"{w:.6g} x {h:.6g} m is {cells:.3g} cells at "
                                  f"{POLYGON_RESOLUTION} m, over the limit of {limits.map_cells}", "file")
        info = info or map_summary(m)
        if not math.isfinite(info["occupancy"]):
            raise Problem9457(422, "Invalid map", "the map's obstacles have no finite area (coordinates out of range)",
                              "file")
        try:
            mid = store.add_map(m, name, info, limits.max_maps, limits.max_stored_bytes, zones)
        except StoreFull as e:
            raise Problem9457(507, "Store full", str(e), limit=e.limit) from None
        return JSONResponse({"id": mid, "name": name, **info}, status_code=201, headers={"Location": f"/v1/maps/{mid}"})

    upload_body = {"requestBody": {"required": True, "content": {
        "multipart/form-data": {"schema": {"type": "object", "required": ["file"], "properties": {
            "file": {"type": "array", "items": {"type": "string", "format": "binary"},
                     "description": "the map file(s): a ROS YAML with its image, or one file maps.load reads"},
            "speed_zones": {"type": "array", "items": {"type": "string", "format": "binary"},
                            "description": "a speed mask (a ROS YAML in mode scale or raw with its image, as nav2's "
                                           "speed filter reads it): the plans' trajectories keep to it"},
            "keepout": {"type": "array", "items": {"type": "string", "format": "binary"},
                        "description": "a keepout mask (a ROS YAML with its image, or a grid file): its occupied "
                                       "cells become obstacles the whole footprint keeps out of"},
            "unknown": {"type": "string", "enum": ["blocked", "free"]}, "cell_size": {"type": "number"},
            "scale": {"type": "number"}, "resolution": {"type": "number"}, "threshold": {"type": "number"}}}},
        "application/json": {"schema": OccupancyGrid.model_json_schema(ref_template="#/components/schemas/{model}"),
                             "example": GRID_EXAMPLE}}}}

    @app.post("/v1/maps", status_code=201, dependencies=[Depends(auth)], openapi_extra=upload_body,
              responses={201: {"model": MapInfo, "description": "stored; Location names it"}})
    async def upload_map(request: Request):
        """multipart: file(s) (a ROS YAML with its image, or one file of any format maps.load reads) and the
        map options as form fields (unknown, cell_size, scale, resolution, threshold); or JSON nav_msgs/OccupancyGrid."""
        size = int(request.headers.get("content-length") or 0)
        if size > limits.upload_bytes:
            raise Problem9457(413, "Upload too large", f"{size} bytes is over the limit of {limits.upload_bytes}")
        ctype = request.headers.get("content-type", "")
        if ctype.startswith("application/json"):
            try:  # in the decoding process, as large as it may be: decoding and validating it hold the GIL
                grid, m = await read_body(request, OccupancyGrid, "Invalid map")
            except RequestValidationError as e:
                err = e.errors()[0]
                if err["type"] == "json_invalid":
                    raise Problem9457(400, "Invalid JSON", f"{err['ctx']['error']} (character {err['loc'][1]})") from None
                loc = ".".join(str(x) for x in err["loc"][1:])
                raise Problem9457(422, "Invalid map", f"{loc}: {err['msg']}", loc) from None
            return await asyncio.to_thread(_store_map, m, grid.name or "occupancy grid")
        if not ctype.startswith("multipart/form-data"):
            raise Problem9457(415, "Unsupported media type", "send multipart/form-data files or an application/json OccupancyGrid")
        form = await request.form()
        files = [v for v in form.getlist("file") if hasattr(v, "filename")]
        masks = [v for v in form.getlist("keepout") if hasattr(v, "filename")]
        speeds = [v for v in form.getlist("speed_zones") if hasattr(v, "filename")]
        if not files:
            raise Problem9457(422, "Invalid map", "no file: send the map as form field 'file'", "file")
        fields = (("unknown", str), ("cell_size", float), ("scale", float), ("resolution", float), ("threshold", float))
        for k in form.keys():  # refused as unknown JSON fields are, not ignored
            if k not in ("file", "keepout", "speed_zones") and k not in dict(fields):
                raise Problem9457(422, "Invalid map option", f"unknown form field {k[:64]!r}; the fields are file, "
                                  "keepout, speed_zones, " + ", ".join(name for name, _ in fields), k[:64])
        options: dict[str, Any] = {}
        for k, typ in fields:
            if form.get(k) not in (None, ""):
                try:
                    options[k] = typ(form.get(k))
                except ValueError:
                    raise Problem9457(422, "Invalid map option", f"{k} must be a {typ.__name__}", k) from None
        groups = {"file": files, "keepout": masks, "speed_zones": speeds}
        named: dict[str, list[str]] = {part: [] for part in groups}
        seen: set[str] = set()
        for part, given in groups.items():
            for f in given:
                n = upload_name(f.filename)
                if n in seen:
                    raise Problem9457(422, "Invalid upload", f"two parts are named {n!r}: each file of an upload "
                                      "needs a name of its own", part)
                seen.add(n)
                named[part].append(n)
        # the file a part's files are read by: its YAML (which names its image), else its one file
        main, mask, speed = (next((n for n in ns if n.lower().endswith((".yaml", ".yml"))), ns[0]) if ns else None
                             for ns in named.values())
        if "max_cells" in maps.load_options(main):
            options.setdefault("max_cells", limits.map_cells)
        options["confined"] = True  # an upload reads nothing but the files that came with it
        with tempfile.TemporaryDirectory(dir=uploads) as d:  # under the data folder: swept at start-up
            total = 0
            for f, n in zip(files + masks + speeds, [n for ns in named.values() for n in ns]):
                data = await f.read()
                total += len(data)
                if total > limits.upload_bytes:
                    raise Problem9457(413, "Upload too large", f"over the limit of {limits.upload_bytes} bytes")
                with open(os.path.join(d, n), "wb") as out:
                    out.write(data)
            if mask is not None:  # a keepout mask, read as the map is (confined to the upload's files)
                options["keepout"] = os.path.join(d, mask)
            try:  # in the decoding process: a large image or polygon file holds the GIL while it is read
                got = await decoder.run(load_map, os.path.join(d, main), options,
                                        None if speed is None else os.path.join(d, speed))
            except DecodeError as e:
                got = ("invalid", e.kind in ("time", "memory"), f"{main}: {e}")
            if got[0] != "ok":  # MapFormatError and the readers' others: named by the upload, not our path
                status, title = (413, "Map too large") if got[1] else (422, "Invalid map")
                raise Problem9457(status, title, got[2].replace(os.path.join(d, ""), "").replace(d, ""), "file")
        return await asyncio.to_thread(_store_map, got[1], main, got[2], got[3])

    @app.get("/v1/maps", dependencies=[Depends(auth)])
    def list_maps():
        return {"maps": store.list_maps()}

    def _found(thing, kind: str, key: str):
        if thing is None:
            raise Problem9457(404, "Not found", f"no {kind} {key!r}", f"{kind}_id")
        return thing

    def _map_or_404(mid: str) -> Map:
        return _found(store.get_map(mid), "map", mid)

    @app.get("/v1/maps/{mid}", dependencies=[Depends(auth)], responses={200: {"model": MapInfo}})
    def get_map(mid: str):
        _map_or_404(mid)
        return store.map_info(mid)

    @app.get("/v1/maps/{mid}/picture.{ext}", dependencies=[Depends(auth)])
    async def map_picture(mid: str, ext: Literal["png", "svg"]):
        from wheelplan.api.render import save_map_picture

        m = _map_or_404(mid)
        with tempfile.TemporaryDirectory() as d:
            out = os.path.join(d, f"map.{ext}")
            await asyncio.to_thread(save_map_picture, m, out, store.map_info(mid)["name"])
            data = open(out, "rb").read()
        return Response(data, media_type="image/png" if ext == "png" else "image/svg+xml")

    @app.get("/v1/maps/{mid}/cells.png", dependencies=[Depends(auth)],
             responses={200: {"content": {"image/png": {}}, "description": "the cells, north up"}})
    async def map_cells(mid: str):
        """The map as an image covering exactly its `bounds`, north up, for drawing it to scale: occupied cells
        dark, unknown grey, free white; a pixel a cell (a block of cells beyond 4,096 a side; polygon maps
        rasterised)."""
        from wheelplan.api.render import cells_png

        data = await asyncio.to_thread(cells_png, _map_or_404(mid))
        return Response(data, media_type="image/png", headers={"Cache-Control": "private, max-age=3600"})

    @app.delete("/v1/maps/{mid}", status_code=204, dependencies=[Depends(auth)])
    def delete_map(mid: str):
        if not store.delete_map(mid):
            raise Problem9457(404, "Not found", f"no map {mid!r}", "map_id")
        return Response(status_code=204)

    # -- plans -----------------------------------------------------------------------------------

    async def read_body(request: Request, model: type[BaseModel], title: str = "Invalid request"):
        """The request's JSON body as ``model`` (without its grid's cells) and its grid (a PlanRequest's inline
        map, an OccupancyGrid) as a Map or None: api.decoding.decode_json, in the decoding process for a body
        over OFF_LOOP_BYTES (decoding and validating an inline map hold the GIL), else here.  What is wrong
        raised as FastAPI's own validation raises it (RequestValidationError), or as Problem9457.  The body must
        say it is JSON: a page on another origin can send text/plain without asking its browser (CSRF)."""
        ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
        if ctype != "application/json" and not (ctype.startswith("application/") and ctype.endswith("+json")):
            raise Problem9457(415, "Unsupported media type", f"the body must be sent as Content-Type: "
                              f"application/json, not {quoted(ctype) if ctype else 'without one'}", "Content-Type")
        raw = await request.body()
        if not raw:
            raise RequestValidationError([{"type": "missing", "loc": ("body",), "msg": "Field required"}])
        if len(raw) <= OFF_LOOP_BYTES:
            got = decode_json(raw, model.__name__, limits.map_cells)
        else:
            try:
                got = await decoder.run(decode_json, raw, model.__name__, limits.map_cells)
            except DecodeError as e:
                if e.kind in ("time", "memory"):
                    raise Problem9457(413, "Request too large", f"the body could not be read: {e}") from None
                raise Problem9457(422, title, f"the body could not be read: {e}") from None
        kind = got[0]
        if kind == "json":
            raise RequestValidationError([{"type": "json_invalid", "loc": ("body", got[1]), "msg": "JSON decode error",
                                           "ctx": {"error": got[2]}}])
        if kind == "deep":
            raise RecursionError
        if kind == "invalid":
            raise RequestValidationError([{**e, "loc": ("body", *e["loc"])} for e in got[1]])
        if kind == "problem":
            raise Problem9457(*got[1:])
        return got[1], got[2]

    def _problem(req: PlanRequest, inline: Map | None) -> tuple[Problem, str | None]:
        if (req.map_id is None) == (inline is None):
            raise Problem9457(422, "Invalid request", "give exactly one of map_id and map", "map_id")
        m = _map_or_404(req.map_id) if req.map_id is not None else inline
        if req.time_limit > limits.time_limit:
            raise Problem9457(422, "Invalid request", f"time_limit {req.time_limit:g} s is over the limit of {limits.time_limit:g} s",
                              "time_limit")
        try:
            robot = robot_from_request(req.robot)
            if m.is_grid:  # a footprint whose masks would not fit: refused before the world is built
                check_footprint(robot.footprint, m.resolution)
        except ValueError as e:
            raise Problem9457(422, "Invalid robot", str(e), "robot.footprint" if isinstance(
                e, maps.FootprintTooLarge) else "robot") from None
        try:
            p = Problem(m, robot, tuple(req.start), tuple(req.goal), planner=req.planner, time_limit=req.time_limit,
                        seed=req.seed, goal_tolerance=tuple(req.goal_tolerance), smooth=req.smooth, shortcut=req.shortcut,
                        headings=req.headings, heuristic_weight=req.heuristic_weight,
                        non_straight_penalty=req.non_straight_penalty, max_iterations=req.max_iterations)
        except ValueError as e:
            field = getattr(e, "field", None)  # PlannerError names it
            extra = {"error_code": NAV2_INVALID_PLANNER} if field == "planner" else {}
            raise Problem9457(422, "Invalid request", str(e), field, **extra) from None
        return p, req.map_id

    def _check_execution(problem: Problem, path, check: CheckExecutionIn, scaling: TimeScalingIn | None,
                         zones=None) -> dict:
        """The plan followed in the simulation on its map: stats.execution, or why it could not be."""
        from wheelplan.execution import ExecutionError, check_execution
        from wheelplan.maps.collision import CollisionWorld

        try:
            got = check_execution(path, problem.robot.steering, CollisionWorld(problem.map, problem.robot.footprint),
                                  check.runs, Noise(check.noise.wheel, check.noise.slip), check.rate, check.seed,
                                  None if scaling is None else scaling.scaling(), limits.sim_periods, zones)
        except ExecutionError as e:
            return {"error": str(e), "field": f"check_execution.{e.field}" if e.field else "check_execution"}
        return got.document()

    def _run(pid: str, problem: Problem, step: float, fault: str | None, trajectory: TrajectoryIn | None = None,
             map_id: str | None = None, check: CheckExecutionIn | None = None):
        try:
            if not planning_ready():  # the first plans after start-up wait for the planning workers, visibly
                store.set_plan(pid, "starting")
                log.info("plan %s waits for the planning workers to start", pid)
                start_planning()
            store.set_plan(pid, "running")
            r = run_plan(problem, cancels[pid], fault, map_id)
            # the map's speed zones, for what follows the path in time
            timed = trajectory is not None or check is not None
            zones = store.get_speed_zones(map_id) if map_id is not None and timed else None
            doc = plan_document(problem, r, step, max_poses=limits.poses, max_samples=limits.trajectory_samples,
                                zones=zones,
                                trajectory_rate=None if trajectory is None else trajectory.rate,
                                scaling=None if trajectory is None else trajectory.scaling())
            doc["id"] = pid
            if check is not None and r.path is not None:
                doc["stats"]["execution"] = _check_execution(problem, r.path, check, trajectory, zones)
            with metrics.lock:
                metrics.plans[(problem.planner, r.status.value)] += 1
                metrics.plan_time[(problem.planner, r.status.value)] += r.stats.wall_time
                metrics.crashes += r.status == Outcome.CRASHED
            store.set_plan(pid, PLAN_STATE.get(r.status, "done"), doc)
            return doc
        except Exception as e:  # never lose a plan to a bug
            doc = {"id": pid, **failed_document(f"{type(e).__name__}: {e}", str(e))}
            store.set_plan(pid, "failed", doc)
            return doc
        finally:
            with lock:
                state["pending"] -= 1
                cancels.pop(pid, None)

    plan_body = {"requestBody": {"required": True, "content": {
        "application/json": {"schema": {"$ref": "#/components/schemas/PlanRequest"}}}}}

    @app.post("/v1/plans", dependencies=[Depends(auth)], openapi_extra=plan_body,
              responses={200: {"model": PlanDocument, "description": "the plan (or nav_msgs/Path with ?format=nav_msgs)"},
                         202: {"description": "accepted, poll Location"}})
    async def create_plan(request: Request, format: Literal["plan", "nav_msgs"] = "plan",
                          prefer: str | None = Header(None, description="'respond-async': answer 202 at once, with "
                                                      "Location: /v1/plans/{id} to poll (RFC 7240)")):
        """Plan; with 'Prefer: respond-async' answers 202 at once with Location: /v1/plans/{id}."""
        req, inline = await read_body(request, PlanRequest)
        problem, map_id = await asyncio.to_thread(_problem, req, inline)  # a stored map is read off the loop
        fault = request.headers.get("x-wheelplan-fault") if fault_hook else None
        with lock:
            if state["pending"] >= limits.queue:
                raise Problem9457(429, "Too many requests", f"{state['pending']} plans are queued or running; try again",
                                  headers={"Retry-After": "1"})
            state["pending"] += 1
        pid = store.add_plan(map_id, req.model_dump(exclude={"map"}))
        cancels[pid] = threading.Event()
        fut = pool.submit(_run, pid, problem, req.step, fault, req.trajectory, map_id, req.check_execution)
        if "respond-async" in (prefer or ""):
            return JSONResponse({"id": pid, "state": "queued"}, status_code=202, headers={"Location": f"/v1/plans/{pid}"})
        doc = await asyncio.wrap_future(fut)
        # a large document is made JSON in a thread: on the event loop it would hold every other request up
        return await asyncio.to_thread(json_response, nav_msgs_path(doc) if format == "nav_msgs" else doc)

    def _plan_or_404(pid: str) -> dict:
        return _found(store.get_plan(pid), "plan", pid)

    @app.get("/v1/plans", dependencies=[Depends(auth)])
    def list_plans(request: Request, limit: int = Query(50, ge=1, le=1000, description="plans a page"),
                   offset: int = Query(0, ge=0, le=10**12, description="plans skipped, newest first"),
                   state: Literal["queued", "starting", "running", "done", "failed", "cancelled"] | None = Query(
                       None, description="only plans in this state"),
                   map_id: str | None = Query(None, max_length=64, description="only plans on this stored map")):
        """The plans, newest first: id, state, outcome (status and nav2 error_code once finished), planner, map,
        times in ISO 8601 (UTC); ``total`` matching, and ``next``, the next page's URL (null on the last)."""
        plans, total = store.list_plans(limit, offset, state, map_id)
        nxt = None
        if offset + len(plans) < total:
            query = {**request.query_params, "offset": offset + len(plans), "limit": limit}
            nxt = f"{request.url.path}?{urllib.parse.urlencode(query)}"
        return {"plans": plans, "total": total, "offset": offset, "limit": limit, "next": nxt}

    @app.get("/v1/plans/{pid}", dependencies=[Depends(auth)], responses={200: {"model": PlanDocument}})
    def get_plan(pid: str, format: Literal["plan", "nav_msgs"] = "plan"):
        p = _plan_or_404(pid)
        if p["state"] in ("queued", "starting", "running"):
            return {"id": pid, "state": p["state"]}
        doc = p["result"] or {}
        # made JSON here, in the thread this route runs in: FastAPI would encode a returned dict on the event loop
        return json_response(nav_msgs_path(doc) if format == "nav_msgs" else {**doc, "id": pid, "state": p["state"]})

    @app.delete("/v1/plans/{pid}", dependencies=[Depends(auth)])
    def cancel_plan(pid: str):
        p = _plan_or_404(pid)
        ev = cancels.get(pid)
        if ev is not None:
            ev.set()
            return {"id": pid, "state": "cancelling"}
        return {"id": pid, "state": p["state"]}

    @app.get("/v1/plans/{pid}/picture.{ext}", dependencies=[Depends(auth)])
    async def plan_picture(pid: str, ext: Literal["png", "svg"]):
        from wheelplan.api.render import save_plan_picture
        from wheelplan.planner import Result

        p = _plan_or_404(pid)
        if p["state"] in ("queued", "starting", "running"):
            raise Problem9457(409, "Not finished", f"plan {pid} is {p['state']}")
        req = PlanRequest.model_validate(p["request"])
        m = store.get_map(p["map_id"]) if p["map_id"] else None
        if m is None:
            raise Problem9457(410, "Map gone", "the plan's map was deleted or was inline")
        problem, _ = _problem(req, None)
        doc = p["result"] or {}
        path = path_of(doc) if doc.get("segments") else None
        with tempfile.TemporaryDirectory() as d:
            out = os.path.join(d, f"plan.{ext}")
            r = Result(doc.get("status", "failed"), doc.get("reason", ""), path, doc.get("planner", ""), stats_of(doc))
            await asyncio.to_thread(save_plan_picture, problem, r, out)
            data = open(out, "rb").read()
        return Response(data, media_type="image/png" if ext == "png" else "image/svg+xml")

    sim_body = {"requestBody": {"required": False, "content": {
        "application/json": {"schema": {"$ref": "#/components/schemas/SimulateRequest"}}}}}

    @app.post("/v1/plans/{pid}/simulate", dependencies=[Depends(auth)], openapi_extra=sim_body)
    async def simulate_plan(pid: str, request: Request):
        """Simulate the robot following the plan's path: its trajectory (with the margin and acceleration limits
        asked), a tracking law, wheel noise and slip, odometry (13.3.4, 13.4); the true motion is checked on the
        plan's stored map (collision_free null for an inline map).  Answers sim.json's document."""
        from wheelplan.execution import ExecutionError, simulate, tracker
        from wheelplan.execution.simulate import check_periods

        body = await request.body()
        req = SimulateRequest() if not body.strip() else (await read_body(request, SimulateRequest))[0]
        p = _plan_or_404(pid)
        if p["state"] in ("queued", "starting", "running"):
            raise Problem9457(409, "Not finished", f"plan {pid} is {p['state']}")
        doc = p["result"] or {}
        if not doc.get("segments"):
            raise Problem9457(409, "No path", f"plan {pid} has no path to follow ({doc.get('status')})")
        robot, path = robot_of(doc), path_of(doc)
        try:
            zones = await asyncio.to_thread(store.get_speed_zones, p["map_id"]) if p["map_id"] else None
            ctrl = tracker(path, robot.steering, req.scaling(), req.controller, req.gains, req.reference_point, zones,
                           robot.footprint)
            check_periods(ctrl.trajectory, req.rate, limits.sim_periods)  # before the map's world is built
        except ExecutionError as e:
            raise Problem9457(422, "Invalid request", str(e), e.field) from None
        m = store.get_map(p["map_id"]) if p["map_id"] else None

        def run():
            world = None
            if m is not None:
                from wheelplan.maps.collision import CollisionWorld

                world = CollisionWorld(m, robot.footprint)
            return simulate(ctrl, req.rate, tuple(req.initial_offset), Noise(req.noise.wheel, req.noise.slip),
                            req.seed, req.feedback, world, limits.sim_periods)

        sim = await asyncio.to_thread(run)
        return {"plan_id": pid, **sim.document()}

    app.state.store = store
    return app

