"""Map loading: the real maps of ../shared/data against values derived here without maps' own code."""

import math
import os
import re

import numpy as np
import pytest

from wheelplan import maps
from wheelplan.maps import MapFormatError

SHARED = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "maps")
needs_shared = pytest.mark.skipif(not os.path.isdir(SHARED), reason="../shared/data is not in this clone (developers' workspace only)")


def read_pgm(path):
    """A binary PGM (P5, 8 bit) parsed by hand: (H, W) uint8, first row = top of the image."""
    data = open(path, "rb").read()
    tokens = re.match(rb"P5\s+(?:#.*\s+)*(\d+)\s+(\d+)\s+(\d+)\s", data)
    w, h, maxval = (int(t) for t in tokens.groups())
    assert maxval == 255
    return np.frombuffer(data[tokens.end():tokens.end() + w * h], dtype=np.uint8).reshape(h, w)


@needs_shared
@pytest.mark.parametrize("name,res,origin,free_t", [
    ("depot", 0.05, (0.0, 0.0), 0.25), ("tb3_sandbox", 0.05, (-10.0, -10.0), 0.196),
    ("map_circular", 0.05, (-10.0, -10.0), 0.196),
])
def test_ros_maps(name, res, origin, free_t):
    grey = read_pgm(os.path.join(SHARED, "ros", name + ".pgm")).astype(int)
    # occupancy probability p = (255 - x) / 255; occupied at p >= 0.65, free at p <= free_thresh
    occupied_px = 255 - grey >= 0.65 * 255
    free_px = 255 - grey <= free_t * 255
    m = maps.load(os.path.join(SHARED, "ros", name + ".yaml"))
    h, w = grey.shape
    assert m.shape == (h, w) and m.resolution == res and m.origin == origin
    assert m.bounds == pytest.approx((origin[0], origin[1], origin[0] + w * res, origin[1] + h * res))
    assert m.occupied.sum() == (~free_px).sum()  # unknown counts as blocked by default
    assert m.unknown.sum() == (~free_px & ~occupied_px).sum()
    # row 0 of the map is the bottom row of the image
    assert np.array_equal(m.occupied[0], ~free_px[-1]) and np.array_equal(m.occupied[-1], ~free_px[0])
    free = maps.load(os.path.join(SHARED, "ros", name + ".yaml"), unknown="free")
    assert free.occupied.sum() == occupied_px.sum()


@needs_shared
@pytest.mark.parametrize("name", ["arena", "maze512-32-9", "random-32-32-10", "Denver_1_256"])
def test_movingai_maps(name):
    text = open(os.path.join(SHARED, "movingai", name + ".map")).read().split("\n")
    h, w = int(text[1].split()[1]), int(text[2].split()[1])
    rows = text[4:4 + h]
    blocked = sum(sum(c in "@OTSW" for c in r) for r in rows)
    m = maps.load(os.path.join(SHARED, "movingai", name + ".map"), cell_size=0.5)
    assert m.shape == (h, w) and m.resolution == 0.5 and m.bounds == (0.0, 0.0, w * 0.5, h * 0.5)
    assert m.occupied.sum() == blocked
    assert [c in "@OTSW" for c in rows[0]] == m.occupied[-1].tolist()


@needs_shared
def test_movingai_scenarios_are_on_free_cells():
    m = maps.load(os.path.join(SHARED, "movingai", "arena.map"))
    scen = maps.load_scen(os.path.join(SHARED, "movingai", "arena.map.scen"))
    assert len(scen) == 160
    for s in scen:
        (sx, sy, sth), (gx, gy, gth) = s.poses()
        r, c = m.cell_of([(sx, sy), (gx, gy)]).T
        assert not m.occupied[r, c].any()
        assert sth == gth and (s.start_cell == s.goal_cell or sth == pytest.approx(math.atan2(gy - sy, gx - sx)))


def write(tmp_path, name, content, mode="w"):
    p = tmp_path / name
    with open(p, mode) as f:
        f.write(content)
    return str(p)


def ros_pair(tmp_path, yaml_text, pgm=b"P5\n2 2\n255\n\x00\xff\x80\xfe"):
    write(tmp_path, "m.pgm", pgm, "wb")
    return write(tmp_path, "m.yaml", yaml_text)


def test_small_ros_map_by_hand(tmp_path):
    # image rows (top first): black, white / grey 128, near-white 254
    m = maps.load(ros_pair(tmp_path, "image: m.pgm\nresolution: 0.1\norigin: [1, 2, 0]\n"))
    assert m.occupied.tolist() == [[True, False], [True, False]]  # grey 128 is unknown -> blocked
    assert m.unknown.tolist() == [[True, False], [False, False]]
    assert m.bounds == pytest.approx((1.0, 2.0, 1.2, 2.2))


@pytest.mark.parametrize("yaml_text,pgm,needle", [
    ("image: nothere.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n", None, "no such image"),
    ("image: m.pgm\norigin: [0, 0, 0]\n", None, "no 'resolution'"),
    ("image: m.pgm\nresolution: -0.1\norigin: [0, 0, 0]\n", None, "'resolution' must be > 0"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\noccupied_thresh: 0.2\nfree_thresh: 0.5\n", None, "thresholds"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0]\n", None, "origin"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nmode: fancy\n", None, "mode"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n", b"P5\n20 20\n255\n\x00\x01", "not a readable image"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n", b"this is not an image", "not a readable image"),
    ("image: [m.pgm\n", None, "not valid YAML"),
])
def test_bad_ros_maps(tmp_path, yaml_text, pgm, needle):
    path = ros_pair(tmp_path, yaml_text, pgm) if pgm else ros_pair(tmp_path, yaml_text)
    with pytest.raises(MapFormatError, match=re.escape(needle)) as e:
        maps.load(path)
    assert "m.yaml" in str(e.value) or "m.pgm" in str(e.value) or "nothere" in str(e.value)


def test_cell_limit(tmp_path):
    path = ros_pair(tmp_path, "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n")
    with pytest.raises(MapFormatError, match="over the limit of 3"):
        maps.load(path, max_cells=3)


@pytest.mark.parametrize("text,needle", [
    ("type octile\nheight 3\nwidth 2\nmap\n..\n..\n", "height 3 but there are 2 rows"),
    ("type octile\nheight 2\nwidth 2\nmap\n..\n...\n", "width 2 but the row has 3"),
    ("type octile\nwidth 2\nmap\n..\n", "no 'height'"),
    ("type octile\nheight 1\nwidth 2\nmap\n.?\n", "unknown cell character"),
    ("type octile\nheight 1\nwidth 2\n", "no 'map' line"),
])
def test_bad_movingai_maps(tmp_path, text, needle):
    with pytest.raises(MapFormatError, match=re.escape(needle)):
        maps.load(write(tmp_path, "bad.map", text))


def test_unknown_format_and_missing_file(tmp_path):
    with pytest.raises(MapFormatError, match="no such file"):
        maps.load(str(tmp_path / "nothing.pgm"))
    with pytest.raises(MapFormatError, match="unknown map format"):
        maps.load(write(tmp_path, "x.txt", "hello"))


@needs_shared
@pytest.mark.parametrize("scen,mapname", [
    ("arena.map.scen", "arena.map"), ("maze512-32-9.map.scen", "maze512-32-9.map"),
    ("random-32-32-10-random-1.scen", "random-32-32-10.map"), ("Denver_1_256.map.scen", "Denver_1_256.map"),
])
def test_every_scenario_file_loads_onto_free_cells(scen, mapname):
    path = os.path.join(SHARED, "movingai", scen)
    rows = [l for l in open(path).read().splitlines()[1:] if l.strip()]
    got = maps.load_scen(path)
    assert len(got) == len(rows)
    m = maps.load(os.path.join(SHARED, "movingai", mapname))
    h = m.shape[0]
    for s in got[:: max(1, len(got) // 200)]:
        assert (s.width, s.height) == (m.shape[1], h)
        for cx, cy in (s.start_cell, s.goal_cell):
            assert not m.occupied[h - 1 - cy, cx]  # rows count from the top in the file


@needs_shared
@pytest.mark.parametrize("name", ["car.svg", "warehouse_robot.svg"])
def test_footprint_svgs_load_as_maps_too(name):
    m = maps.load(os.path.join(SHARED, "polygons", name))
    assert len(m.polygons) == 1 and m.polygons[0].area > 0.5 * (m.bounds[2] - m.bounds[0]) * (m.bounds[3] - m.bounds[1])


def test_truncated_png(tmp_path):
    from PIL import Image

    Image.fromarray(np.zeros((50, 50), dtype=np.uint8)).save(tmp_path / "m.png")
    data = (tmp_path / "m.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(MapFormatError, match="cut.png: not a readable image"):
        maps.load(str(tmp_path / "cut.png"))
    (tmp_path / "m.yaml").write_text("image: cut.png\nresolution: 0.1\norigin: [0, 0, 0]\n")
    with pytest.raises(MapFormatError, match="cut.png: not a readable image"):
        maps.load(str(tmp_path / "m.yaml"))
