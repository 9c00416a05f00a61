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
