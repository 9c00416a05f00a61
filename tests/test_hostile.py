"""The holes an outside probe found in the service, each closed: the probe's own request, answered as it must be
(a short 4xx naming what is wrong, nothing stored, the service answering the next request)."""

import io
import json
import math
import os
import sqlite3

import httpx
import numpy as np
import pytest
from PIL import Image
from test_service import Server, plan_request, upload_lot
from test_uploads import server  # noqa: F401  (the fixture: a real service with one worker)

from wheelplan import maps
from wheelplan.api.service import Limits
from wheelplan.api.store import Store
from wheelplan.maps import MapFormatError, MapTooLarge

#: a few hundred bytes: each alias level repeats the one below nine times (nine to the tenth strings when expanded)
ALIAS_BOMB = ("a0: &a0 [" + ",".join(["lol"] * 9) + "]\n"
              + "".join(f"a{k}: &a{k} [" + ",".join([f"*a{k - 1}"] * 9) + "]\n" for k in range(1, 10))
              + "image: room.pgm\nresolution: *a9\norigin: [0, 0, 0]\n")
ROOM_PGM = io.BytesIO()
Image.fromarray(np.full((10, 20), 254, np.uint8)).save(ROOM_PGM, format="PPM")  # a PGM: grey levels


@pytest.fixture(scope="module")
def lot_id(server):
    with server.client() as c:
        return upload_lot(c).json()["id"]


def _refused(r, status, *needles, field=None, most=2000):
    assert r.status_code == status, r.text[:500]
    assert r.headers["content-type"].startswith("application/problem+json")
    assert len(r.content) < most, f"{len(r.content)} bytes of error"
    doc = r.json()
    for n in needles:
        assert n in doc["detail"], doc
    if field is not None:
        assert doc.get("field") == field, doc
    return doc


def _maps(c) -> int:
    return len(c.get("/v1/maps").json()["maps"])


# -- HIGH --------------------------------------------------------------------------------------------

def test_a_yaml_alias_bomb_is_refused_at_once_in_a_short_answer(server, tmp_path):
    assert len(ALIAS_BOMB) < 600
    (tmp_path / "room.yaml").write_text(ALIAS_BOMB)
    with pytest.raises(MapFormatError, match="aliases"):
        maps.load(tmp_path / "room.yaml")
    with server.client() as c:
        before = _maps(c)
        r = c.post("/v1/maps", files=[("file", ("room.yaml", ALIAS_BOMB.encode())),
                                      ("file", ("room.pgm", ROOM_PGM.getvalue()))])
        _refused(r, 422, "room.yaml", "aliases", field="file")
        assert _maps(c) == before and c.get("/livez").status_code == 200


def test_a_value_quoted_in_an_error_is_cut_short(server):
    """Without aliases, a 600 kB list where a number belongs: the error describes it, and does not repeat it."""
    big = "image: room.pgm\nresolution: [" + ", ".join(["1.5"] * 100_000) + "]\norigin: [0, 0, 0]\n"
    with server.client() as c:
        r = c.post("/v1/maps", files=[("file", ("room.yaml", big.encode())), ("file", ("room.pgm", ROOM_PGM.getvalue()))])
        _refused(r, 422, "'resolution' must be a number", "a list of 100000", field="file")


def test_robot_and_experiment_files_refuse_aliases_too(tmp_path):
    from wheelplan.batch import ExperimentError, load_experiment

    (tmp_path / "e.yaml").write_text(ALIAS_BOMB)
    with pytest.raises(ExperimentError, match="aliases"):
        load_experiment(tmp_path / "e.yaml")


def _svg(d: str) -> bytes:
    return f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 200 200"><path d="{d}"/></svg>'.encode()


def test_a_polygon_map_over_the_vertex_limit_is_refused_before_its_geometry_is_built(server, tmp_path):
    t = np.linspace(0, 2 * np.pi, 400_000, endpoint=False)
    d = "M " + " L ".join(f"{100 + 50 * math.cos(a):.2f},{100 + 50 * math.sin(a):.2f}" for a in t) + " Z"
    (tmp_path / "big.svg").write_bytes(_svg(d))
    with pytest.raises(MapTooLarge, match="200000 vertices"):
        maps.load(tmp_path / "big.svg")
    assert len(maps.load(tmp_path / "big.svg", max_vertices=500_000).polygons) == 1  # the limit is an option
    wkt = "POLYGON ((" + ", ".join(f"{math.cos(a):.3f} {math.sin(a):.3f}" for a in t) + ", 1.000 0.000))"
    (tmp_path / "big.wkt").write_text(wkt)
    with pytest.raises(MapTooLarge, match="vertices"):
        maps.load(tmp_path / "big.wkt")
    geo = {"type": "Polygon", "coordinates": [[[math.cos(a), math.sin(a)] for a in t] + [[1.0, 0.0]]]}
    (tmp_path / "big.geojson").write_text(json.dumps(geo))
    with pytest.raises(MapTooLarge, match="vertices"):
        maps.load(tmp_path / "big.geojson")
    with server.client() as c:
        before = _maps(c)
        _refused(c.post("/v1/maps", files=[("file", ("big.svg", _svg(d)))]), 413, "big.svg", "vertices")
        assert _maps(c) == before


def _winding(ring: np.ndarray, q: np.ndarray) -> int:
    """How many times the closed ``ring`` (K, 2) winds about the point ``q``."""
    a = np.arctan2(ring[:, 1] - q[1], ring[:, 0] - q[0])
    da = (np.diff(np.append(a, a[0])) + np.pi) % (2 * np.pi) - np.pi
    return round(da.sum() / (2 * np.pi))


def test_a_self_crossing_polygon_is_filled_by_the_nonzero_rule(tmp_path):
    """Random vertices cross themselves everywhere.  The obstacle is what SVG fills by its default rule (nonzero):
    every face of the ring's arrangement the ring winds about, computed here from the noded ring and each face's
    winding number; the even-odd reading (GEOS's default repair, which took minutes on a few hundred vertices)
    leaves holes in it."""
    import shapely
    from shapely.geometry import LinearRing, Polygon

    pts = np.round(np.random.default_rng(0).uniform(0, 200, (60, 2)), 3)  # as the file writes them
    (tmp_path / "x.svg").write_bytes(_svg("M " + " L ".join(f"{x:.3f},{y:.3f}" for x, y in pts) + " Z"))
    got = shapely.union_all(list(maps.load(tmp_path / "x.svg").polygons))
    ring = np.column_stack([pts[:, 0], -pts[:, 1]])  # the map's y is up
    faces = shapely.polygonize(list(shapely.node(LinearRing(ring)).geoms)).geoms
    nonzero = shapely.union_all([f for f in faces if _winding(ring, np.array(f.representative_point().coords[0]))])
    assert got.symmetric_difference(nonzero).area < 1e-9 * nonzero.area
    assert got.area > 1.1 * shapely.make_valid(Polygon(ring)).area  # more than the even-odd reading holds


def _noise_png(side: int) -> bytes:
    buf = io.BytesIO()  # random pixels: no compression makes its decoding cheap
    Image.fromarray(np.random.default_rng(1).integers(0, 256, (side, side), dtype=np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


@pytest.mark.parametrize("limit,needle", [({"decode_seconds": 0.02}, "s"), ({"decode_memory": 32 << 20}, "MiB")])
def test_a_decode_past_its_time_or_memory_limit_is_stopped_and_the_next_upload_is_served(tmp_path, limit, needle):
    """A 4000 x 4000 image takes far more than 20 ms and 32 MiB to read on any machine (16 million cells, 128 MB
    as grey levels); a small map after it is read by the replaced process."""
    srv = Server(db=str(tmp_path / "w.db"), workers=1, limits=Limits(**limit))
    try:
        with srv.client() as c:
            r = c.post("/v1/maps", files=[("file", ("huge.png", _noise_png(4000)))], data={"resolution": "0.05"})
            doc = _refused(r, 413, "huge.png", "limit of", field="file")
            assert needle in doc["detail"].split("limit of")[1]
            small = c.post("/v1/maps", files=[("file", ("small.map", b"type octile\nheight 2\nwidth 3\nmap\n...\n.@.\n"))])
            if "decode_seconds" in limit:  # a 2 x 3 map may still be read within 20 ms, or not: either is a clean answer
                assert small.status_code in (201, 413), small.text
            else:
                assert small.status_code == 201, small.text
            assert _maps(c) == (small.status_code == 201)
    finally:
        srv.stop()


@pytest.mark.parametrize("raw,field", [
    (b'"step": 1e309', "step"), (b'"step": 1e-300', "step"), (b'"step": 1e4', "step"), (b'"time_limit": NaN', "time_limit"),
    (b'"goal_tolerance": [Infinity, 0.1]', "goal_tolerance.0"), (b'"heuristic_weight": -Infinity', "heuristic_weight"),
])
def test_non_finite_and_out_of_range_numbers_are_refused_by_field_and_the_listing_stays_whole(server, lot_id, raw, field):
    body = json.dumps(plan_request(lot_id, "reeds-shepp", {"turning_radius": 1.0}))
    body = body[:-1].encode() + b", " + raw + b"}"
    with server.client() as c:
        r = c.post("/v1/plans", content=body, headers={"content-type": "application/json"})
        _refused(r, 422, field=field)
        assert c.get("/v1/plans").status_code == 200


@pytest.mark.parametrize("where", [["start", 0], ["robot", "turning_radius"], ["robot", "footprint", "length"]])
def test_infinity_is_refused_in_poses_model_parameters_and_footprints(server, lot_id, where):
    req = json.loads(json.dumps(plan_request(lot_id, "reeds-shepp", {"turning_radius": 1.0})))  # a copy: CAR is shared
    node = req
    for k in where[:-1]:
        node = node[k]
    node[where[-1]] = "INF"
    body = json.dumps(req).replace('"INF"', "1e309").encode()
    with server.client() as c:
        doc = _refused(c.post("/v1/plans", content=body, headers={"content-type": "application/json"}), 422)
        assert doc["field"] == ".".join(str(k) for k in where)


def test_a_stored_plan_that_is_not_strict_json_lists_and_reads_with_its_numbers_null(tmp_path):
    db = str(tmp_path / "w.db")
    Store(db)  # the schema
    raw = sqlite3.connect(db)
    raw.execute("INSERT INTO plans VALUES ('bad', 1.0, 2.0, NULL, 'done', '{\"step\": Infinity, \"planner\": "
                "\"lattice\"}', '{\"status\": \"exact\", \"cost\": Infinity}')")
    raw.commit()
    srv = Server(db=db, workers=1)
    try:
        with srv.client() as c:
            r = c.get("/v1/plans")
            assert r.status_code == 200 and [p["id"] for p in r.json()["plans"]] == ["bad"]
            assert r.json()["plans"][0]["status"] is None  # as an older server stored it: not JSON, not read
            one = c.get("/v1/plans/bad")
            assert one.status_code == 200 and one.json()["cost"] is None and one.json()["status"] == "exact"
    finally:
        srv.stop()
    # and what is stored now is strict JSON
    assert all(json.loads(req, parse_constant=lambda x: pytest.fail(x)) for (req,) in
               sqlite3.connect(db).execute("SELECT request FROM plans WHERE id != 'bad'"))


# -- MEDIUM ------------------------------------------------------------------------------------------

def test_a_trajectory_at_the_highest_rate_is_capped_in_samples(tmp_path):
    srv = Server(db=str(tmp_path / "w.db"), workers=1, limits=Limits(trajectory_samples=5000))
    try:
        with srv.client() as c:
            mid = upload_lot(c).json()["id"]
            r = c.post("/v1/plans", json=plan_request(mid, "reeds-shepp", {"turning_radius": 1.0}, time_limit=1.0,
                                                      trajectory={"rate": 10000}))
            assert r.status_code == 200, r.text
            traj = r.json()["trajectory"]
            assert len(traj["t"]) <= 5000 and traj["rate"] < 10000
            assert abs(traj["t"][-1] - traj["duration"]) < 2 / traj["rate"]  # the whole trajectory, sampled coarser
    finally:
        srv.stop()


def test_the_store_has_a_quota_and_the_map_cache_a_bound(tmp_path):
    srv = Server(db=str(tmp_path / "w.db"), workers=1, limits=Limits(max_maps=2))
    try:
        with srv.client() as c:
            ids = [upload_lot(c).json()["id"] for _ in range(2)]
            doc = _refused(upload_lot(c), 507, "2 maps are stored")
            assert doc["limit"] == "max_maps" and _maps(c) == 2
            assert c.delete(f"/v1/maps/{ids[0]}").status_code == 204
            assert upload_lot(c).status_code == 201
    finally:
        srv.stop()
    srv = Server(db=str(tmp_path / "v.db"), workers=1, limits=Limits(max_stored_bytes=100))
    try:
        with srv.client() as c:
            doc = _refused(upload_lot(c), 507, "limit of 100 bytes")
            assert doc["limit"] == "max_stored_bytes" and _maps(c) == 0
    finally:
        srv.stop()
    # the decoded maps kept in memory stay within their bound, and a dropped one is read again from the file
    store = Store(str(tmp_path / "s.db"), cache_bytes=3 * 4000 * 4000)
    grid = maps.Map.from_grid(np.zeros((4000, 4000), bool), 0.05)
    ids = [store.add_map(grid, f"blank{k}", {"occupancy": 0.0}) for k in range(6)]
    assert store.cached_bytes() <= 3 * 4000 * 4000
    assert store.get_map(ids[0]).shape == (4000, 4000) and store.cached_bytes() <= 3 * 4000 * 4000


def test_a_page_on_another_origin_changes_nothing_and_other_host_names_are_not_served(server):
    with server.client() as c:
        before = _maps(c)
        # a form or a no-cors fetch: text/plain needs no preflight, and its browser sends its origin
        r = c.post("/v1/maps", content=b'{"info": {"resolution": 1, "width": 1, "height": 1}, "data": [0]}',
                   headers={"content-type": "text/plain", "origin": "http://localhost:9999"})
        _refused(r, 403, "http://localhost:9999", field="Origin")
        r = c.post("/v1/plans", content=b"{}", headers={"content-type": "text/plain"})
        _refused(r, 415, "application/json", field="Content-Type")
        r = c.post("/v1/maps", files=[("file", ("a.map", b"type octile\nheight 1\nwidth 1\nmap\n.\n"))],
                   headers={"origin": "null"})
        _refused(r, 403, field="Origin")
        assert _maps(c) == before
        # the page's own origin may
        r = c.post("/v1/maps", files=[("file", ("a.map", b"type octile\nheight 1\nwidth 1\nmap\n.\n"))],
                   headers={"origin": server.url})
        assert r.status_code == 201, r.text
        c.delete(f"/v1/maps/{r.json()['id']}")
        # DNS rebinding: the attacker's name re-pointed at 127.0.0.1 arrives as the Host
        r = c.get("/v1/maps", headers={"host": "attacker.example"})
        _refused(r, 421, "attacker.example", field="Host")
        assert c.get("/v1/maps", headers={"host": f"localhost:{server.port}"}).status_code == 200


def test_allowed_hosts_are_configurable(tmp_path):
    srv = Server(db=str(tmp_path / "w.db"), workers=1, allowed_hosts=["planner.fleet.internal"])
    try:
        with srv.client() as c:
            assert c.get("/livez", headers={"host": "planner.fleet.internal:8000"}).status_code == 200
            assert c.get("/livez").status_code == 421  # 127.0.0.1 is no longer listed
    finally:
        srv.stop()


# -- LOW ---------------------------------------------------------------------------------------------

def test_map_names_are_plain_text_and_bounded(server):
    grid = {"info": {"resolution": 0.5, "width": 4, "height": 3}, "data": [0] * 12}
    with server.client() as c:
        r = c.post("/v1/maps", json={**grid, "name": "$\\frac{$"})
        assert r.status_code == 201, r.text
        mid = r.json()["id"]
        for ext in ("png", "svg"):
            assert c.get(f"/v1/maps/{mid}/picture.{ext}").status_code == 200
        _refused(c.post("/v1/maps", json={**grid, "name": "$x$" * 4000}), 422, field="name")


@pytest.mark.parametrize("names,needle", [(["..", "."], "'..'"), (["/"], "'/'"), (["a" * 300 + ".map"], "aaa"),
                                          (["x.map", "x.map"], "two parts are named 'x.map'")])
def test_upload_file_names_that_cannot_be_files_are_422_naming_the_part(server, names, needle):
    body = b"type octile\nheight 1\nwidth 1\nmap\n.\n"
    with server.client() as c:
        before = _maps(c)
        r = c.post("/v1/maps", files=[("file", (n, body)) for n in names])
        _refused(r, 422, needle, field="file")
        assert _maps(c) == before


def test_uploads_are_written_beside_the_database_and_swept_at_start(tmp_path):
    db = str(tmp_path / "w.db")
    left = tmp_path / "w.db.uploads" / "tmpkilled"
    left.mkdir(parents=True)
    (left / "room.pgm").write_bytes(b"what a killed service left")
    srv = Server(db=db, workers=1)
    try:
        assert not left.exists() and (tmp_path / "w.db.uploads").is_dir()
        with srv.client() as c:
            assert upload_lot(c).status_code == 201
        assert os.listdir(tmp_path / "w.db.uploads") == []  # removed once read
    finally:
        srv.stop()


def test_every_answer_carries_the_security_headers(server):
    with server.client() as c:
        for path in ("/", "/v1/maps", "/livez", "/v1/nothing", "/docs"):
            h = c.get(path).headers
            assert "default-src 'self'" in h["content-security-policy"] and "frame-ancestors 'none'" in \
                h["content-security-policy"], path
            assert h["x-content-type-options"] == "nosniff" and h["referrer-policy"] == "no-referrer", path
        assert "'sha256-" in c.get("/docs").headers["content-security-policy"]  # Swagger UI's start, by its hash
        assert "unsafe-inline" not in c.get("/").headers["content-security-policy"].split("script-src")[-1]


@pytest.mark.parametrize("body,field", [({"initial_offset": [1e308, 0, 0]}, "initial_offset.0"),
                                        ({"controller": "reference-point", "reference_point": [1e308, 0]},
                                         "reference_point.0"),
                                        ({"gains": [1e300]}, "gains.0")])
def test_simulation_options_are_bounded_by_name(server, lot_id, body, field):
    with server.client() as c:
        pid = c.post("/v1/plans", json=plan_request(lot_id, "reeds-shepp", {"turning_radius": 1.0})).json()["id"]
        _refused(c.post(f"/v1/plans/{pid}/simulate", json=body), 422, field=field)


@pytest.mark.parametrize("value", ["1e-300", "1e300", "nan", "inf", "-1"])
def test_map_options_are_bounded_by_name(server, tmp_path, value):
    one = b"type octile\nheight 1\nwidth 1\nmap\n.\n"
    with server.client() as c:
        r = c.post("/v1/maps", files=[("file", ("a.map", one))], data={"cell_size": value})
        _refused(r, 422, "cell_size must be a number of metres from 0.001 to 100", field="file")
    (tmp_path / "a.map").write_bytes(one)  # the library says the same
    with pytest.raises(MapFormatError, match="cell_size must be a number of metres from 0.001 to 100"):
        maps.load(tmp_path / "a.map", cell_size=float(value))


def test_a_request_to_a_host_by_ip_v6_loopback_name_is_served(server):
    with httpx.Client(base_url=server.url, timeout=10) as c:
        assert c.get("/livez", headers={"host": f"[::1]:{server.port}"}).status_code == 200


# -- what held in the probe, kept ----------------------------------------------------------------------

def test_no_cross_origin_reads_are_allowed(server):
    with server.client() as c:
        r = c.options("/v1/maps", headers={"origin": "http://evil.example", "access-control-request-method": "POST"})
        assert "access-control-allow-origin" not in r.headers
        r = c.get("/v1/maps", headers={"origin": "http://evil.example"})
        assert r.status_code == 200 and "access-control-allow-origin" not in r.headers


def test_sql_in_ids_and_filters_is_data(server, lot_id):
    with server.client() as c:
        n = _maps(c)
        assert c.get("/v1/plans", params={"map_id": "' OR '1'='1"}).json()["total"] == 0
        r = c.get("/v1/maps/x'; DROP TABLE maps; --")
        assert r.status_code == 404 and _maps(c) == n
        assert c.delete("/v1/plans/1' OR '1'='1").status_code == 404


def test_a_thousand_slow_connections_do_not_stop_the_service(server):
    """1,100 clients that open a connection and send half a request line, then wait: the next request is served."""
    import socket

    held = []
    try:
        for _ in range(1100):
            s = socket.create_connection(("127.0.0.1", server.port))
            s.sendall(b"GET /livez HTTP/1.1\r\nHost: 127.0.0.1\r\n")
            held.append(s)
        with server.client() as c:
            assert c.get("/livez").status_code == 200
    finally:
        for s in held:
            s.close()
