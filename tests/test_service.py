"""The planning service: a real uvicorn server on 127.0.0.1, driven with httpx."""

import math
import os
import socket
import threading
import time
import xml.etree.ElementTree as ET

import httpx
import numpy as np
import pytest
import uvicorn

from wheelplan import maps
from wheelplan.api.service import Limits, create_app
from wheelplan.planner import Problem, Robot
from wheelplan.maps.footprint import Footprint
from test_planner import LOT, SHARED, box_corners, check_poses, needs_shared

LOT_PGM = LOT.replace(".yaml", ".pgm")
CAR = {"type": "box", "length": 1.0, "width": 0.6, "rear": 0.3}


def upload_lot(client):
    """POST the example lot (its YAML and its PGM) to the service ``client`` talks to; the response."""
    return client.post("/v1/maps", files=[("file", ("parking_lot.yaml", open(LOT, "rb"))),
                                          ("file", ("parking_lot.pgm", open(LOT_PGM, "rb")))])


class Server:
    def __init__(self, **kwargs):
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        self.port = s.getsockname()[1]
        s.close()
        self.app = create_app(**kwargs)
        self.server = uvicorn.Server(uvicorn.Config(self.app, host="127.0.0.1", port=self.port, log_level="error"))
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.thread.start()
        while not self.server.started:
            time.sleep(0.02)
        self.url = f"http://127.0.0.1:{self.port}"

    def client(self, **kw):
        return httpx.Client(base_url=self.url, timeout=60, **kw)

    def stop(self):
        self.server.should_exit = True
        self.thread.join(10)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    srv = Server(db=str(tmp_path_factory.mktemp("db") / "w.db"), workers=2, fault_hook=True)
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def lot_id(server):
    with server.client() as c:
        r = upload_lot(c)
        assert r.status_code == 201, r.text
        assert r.headers["location"] == f"/v1/maps/{r.json()['id']}"
        return r.json()["id"]


def plan_request(map_id, model, params, start=(1.8, 8.0, 0.0), goal=(15.85, 2.5, -math.pi / 2), **kw):
    return {"map_id": map_id, "robot": {"model": model, **params, "footprint": CAR}, "start": list(start),
            "goal": list(goal), "time_limit": 2.0, "seed": 3, **kw}


@pytest.mark.parametrize("model,params", [("reeds-shepp", {"turning_radius": 1.0}), ("dubins", {"turning_radius": 1.0}),
                                          ("diff-drive", {"v_max": 0.5, "omega_max": 1.0, "wheel_radius": 0.05}),
                                          ("omni", {"wheels": "mecanum"})])
def test_plan_every_model(server, lot_id, model, params):
    with server.client() as c:
        r = c.post("/v1/plans", json=plan_request(lot_id, model, params))
    assert r.status_code == 200, r.text
    doc = r.json()
    assert doc["status"] == "exact" and doc["error_code"] == 0 and doc["error_msg"] == ""
    m = maps.load(LOT)
    problem = Problem(m, Robot(model, params, Footprint.box(1.0, 0.6, rear=0.3)), (1.8, 8.0, 0.0), (15.85, 2.5, -math.pi / 2))
    check_poses(m, box_corners(1.0, 0.6, 0.3), doc["poses"], problem, 0.05)


@needs_shared
def test_upload_a_real_map_and_plan(server):
    with server.client() as c:
        files = [("file", ("tb3_sandbox.yaml", open(os.path.join(SHARED, "ros", "tb3_sandbox.yaml"), "rb"))),
                 ("file", ("tb3_sandbox.pgm", open(os.path.join(SHARED, "ros", "tb3_sandbox.pgm"), "rb")))]
        r = c.post("/v1/maps", files=files)
        assert r.status_code == 201 and r.json()["cells"] == [384, 384] and r.json()["origin"] == [-10.0, -10.0]
        mid = r.json()["id"]
        r = c.post("/v1/plans", json={"map_id": mid, "robot": {"model": "diff-drive", "footprint": {"type": "circle", "radius": 0.2}},
                                      "start": [-1.5, -0.5, 0], "goal": [1.5, 0.5, 1.57], "time_limit": 2})
        doc = r.json()
    m = maps.load(os.path.join(SHARED, "ros", "tb3_sandbox.yaml"))
    problem = Problem(m, Robot("diff-drive", {}, Footprint.circle(0.2)), (-1.5, -0.5, 0.0), (1.5, 0.5, 1.57))
    assert doc["status"] == "exact"
    # the disc as a 256-gon inscribed in it, within 15 um of it (a shortest path may pass a millimetre from a wall)
    polygon = [(0.2 * math.cos(a), 0.2 * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 257)[:-1]]
    check_poses(m, np.array(polygon), doc["poses"], problem, 0.05)


def test_async_polling_nav_msgs_and_pictures(server, lot_id):
    with server.client() as c:
        r = c.post("/v1/plans", json=plan_request(lot_id, "reeds-shepp", {"turning_radius": 1.0}), headers={"Prefer": "respond-async"})
        assert r.status_code == 202 and r.headers["location"].startswith("/v1/plans/")
        loc = r.headers["location"]
        for _ in range(200):
            doc = c.get(loc).json()
            if doc["state"] not in ("queued", "running"):
                break
            time.sleep(0.05)
        assert doc["state"] == "done" and doc["status"] == "exact"
        nav = c.get(loc, params={"format": "nav_msgs"}).json()
        assert nav["header"]["frame_id"] == "map" and len(nav["poses"]) == len(doc["poses"])
        for p, q in zip(nav["poses"], doc["poses"]):
            o = p["pose"]["orientation"]
            yaw = 2 * math.atan2(o["z"], o["w"])
            assert p["pose"]["position"]["x"] == pytest.approx(q[0]) and abs((yaw - q[2] + math.pi) % (2 * math.pi) - math.pi) < 1e-9
        png = c.get(loc + "/picture.png")
        assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"
        svg = c.get(loc + "/picture.svg")
        assert svg.headers["content-type"].startswith("image/svg+xml") and ET.fromstring(svg.content).tag.endswith("svg")
        assert c.get(f"/v1/maps/{lot_id}/picture.png").content[:8] == b"\x89PNG\r\n\x1a\n"
        assert any(p["id"] == doc["id"] for p in c.get("/v1/plans").json()["plans"])


def test_cancel_a_running_plan(server, lot_id):
    with server.client() as c:
        req = plan_request(lot_id, "reeds-shepp", {"turning_radius": 1.0}, planner="RRTstar", time_limit=20)
        loc = c.post("/v1/plans", json=req, headers={"Prefer": "respond-async"}).headers["location"]
        assert c.delete(loc).status_code == 200  # queued or running: either way it ends cancelled
        t0 = time.time()
        while c.get(loc).json()["state"] in ("queued", "running") and time.time() - t0 < 60:
            time.sleep(0.05)
        doc = c.get(loc).json()
        listed = {p["id"]: p for p in c.get("/v1/plans").json()["plans"]}
    assert doc["state"] == "cancelled" and doc["status"] == "cancelled" and doc["reason"] == "cancelled by the caller"
    assert doc["error_code"] == 200 and listed[doc["id"]]["state"] == "cancelled"


def test_occupancy_grid_upload_and_inline_map(server):
    data = [0] * (60 * 40)
    for r in range(15, 25):
        for col in range(25, 35):
            data[r * 60 + col] = 100
    data[0] = -1
    grid = {"info": {"resolution": 0.1, "width": 60, "height": 40,
                     "origin": {"position": {"x": -3.0, "y": -2.0, "z": 0}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}},
            "data": data}
    with server.client() as c:
        r = c.post("/v1/maps", json=grid)
        assert r.status_code == 201 and r.json()["bounds"] == [-3.0, -2.0, 3.0, 2.0] and r.json()["occupied_cells"] == 101
        body = {"map": grid, "robot": {"model": "omni", "footprint": {"type": "circle", "radius": 0.2}},
                "start": [-2.0, 0.0, 0.0], "goal": [2.0, 0.0, 0.0], "time_limit": 1}
        doc = c.post("/v1/plans", json=body).json()
        assert doc["status"] == "exact"
        # the block covers x -0.5 .. 0.5, y -0.5 .. 0.5: the path goes round it
        xy = np.array(doc["poses"])[:, :2]
        near = np.abs(xy[:, 0]) < 0.5
        assert np.all(np.abs(xy[near, 1]) > 0.5 + 0.2 - 1e-6)


@pytest.mark.parametrize("kind,body,status,needle", [
    ("json", {"map_id": "nope", "robot": {"model": "omni"}, "start": [0, 0, 0], "goal": [1, 1, 0]}, 404, "no map"),
    ("json", {"map_id": "", "robot": {"model": "omni"}, "start": [0, 0, 0], "goal": [1, 1, 0]}, 404, "no map"),
    ("json", {"map": {"info": {"resolution": 0.1, "width": 3, "height": 3}, "data": [0] * 8}, "robot": {"model": "omni"},
              "start": [0, 0, 0], "goal": [1, 1, 0]}, 422, "data has 8 values"),
    ("json", {"robot": {"model": "hovercraft"}, "start": [0, 0, 0], "goal": [1, 1, 0]}, 422, "robot.model"),
    ("json", {"robot": {"model": "omni"}, "start": [0, 0, 0], "goal": [1, 1, 0], "time_lmit": 3}, 422, "time_lmit"),
    ("raw", b"{not json", 400, "not valid JSON at character 1"),
    ("raw", b"", 422, "expected a JSON object body"),
    ("raw", b"[1, 2]", 422, "expected a JSON object body"),
])
def test_bad_plan_requests_are_problem_json(server, kind, body, status, needle):
    with server.client() as c:
        r = c.post("/v1/plans", json=body) if kind == "json" else c.post("/v1/plans", content=body,
                                                                         headers={"content-type": "application/json"})
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    doc = r.json()
    assert {"type", "title", "status", "detail"} <= set(doc) and doc["status"] == status
    assert needle in doc["detail"] and "Traceback" not in r.text


@pytest.mark.parametrize("model,params,name", [
    ("reeds-shepp", {"turning_radius": 1e-300}, "turning_radius"), ("reeds-shepp", {"speed": 1e-310}, "speed"),
    ("dubins", {"turning_radius": 1e300}, "turning_radius"), ("diff-drive", {"v_max": 5e-324}, "v_max"),
    ("diff-drive", {"omega_max": 0.0}, "omega_max")])
def test_physical_parameters_outside_their_range_are_refused_by_name(server, lot_id, model, params, name):
    # a denormal speed once reached native code and crashed the worker; now it is refused before any work
    with server.client() as c:
        r = c.post("/v1/plans", json=plan_request(lot_id, model, params))
        assert r.status_code == 422, r.text
        assert name in r.json()["detail"] and "between 1e-06 and 1e+06" in r.json()["detail"]
        assert c.get("/livez").status_code == 200


def test_a_wrong_method_answers_405_with_every_allowed_method(server):
    with server.client() as c:
        r = c.request("TRACE", "/v1/maps")
        assert r.status_code == 405 and r.headers["allow"] == "GET, POST"
        assert r.headers["content-type"].startswith("application/problem+json") and "TRACE" in r.json()["detail"]
        r = c.put("/v1/plans/abc")
        assert r.status_code == 405 and r.headers["allow"] == "DELETE, GET"


def test_a_footprint_too_large_for_the_cells_is_refused_at_once(server, lot_id):
    # a 60 m box on 0.1 m cells: its masks would take gigabytes and seconds to make, inside nobody's limit
    body = plan_request(lot_id, "reeds-shepp", {})
    body["robot"]["footprint"] = {"type": "box", "length": 60.0, "width": 60.0}
    with server.client() as c:
        r = c.post("/v1/plans", json=body)
        assert r.status_code == 422 and r.json()["field"] == "robot.footprint", r.text
        assert "too large for 0.1 m cells" in r.json()["detail"] and "at most 49.5 m across" in r.json()["detail"]


def test_bad_map_uploads(server):
    with server.client() as c:
        r = c.post("/v1/maps", files=[("file", ("m.yaml", b"image: missing.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n"))])
        assert r.status_code == 422 and "missing.pgm" in r.json()["detail"]
        r = c.post("/v1/maps", content=b"hello", headers={"content-type": "text/plain"})
        assert r.status_code == 415
        r = c.post("/v1/maps", files=[("file", ("m.map", b"type octile\nheight 2\nwidth 2\nmap\n..\n"))], data={"cell_size": "x"})
        assert r.status_code == 422 and r.json()["field"] == "cell_size"
        assert c.get("/v1/maps/none").status_code == 404 and c.delete("/v1/maps/none").status_code == 404


def _crashes(text: str) -> int:
    (line,) = [ln for ln in text.splitlines() if ln.startswith("wheelplan_worker_crashes_total ")]
    return int(line.split()[1])


def test_worker_crash_leaves_the_service_answering(server, lot_id):
    with server.client() as c:
        before = _crashes(c.get("/metrics").text)
        r = c.post("/v1/plans", json=plan_request(lot_id, "omni", {}), headers={"X-Wheelplan-Fault": "segfault"})
        assert r.status_code == 200 and r.json()["status"] == "crashed" and "SIGSEGV" in r.json()["reason"]
        assert r.json()["error_code"] == 200
        assert c.get("/livez").status_code == 200
        assert c.post("/v1/plans", json=plan_request(lot_id, "omni", {})).json()["status"] == "exact"
        assert c.get("/readyz").json()["planning"] == "ready"  # the zygote survived its child's crash
        text = c.get("/metrics").text
        assert _crashes(text) == before + 1  # the crash, and not the plans that followed it
        assert "wheelplan_http_requests_total{" in text and "wheelplan_plan_duration_seconds_sum{" in text
        assert "wheelplan_queue_length" in text


def test_32_concurrent_clients(server, lot_id):
    # short plans: the direct steering path is free, so each is quick; 32 at once with 2 workers queue up
    req = plan_request(lot_id, "diff-drive", {}, start=(2.0, 8.0, 0.0), goal=(6.0, 8.0, 0.0), time_limit=1)
    results = []

    def one():
        with server.client() as c:
            results.append(c.post("/v1/plans", json=req))

    threads = [threading.Thread(target=one) for _ in range(32)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(results) == 32 and all(r.status_code == 200 and r.json()["status"] == "exact" for r in results)


def test_full_queue_answers_429(tmp_path):
    srv = Server(db=str(tmp_path / "q.db"), workers=1, limits=Limits(queue=1))
    try:
        with srv.client() as c:
            mid = upload_lot(c).json()["id"]
            req = plan_request(mid, "reeds-shepp", {"turning_radius": 1.0}, planner="RRTstar", time_limit=3)
            assert c.post("/v1/plans", json=req, headers={"Prefer": "respond-async"}).status_code == 202
            r = c.post("/v1/plans", json=req, headers={"Prefer": "respond-async"})
            assert r.status_code == 429 and r.headers["retry-after"] == "1"
            assert r.headers["content-type"].startswith("application/problem+json")
    finally:
        srv.stop()


def test_token(tmp_path):
    srv = Server(db=str(tmp_path / "t.db"), token="s3cret")
    try:
        with srv.client() as c:
            assert c.get("/livez").status_code == 200 and c.get("/readyz").status_code == 200
            r = c.get("/v1/maps")
            assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
            assert c.get("/v1/maps", headers={"Authorization": "Bearer s3cret"}).status_code == 200
            assert c.get("/v1/maps", headers={"Authorization": "bearer s3cret"}).status_code == 200  # RFC 9110
            for wrong in ("Bearer s3cre", "Bearer s3cret2", "Basic s3cret", "s3cret", "Bearer"):
                assert c.get("/v1/maps", headers={"Authorization": wrong}).status_code == 401, wrong
            assert c.get("/metrics").status_code == 401
            # the API's description stays readable (a browser loads it before it can send a token) and names the scheme
            spec = c.get("/openapi.json").json()
            assert spec["components"]["securitySchemes"]["HTTPBearer"] == {
                "type": "http", "scheme": "bearer", "description": "the token the service was started with (--token)"}
            assert {"HTTPBearer": []} in spec["paths"]["/v1/plans"]["post"]["security"]
            assert "security" not in spec["paths"]["/livez"]["get"]
    finally:
        srv.stop()


def test_restart_keeps_maps_and_plans(tmp_path):
    db = str(tmp_path / "r.db")
    srv = Server(db=db)
    try:
        with srv.client() as c:
            mid = upload_lot(c).json()["id"]
            pid = c.post("/v1/plans", json=plan_request(mid, "omni", {})).json()["id"]
            # a plan left running when the service stops
            srv.app.state.store.set_plan(srv.app.state.store.add_plan(mid, {}), "running")
    finally:
        srv.stop()
    srv = Server(db=db)
    try:
        with srv.client() as c:
            assert c.get(f"/v1/maps/{mid}").json()["name"] == "parking_lot.yaml"
            doc = c.get(f"/v1/plans/{pid}").json()
            assert doc["state"] == "done" and doc["status"] == "exact" and len(doc["poses"]) > 2
            failed = [p for p in c.get("/v1/plans").json()["plans"] if p["state"] == "failed"]
            assert len(failed) == 1
            assert "stopped" in c.get(f"/v1/plans/{failed[0]['id']}").json()["reason"]
            # and the restored map plans
            assert c.post("/v1/plans", json=plan_request(mid, "omni", {})).json()["status"] == "exact"
    finally:
        srv.stop()


def test_the_plan_list_names_outcomes_filters_and_pages(tmp_path):
    import datetime

    srv = Server(db=str(tmp_path / "l.db"))
    try:
        with srv.client() as c:
            mid = upload_lot(c).json()["id"]
            quick = dict(start=(2.0, 8.0, 0.0), goal=(6.0, 8.0, 0.0))  # the direct path is free
            ids = [c.post("/v1/plans", json=plan_request(mid, "omni", {}, **quick)).json()["id"] for _ in range(2)]
            off = c.post("/v1/plans", json=plan_request(mid, "omni", {}, start=(2.0, 8.0, 0.0), goal=(99.0, 8.0, 0.0)))
            assert off.json()["status"] == "goal_outside_map"
            listing = c.get("/v1/plans").json()
            assert listing["total"] == 3 and listing["next"] is None
            rows = {p["id"]: p for p in listing["plans"]}
            assert rows[off.json()["id"]]["status"] == "goal_outside_map" and rows[off.json()["id"]]["error_code"] == 204
            assert all(rows[i]["status"] == "exact" and rows[i]["error_code"] == 0 for i in ids)
            for p in listing["plans"]:
                assert p["created"].endswith("Z") and p["state"] == "done" and p["map_id"] == mid
                created = datetime.datetime.fromisoformat(p["created"])
                assert created.tzinfo is not None and created <= datetime.datetime.fromisoformat(p["finished"])
                assert abs((datetime.datetime.now(datetime.timezone.utc) - created).total_seconds()) < 600
            # newest first, a page at a time
            page = c.get("/v1/plans", params={"limit": 2}).json()
            assert [p["id"] for p in page["plans"]] == [off.json()["id"], ids[1]] and page["total"] == 3
            rest = c.get(page["next"]).json()
            assert [p["id"] for p in rest["plans"]] == [ids[0]] and rest["next"] is None
            assert c.get("/v1/plans", params={"state": "failed"}).json()["total"] == 0
            assert c.get("/v1/plans", params={"map_id": "nosuchmap"}).json()["plans"] == []
            assert c.get("/v1/plans", params={"state": "nonsense"}).status_code == 422
    finally:
        srv.stop()


def test_unknown_upload_form_fields_are_refused(server):
    with server.client() as c:
        r = c.post("/v1/maps", files=[("file", ("m.map", b"type octile\nheight 2\nwidth 2\nmap\n..\n..\n"))],
                   data={"cell_size": "0.5", "cellsize": "0.5"})
        assert r.status_code == 422 and r.json()["field"] == "cellsize" and "unknown form field" in r.json()["detail"]
        assert "cell_size" in r.json()["detail"]
        r = c.post("/v1/maps", files=[("file", ("m.map", b"type octile\nheight 2\nwidth 2\nmap\n..\n..\n"))],
                   data={"cell_size": "0.5"})
        assert r.status_code == 201


def test_planners_robots_and_openapi(server):
    with server.client() as c:
        assert "RRTConnect" in c.get("/v1/planners").json()["planners"]
        models = {m["model"]: m for m in c.get("/v1/robots").json()["models"]}
        assert models["reeds-shepp"]["parameters"]["turning_radius"]["unit"] == "m"
        spec = c.get("/openapi.json").json()
        assert "/v1/plans" in spec["paths"] and "/v1/maps" in spec["paths"]
        post = spec["paths"]["/v1/plans"]["post"]
        assert any(p["name"] == "prefer" and p["in"] == "header" for p in post["parameters"])
        example = spec["components"]["schemas"]["PlanRequest"]["examples"][0]
        assert example["robot"]["model"] == "reeds-shepp" and example["planner"] == "lattice"
        assert "413" in spec["paths"]["/v1/maps"]["post"]["responses"]
        assert spec["paths"]["/v1/maps"]["post"]["requestBody"]["content"]["multipart/form-data"]["schema"][
            "required"] == ["file"]
        assert "securitySchemes" not in spec.get("components", {})  # no token, no scheme
        assert c.get("/docs").status_code == 200


@pytest.mark.parametrize("start,goal,status,code", [
    ((1.8, 8.0, 0.0), (10_000.0, 2.5, 0.0), "goal_outside_map", 204),  # 10 km off: its own answer, not a size limit
    ((-5_000.0, 8.0, 0.0), (10_000.0, 2.5, 0.0), "start_outside_map", 203),  # both off: the start is said first
    ((12.0, 8.0, 0.0), (5.0, 8.0, 0.0), "invalid_start", 205),  # on the island
    ((5.0, 8.0, 0.0), (12.0, 8.0, 0.0), "invalid_goal", 206),
])
def test_ends_off_the_map_or_occupied_get_their_nav2_codes(server, lot_id, start, goal, status, code):
    with server.client() as c:
        r = c.post("/v1/plans", json=plan_request(lot_id, "reeds-shepp", {"turning_radius": 1.0}, start=start,
                                                  goal=goal, step=0.001))
    assert r.status_code == 200, r.text
    doc = r.json()
    assert doc["status"] == status and doc["error_code"] == code and doc["error_msg"] == doc["reason"] != ""


def test_a_step_too_fine_for_the_pose_limit_is_coarsened_after_the_outcome_is_known(tmp_path):
    srv = Server(db=str(tmp_path / "w.db"), workers=1, limits=Limits(poses=500))
    try:
        with srv.client() as c:
            mid = upload_lot(c).json()["id"]
            # an occupied goal is said as such, whatever the step (nav2 checks the ends first)
            r = c.post("/v1/plans", json=plan_request(mid, "reeds-shepp", {"turning_radius": 1.0}, goal=(12.0, 8.0, 0.0),
                                                      step=1e-6))
            assert r.status_code == 200 and r.json()["status"] == "invalid_goal" and r.json()["error_code"] == 206
            doc = c.post("/v1/plans", json=plan_request(mid, "reeds-shepp", {"turning_radius": 1.0}, step=1e-4)).json()
    finally:
        srv.stop()
    assert doc["status"] == "exact" and len(doc["poses"]) <= 500 and doc["step"] > 1e-4
    poses = np.array(doc["poses"])
    gaps = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    assert gaps.max() <= doc["step"] + 1e-9  # the step the answer states is the one its poses keep
    assert np.allclose(poses[-1][:2], doc["goal"][:2], atol=0.011)


def test_a_plan_with_its_trajectory_then_simulated_on_the_server(server, lot_id):
    with server.client() as c:
        req = plan_request(lot_id, "diff-drive", {"v_max": 0.5, "omega_max": 1.0, "wheel_radius": 0.05},
                           trajectory={"rate": 20, "margin": 0.2, "max_accel": 0.5})
        r = c.post("/v1/plans", json=req)
        assert r.status_code == 200, r.text
        doc = r.json()
        tr = doc["trajectory"]
        assert tr["rate"] == 20 and tr["margin"] == 0.2 and tr["commands"]["names"] == ["u_left", "u_right"]
        assert tr["t"][-1] > doc["duration"] / 0.8  # slower than the path at the limits: margin and ramps
        assert max(abs(u) for row in tr["commands"]["values"] for u in row) <= 0.8 * 0.5 / 0.05 + 1e-9
        pid = doc["id"]
        r = c.post(f"/v1/plans/{pid}/simulate")  # no body: the defaults, no noise, no offset
        assert r.status_code == 200, r.text
        sim = r.json()
        assert sim["controller"] == "nonlinear" and sim["collision_free"] is True
        assert sim["tracking_error"]["position"]["max"] < 1e-6
        r = c.post(f"/v1/plans/{pid}/simulate", json={"initial_offset": [0.05, 0.02, 0.05], "seed": 4,
                                                        "noise": {"wheel": 0.02, "slip": 0.01}, "gains": [2, 2, 2]})
        assert r.status_code == 200, r.text
        noisy = r.json()
        assert noisy["gains"] == [2, 2, 2] and 0 < noisy["odometry_drift"]["final"] < 0.5
        assert len(noisy["t"]) == len(noisy["true"]) == len(noisy["estimate"]) == len(noisy["controls"]) + 1
        for body, field in (({"gains": [1, 2]}, "gains"), ({"controller": "feedforward-pi"}, "controller"),
                            ({"rate": 0.5}, "rate"), ({"noise": {"slip": 2}}, "slip"), ({"wind": 1}, "wind"),
                            ({"reference_point": [0.3, 0.0]}, "reference_point"), ({"margin": 1.0}, "margin")):
            r = c.post(f"/v1/plans/{pid}/simulate", json=body)
            assert r.status_code == 422 and field in r.text, (body, r.text)
        assert c.post("/v1/plans/nosuchplan/simulate").status_code == 404
        # a long trajectory at a high rate is refused before the work, naming the rate
        r = c.post(f"/v1/plans/{pid}/simulate", json={"rate": 1000, "margin": 0.99})
        assert r.status_code == 422 and "control periods" in r.text and "rate" in r.text


def test_the_map_cells_image_is_the_grid_north_up(server, lot_id):
    import io

    from PIL import Image

    with server.client() as c:
        r = c.get(f"/v1/maps/{lot_id}/cells.png")
        assert r.status_code == 200 and r.headers["content-type"] == "image/png"
        img = np.asarray(Image.open(io.BytesIO(r.content)))
        occ = maps.load(LOT).occupied
        assert img.shape == occ.shape
        np.testing.assert_array_equal(img[::-1] < 128, occ)  # row 0 of the image is the top (largest y)
        assert c.get("/v1/maps/nosuchmap/cells.png").status_code == 404
        page = c.get("/")
        assert page.status_code == 200 and "data-testid=\"map-canvas\"" in page.text
        assert c.get("/static/app.js").status_code == 200
        assert "swagger-ui" in c.get("/docs").text and c.get("/docs-assets/swagger-ui-bundle.js").status_code == 200
        assert c.get("/readyz").json()["token_required"] is False


def test_a_plan_list_offset_beyond_any_database_is_a_422_not_a_500(server):
    with server.client() as c:
        r = c.get("/v1/plans", params={"state": "done", "limit": 93, "offset": 645226243385813499904})
        assert r.status_code == 422 and "offset" in r.text


def test_the_service_plans_on_a_dask_cluster(tmp_path, dask_cluster):
    """serve --executor tcp://...: plans on a real scheduler's two workers, the map sent once; cancel, a crash and
    the nav2 outcomes as on this machine's workers."""
    srv = Server(db=str(tmp_path / "d.db"), workers=2, fault_hook=True, executor=dask_cluster)
    try:
        with srv.client() as c:
            lot = upload_lot(c).json()["id"]
            r = c.post("/v1/plans", json=plan_request(lot, "reeds-shepp", {"turning_radius": 1.0}))
            doc = r.json()
            assert r.status_code == 200 and doc["status"] == "exact" and doc["error_code"] == 0, doc
            m = maps.load(LOT)
            problem = Problem(m, Robot("reeds-shepp", {"turning_radius": 1.0}, Footprint.box(1.0, 0.6, rear=0.3)),
                              (1.8, 8.0, 0.0), (15.85, 2.5, -math.pi / 2))
            check_poses(m, box_corners(1.0, 0.6, 0.3), doc["poses"], problem, 0.05)
            assert c.get("/readyz").json()["executor"] == "dask"
            # a crash takes its worker down, not the service
            r = c.post("/v1/plans", json=plan_request(lot, "reeds-shepp", {"turning_radius": 1.0}, planner="RRTConnect"),
                       headers={"X-Wheelplan-Fault": "segfault"})
            assert r.json()["status"] == "crashed"
            # a long plan cancelled
            r = c.post("/v1/plans", json=plan_request(lot, "reeds-shepp", {"turning_radius": 1.0}, planner="BITstar",
                                                      time_limit=30.0), headers={"Prefer": "respond-async"})
            pid = r.json()["id"]
            for _ in range(600):  # until it runs (a budget of polls)
                if c.get(f"/v1/plans/{pid}").json()["state"] == "running":
                    break
                time.sleep(0.1)
            time.sleep(0.5)
            c.delete(f"/v1/plans/{pid}")
            for _ in range(600):  # until it ends
                if c.get(f"/v1/plans/{pid}").json()["state"] not in ("queued", "starting", "running"):
                    break
                time.sleep(0.1)
            done = c.get(f"/v1/plans/{pid}").json()
            assert done["state"] == "cancelled" and done["status"] == "cancelled"
            # a goal off the map: its nav2 code
            r = c.post("/v1/plans", json=plan_request(lot, "diff-drive", {}, goal=(1000.0, 0.0, 0.0)))
            assert r.json()["status"] == "goal_outside_map" and r.json()["error_code"] == 204
            # and it still plans
            r = c.post("/v1/plans", json=plan_request(lot, "diff-drive", {}))
            assert r.json()["status"] == "exact"
    finally:
        srv.stop()
