"""Hostile uploads (issue: the edges a user hits first): an upload reads nothing but the files sent with it, names
no server path, stores nothing it refuses, and one bad row never breaks a listing."""

import io
import json
import os
import tempfile

import numpy as np
import pytest
from PIL import Image
from test_service import LOT, Server, upload_lot  # the real service on 127.0.0.1

YAML = b"resolution: 0.1\norigin: [0, 0, 0]\nimage: %s\n"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    srv = Server(db=str(tmp_path_factory.mktemp("db") / "w.db"), workers=1)
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def secret(tmp_path_factory):
    """An image on the server's disk that no upload may read: a 20 x 10 map with a marked pattern."""
    d = tmp_path_factory.mktemp("server-files")
    a = np.full((10, 20), 254, np.uint8)
    a[3:5, 7:13] = 0
    path = d / "secret.pgm"
    Image.fromarray(a).save(path)
    return str(path)


def _assert_refused(r, *needles):
    assert 400 <= r.status_code < 500, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    doc = r.json()
    for n in needles:
        assert n in doc["detail"], doc
    text = r.text
    assert tempfile.gettempdir() not in text and "/work" not in text and "/root" not in text  # no server path


@pytest.mark.parametrize("image", ["ABS", "../../../../ABS", "../secret.pgm", "sub/secret.pgm", "secret.pgm", ""])
def test_a_ros_yaml_uploaded_alone_reads_no_file_of_the_server(server, secret, image):
    name = image.replace("ABS", secret.lstrip("/")) if image.startswith("..") else image.replace("ABS", secret)
    with server.client() as c:
        before = len(c.get("/v1/maps").json()["maps"])
        r = c.post("/v1/maps", files=[("file", ("room.yaml", YAML % name.encode()))])
        _assert_refused(r, "room.yaml")
        assert os.path.dirname(secret) not in r.text
        assert len(c.get("/v1/maps").json()["maps"]) == before  # nothing stored


def test_a_symlinked_image_is_not_followed(tmp_path, secret):
    from wheelplan import maps
    from wheelplan.maps import MapFormatError

    (tmp_path / "room.yaml").write_bytes(YAML % b"room.pgm")
    os.symlink(secret, tmp_path / "room.pgm")
    assert maps.load(tmp_path / "room.yaml").shape == (10, 20)  # a user's own files: links are theirs to make
    with pytest.raises(MapFormatError, match="was not uploaded with it"):
        maps.load(tmp_path / "room.yaml", confined=True)


def test_an_upload_with_its_image_still_works_and_names_the_missing_upload(server):
    with server.client() as c:
        r = upload_lot(c)
        assert r.status_code == 201, r.text
        r = c.post("/v1/maps", files=[("file", ("parking_lot.yaml", open(LOT, "rb")))])
        _assert_refused(r, "parking_lot.pgm", "not uploaded")


@pytest.mark.parametrize("name,body", [
    ("huge.wkt", b"POLYGON ((0 0, 1e308 0, 1e308 1e308, 0 1e308, 0 0))"),
    ("huge.geojson", json.dumps({"type": "Polygon", "coordinates": [[[0, 0], [1e308, 0], [1e308, 1e308], [0, 0]]]}).encode()),
    ("nan.wkt", b"POLYGON ((0 0, nan 0, 1 1, 0 0))"),
    ("wide.wkt", b"POLYGON ((0 0, 1000000 0, 1000000 1, 0 0))"),  # finite, but 20 million x 20 cells at 0.05 m
])
def test_out_of_range_geometry_is_refused_and_the_listing_still_answers(server, name, body):
    with server.client() as c:
        before = c.get("/v1/maps").json()["maps"]
        r = c.post("/v1/maps", files=[("file", (name, body))])
        _assert_refused(r)
        listing = c.get("/v1/maps")
        assert listing.status_code == 200 and listing.json()["maps"] == before


def test_an_image_header_claiming_a_vast_image_is_a_4xx(server):
    # a PNG whose header says 100,000 x 100,000 pixels (its data is a few bytes)
    buf = io.BytesIO()
    Image.new("L", (8, 8)).save(buf, format="PNG")
    data = bytearray(buf.getvalue())
    data[16:24] = (100_000).to_bytes(4, "big") * 2  # IHDR width and height
    import zlib

    data[29:33] = zlib.crc32(bytes(data[12:29])).to_bytes(4, "big")
    with server.client() as c:
        r = c.post("/v1/maps", files=[("file", ("bomb.png", bytes(data)))])
    _assert_refused(r, "bomb.png")


def test_a_stored_row_with_non_finite_numbers_does_not_break_the_listing(tmp_path):
    import sqlite3

    srv = Server(db=str(tmp_path / "w.db"), workers=1)
    try:
        with srv.client() as c:
            r = upload_lot(c)
            mid = r.json()["id"]
            db = sqlite3.connect(str(tmp_path / "w.db"))
            meta = json.loads(db.execute("SELECT meta FROM maps WHERE id = ?", (mid,)).fetchone()[0])
            meta["info"]["occupancy"] = float("nan")  # as an older server stored it
            db.execute("UPDATE maps SET meta = ? WHERE id = ?", (json.dumps(meta), mid))
            db.commit()
            listing = c.get("/v1/maps")
            assert listing.status_code == 200
            (row,) = [m for m in listing.json()["maps"] if m["id"] == mid]
            assert row["occupancy"] is None and c.get(f"/v1/maps/{mid}").status_code == 200
    finally:
        srv.stop()


def test_every_body_is_capped_while_it_streams_and_nothing_of_it_is_stored(tmp_path):
    from wheelplan.api.service import Limits

    srv = Server(db=str(tmp_path / "cap.db"), limits=Limits(upload_bytes=1 << 20))
    try:
        with srv.client() as c:
            def chunks(n):  # a chunked body declares no length
                for _ in range(n):
                    yield b"x" * (1 << 16)

            for path in ("/v1/maps", "/v1/plans"):
                r = c.post(path, content=chunks(64), headers={"content-type": "application/json"})
                assert r.status_code == 413 and "limit of 1048576 bytes" in r.json()["detail"], r.text
                r = c.post(path, content=b" " * (2 << 20), headers={"content-type": "application/json"})
                assert r.status_code == 413 and "2097152 bytes is over the limit" in r.json()["detail"], r.text
            files = [("file", ("big.map", b"type octile\nheight 2\nwidth 2\nmap\n" + b"." * (2 << 20)))]
            assert c.post("/v1/maps", files=files).status_code == 413
            assert c.get("/v1/maps").json()["maps"] == [] and c.get("/v1/plans").json()["total"] == 0
            # under the cap, an inline map plans as before (decoded and validated off the event loop)
            grid = {"info": {"resolution": 0.1, "width": 300, "height": 300}, "data": [0] * 90_000}
            r = c.post("/v1/plans", json={"map": grid, "robot": {"model": "omni"}, "start": [1, 1, 0],
                                          "goal": [20, 20, 0], "time_limit": 1})
            assert r.status_code == 200 and r.json()["status"] == "exact"
            assert c.get("/livez").status_code == 200
    finally:
        srv.stop()


def _png(width: int, height: int) -> bytes:
    """A PNG whose header claims width x height pixels, with one small zlib stream: a decompression bomb's shape."""
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    rows = zlib.compress(b"\x00" + b"\xff" * 64, 9)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", rows) + chunk(b"IEND", b"")


def _corpus(secret: str) -> list:
    """(label, multipart files) of hostile uploads: each must be refused with a 4xx problem document."""
    secret_name = os.path.basename(secret)
    nested = b"[" * 100_000 + b"]" * 100_000
    laughs = (b'<?xml version="1.0"?><!DOCTYPE s [<!ENTITY a "aaaaaaaaaa">' +
              b"".join(b'<!ENTITY %s "%s">' % (chr(98 + i).encode(), (b"&" + chr(97 + i).encode() + b";") * 10)
                       for i in range(8)) + b']><svg xmlns="http://www.w3.org/2000/svg"><text>&i;</text></svg>')
    return [
        ("absolute image path", [("file", ("m.yaml", YAML % secret.encode()))]),
        ("traversal image path", [("file", ("m.yaml", YAML % (b"../../../../../../" + secret.lstrip("/").encode())))]),
        ("a server file by its name", [("file", ("m.yaml", YAML % secret_name.encode()))]),
        ("a traversal file name", [("file", ("../../../../etc/m.yaml", YAML % b"/etc/passwd"))]),
        ("YAML python tag", [("file", ("m.yaml", b"image: !!python/object/apply:os.system ['true']\nresolution: 0.1\n"
                                       b"origin: [0, 0, 0]\n"))]),
        ("YAML non-finite resolution", [("file", ("m.yaml", b"image: m.pgm\nresolution: .nan\norigin: [0, 0, 0]\n")),
                                        ("file", ("m.pgm", b"P5\n2 2\n255\n" + b"\xff" * 4))]),
        ("XXE", [("file", ("m.svg", b'<?xml version="1.0"?><!DOCTYPE s [<!ENTITY x SYSTEM "file://' + secret.encode()
                           + b'">]><svg xmlns="http://www.w3.org/2000/svg"><text>&x;</text></svg>'))]),
        ("external DTD", [("file", ("m.svg", b'<?xml version="1.0"?><!DOCTYPE svg SYSTEM "file:///etc/passwd">'
                                    b'<svg xmlns="http://www.w3.org/2000/svg"/>'))]),
        ("entity bomb", [("file", ("m.svg", laughs))]),
        ("SVG scale inf", [("file", ("m.svg", b'<svg xmlns="http://www.w3.org/2000/svg"><g transform="scale(1e308)">'
                                     b'<rect x="0" y="0" width="1e308" height="1e308"/></g></svg>'))]),
        ("GeoJSON 1e308", [("file", ("m.geojson", json.dumps({"type": "Polygon", "coordinates": [
            [[0, 0], [1e308, 0], [1e308, 1e308], [0, 0]]]}).encode()))]),
        ("WKT nan", [("file", ("m.wkt", b"POLYGON ((0 0, nan 0, 1 1, 0 0))"))]),
        ("deep nesting", [("file", ("m.geojson", nested))]),
        ("PNG bomb header", [("file", ("m.png", _png(100_000, 100_000)))]),
        ("PNG over the cell cap", [("file", ("m.png", _png(6_000, 6_000)))]),
        ("PGM bomb header", [("file", ("m.pgm", b"P5\n100000 100000\n255\n" + b"\x00" * 64))]),
        ("MovingAI vast", [("file", ("m.map", b"type octile\nheight 1000000000\nwidth 1000000000\nmap\n..\n"))]),
        ("garbage", [("file", ("m.yaml", os.urandom(4096)))]),
    ]


def test_hostile_uploads_are_refused_read_no_server_file_and_store_nothing(tmp_path, secret):
    import resource

    srv = Server(db=str(tmp_path / "fuzz.db"), workers=1)
    marker = open(secret, "rb").read()[-64:]  # bytes of the server's file that no answer may carry
    try:
        with srv.client() as c:
            peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
            for label, files in _corpus(secret):
                r = c.post("/v1/maps", files=files)
                assert 400 <= r.status_code < 500, (label, r.status_code, r.text[:300])
                too_large = label in ("PNG bomb header", "PNG over the cell cap", "PGM bomb header", "MovingAI vast",
                                      "GeoJSON 1e308")
                assert (r.status_code == 413) == too_large, (label, r.status_code)  # over a limit, or unreadable
                assert r.headers["content-type"].startswith("application/problem+json"), label
                doc = r.json()
                assert doc["status"] == r.status_code and doc["detail"], label
                for server_path in (tempfile.gettempdir(), "/work", "/root", os.path.dirname(secret), "/etc/passwd"):
                    assert server_path not in r.text, (label, r.text[:300])
                assert marker not in r.content and b"root:x:" not in r.content, label
            # memory: bounded (the bombs are refused from their headers, before they are decoded)
            grown = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - peak) / 1024
            assert grown < 512, f"the process's peak memory grew by {grown:.0f} MiB"
            assert c.get("/v1/maps").json()["maps"] == []  # nothing stored from a refused upload
            assert c.get("/livez").status_code == 200
    finally:
        srv.stop()


def _big_grid(n=400, value=0):
    """An OccupancyGrid of n x n cells: its JSON is larger than the bodies the service reads in its own process."""
    return {"info": {"resolution": 0.1, "width": n, "height": n}, "data": [value] * (n * n)}


@pytest.mark.parametrize("path,body,status,needle,field", [
    ("/v1/plans", b'{"map": ' + json.dumps(_big_grid()).encode() + b', "robot": ', 400, "at character", None),
    ("/v1/plans", {"map": _big_grid(), "robot": {"model": "omni"}, "start": [1, 1, 0], "goal": [2, 2, 0],
                   "time_lmit": 1}, 422, "time_lmit", "time_lmit"),
    ("/v1/plans", {"map": {**_big_grid(), "data": [0] * 1000 + [101] * 159_000}, "robot": {"model": "omni"},
                   "start": [1, 1, 0], "goal": [2, 2, 0]}, 422, "less than or equal to 100", "map.data.1000"),
    ("/v1/plans", {"map": {**_big_grid(), "data": [0] * 150_000}, "robot": {"model": "omni"}, "start": [1, 1, 0],
                   "goal": [2, 2, 0]}, 422, "data has 150000 values", "data"),
    ("/v1/plans", {"map": _big_grid(), "map_id": "x", "robot": {"model": "omni"}, "start": [1, 1, 0],
                   "goal": [2, 2, 0]}, 422, "exactly one of map_id and map", "map_id"),
    ("/v1/plans", b"[" * 150_000 + b"]" * 150_000, 400, "nests too deeply", None),
    ("/v1/maps", b'{"info": ' + b" " * 400_000, 400, "character", None),
    ("/v1/maps", {**_big_grid(), "data": [0] * 150_000}, 422, "data has 150000 values", "data"),
])
def test_a_large_body_read_in_the_service_s_decoding_process_is_answered_as_a_small_one(server, path, body, status,
                                                                                         needle, field):
    with server.client() as c:
        raw = body if isinstance(body, bytes) else json.dumps(body).encode()
        assert len(raw) > 256 * 1024  # api.service.OFF_LOOP_BYTES: read in the decoding process
        r = c.post(path, content=raw, headers={"content-type": "application/json"})
        assert r.status_code == status, r.text
        doc = r.json()
        assert needle in doc["detail"] and doc.get("field") == field, doc
        assert "Traceback" not in r.text and "/tmp" not in r.text
        # and a large valid grid is stored as a small one is
        r = c.post("/v1/maps", json={**_big_grid(value=100), "name": "walls"})
        assert r.status_code == 201 and r.json()["occupied_cells"] == 160_000 and r.json()["name"] == "walls"
