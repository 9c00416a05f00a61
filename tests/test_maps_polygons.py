"""Polygon worlds, plain images, conversions and footprints."""

import json
import logging
import math
import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import shapely
from PIL import Image

from wheelplan import maps
from wheelplan.maps import MapFormatError
from wheelplan.maps.footprint import Footprint

SHARED = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "maps")
needs_shared = pytest.mark.skipif(not os.path.isdir(SHARED), reason="../shared/data is not in this clone (developers' workspace only)")


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


SVG = """<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 20 10">
  <g transform="translate(1,2)">
    <path d="M 0,0 H 4 V 2 H 0 Z"/>
    <path d="m 10 1 l 2 0 l 0 2 l -2 0 z" transform="scale(2)"/>
  </g>
  <rect x="15" y="6" width="2" height="3"/>
  <path d="M 2 6 C 2 8, 4 8, 4 6 Z"/>
</svg>"""


def test_svg_paths_transforms_and_viewbox(tmp_path):
    m = maps.load(write(tmp_path, "w.svg", SVG), scale=0.5)
    assert m.bounds == pytest.approx((0.0, -5.0, 10.0, 0.0))  # viewBox, y flipped, scaled
    areas = sorted(round(p.area, 6) for p in m.polygons)
    # user-unit areas 4x2 box, 2x2 box scaled by 2 (4x4), 2x3 rect, times 0.25 for scale 0.5
    assert areas[-3:] == pytest.approx([1.5, 2.0, 4.0])
    # the cubic bump: x = 6t^2 - 4t^3, y = 6t(1 - t) about its start, area = int y dx = 72/30 user units^2
    assert areas[0] == pytest.approx(72 / 30 * 0.25, rel=0.01)
    # the first box: x in [1, 5], y in [2, 4] in SVG user units -> world x [0.5, 2.5], y [-2, -1]
    assert any(p.normalize().equals_exact(shapely.box(0.5, -2.0, 2.5, -1.0).normalize(), 1e-9) for p in m.polygons)
    # the scaled path: (10..12, 1..3) * 2 + (1, 2) -> x [21, 25], y [4, 8] user units -> world
    assert any(np.allclose(p.bounds, (10.5, -4.0, 12.5, -2.0)) for p in m.polygons)


def test_svg_arcs_and_quadratics(tmp_path):
    # a circle of radius 1 drawn with two arcs, and a quadratic hump
    svg = """<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 10 10">
      <path d="M 4 5 A 1 1 0 0 1 6 5 A 1 1 0 0 1 4 5 Z"/>
      <path d="M 0 0 Q 1 2 2 0 Z"/></svg>"""
    m = maps.load(write(tmp_path, "a.svg", svg))
    circle, hump = sorted(m.polygons, key=lambda p: -p.area)
    assert circle.area == pytest.approx(math.pi, rel=0.02)
    assert circle.centroid.x == pytest.approx(5.0) and circle.centroid.y == pytest.approx(-5.0)
    assert hump.area == pytest.approx(2 * 2 / 3 * 1.0, rel=0.02)  # a parabola of height 1 over width 2


@needs_shared
@pytest.mark.parametrize("name,count", [("parking1.svg", 13), ("parking2.svg", 16)])
def test_real_svg_worlds(name, count, caplog):
    path = os.path.join(SHARED, "polygons", name)
    # count the drawn shapes independently with ElementTree
    n_paths = sum(1 for el in ET.parse(path).iter() if el.tag.endswith("}path"))
    assert n_paths == count
    with caplog.at_level(logging.WARNING, logger="wheelplan.maps"):
        m = maps.load(path)
    assert len(m.polygons) >= count and all(p.is_valid for p in m.polygons)
    root = ET.parse(path).getroot()
    vb = [float(v) for v in root.get("viewBox").split()]
    assert m.bounds == pytest.approx((vb[0], -vb[1] - vb[3], vb[0] + vb[2], -vb[1]))
    for p in m.polygons:  # every obstacle lies within the drawing
        assert shapely.box(*m.bounds).buffer(1e-9).contains(p)


def test_geojson_and_wkt(tmp_path):
    fc = {"type": "FeatureCollection", "bbox": [0, 0, 10, 8], "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [[[1, 1], [3, 1], [3, 2], [1, 2], [1, 1]]]}},
        {"type": "Feature", "properties": {}, "geometry": {"type": "MultiPolygon", "coordinates": [
            [[[5, 5], [6, 5], [6, 6], [5, 5]]], [[[7, 1], [9, 1], [9, 3], [7, 3], [7, 1]]]]}},
    ]}
    m = maps.load(write(tmp_path, "w.geojson", json.dumps(fc)))
    assert m.bounds == (0, 0, 10, 8) and sorted(p.area for p in m.polygons) == pytest.approx([0.5, 2.0, 4.0])
    single = maps.load(write(tmp_path, "p.json", json.dumps(fc["features"][0]["geometry"])), bounds=(0, 0, 4, 4))
    assert len(single.polygons) == 1 and single.bounds == (0, 0, 4, 4)
    w = maps.load(write(tmp_path, "w.wkt", "POLYGON ((1 1, 3 1, 3 2, 1 2, 1 1))\n# a comment\nMULTIPOLYGON (((5 5, 6 5, 6 6, 5 5)))\n"), scale=2.0)
    assert sorted(p.area for p in w.polygons) == pytest.approx([2.0, 8.0]) and w.bounds == (2.0, 2.0, 12.0, 12.0)


def test_invalid_polygon_is_repaired_and_logged(tmp_path, caplog):
    bowtie = {"type": "Polygon", "coordinates": [[[0, 0], [2, 2], [2, 0], [0, 2], [0, 0]]]}
    with caplog.at_level(logging.WARNING, logger="wheelplan.maps"):
        m = maps.load(write(tmp_path, "b.geojson", json.dumps(bowtie)), bounds=(0, 0, 2, 2))
    assert all(p.is_valid for p in m.polygons) and sum(p.area for p in m.polygons) == pytest.approx(2.0)
    assert "repaired an invalid polygon" in caplog.text and "b.geojson" in caplog.text


@pytest.mark.parametrize("name,text,needle", [
    ("empty.svg", '<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 1 1"><g/></svg>', "no <path>"),
    ("bad.svg", "<svg><path d=", "not valid XML"),
    ("cmd.svg", '<svg xmlns="http://www.w3.org/2000/svg"><path d="10 10 L 2 2"/></svg>', "must start with a command"),
    ("tr.svg", '<svg xmlns="http://www.w3.org/2000/svg"><path transform="warp(2)" d="M0 0 L1 0 L1 1 Z"/></svg>', "unknown transform"),
    ("html.svg", "<html/>", "not <svg>"),
    ("bad.geojson", "{not json", "not valid JSON"),
    ("line.geojson", '{"type": "LineString", "coordinates": [[0, 0], [1, 1]]}', "must be polygons"),
    ("bad.wkt", "POLYGON ((0 0, 1 0", "not valid WKT"),
    ("nobounds.wkt", "", "no obstacle polygons and no bounds"),
])
def test_bad_polygon_files(tmp_path, name, text, needle):
    with pytest.raises(MapFormatError, match=needle) as e:
        maps.load(write(tmp_path, name, text))
    assert name in str(e.value)


def test_wrong_option_for_format(tmp_path):
    p = write(tmp_path, "w.wkt", "POLYGON ((1 1, 3 1, 3 2, 1 2, 1 1))")
    with pytest.raises(MapFormatError, match="cell_size do not apply to .wkt"):
        maps.load(p, cell_size=2.0)


def test_plain_image(tmp_path):
    a = np.full((4, 6), 255, dtype=np.uint8)
    a[0, :2] = 0      # top-left corner dark
    a[3, 5] = 100     # bottom-right, darker than half
    a[2, 2] = 200     # light: free
    Image.fromarray(a).save(tmp_path / "m.png")
    m = maps.load(str(tmp_path / "m.png"), resolution=0.5)
    assert m.shape == (4, 6) and m.bounds == (0.0, 0.0, 3.0, 2.0)
    assert m.occupied.sum() == 3 and m.occupied[3, 0] and m.occupied[3, 1] and m.occupied[0, 5]
    with pytest.raises(MapFormatError, match="over the limit"):
        maps.load(str(tmp_path / "m.png"), max_cells=10)
    with pytest.raises(MapFormatError, match="resolution"):
        maps.load(str(tmp_path / "m.png"), resolution=0)


@needs_shared
def test_intel_lab_image():
    path = os.path.join(SHARED, "images", "intel-lab.png")
    with Image.open(path) as im:
        rgb = np.asarray(im.convert("RGB"), dtype=float)
    dark = rgb.mean(axis=2) / 255 < 0.5
    m = maps.load(path, resolution=0.05)
    assert m.shape == dark.shape and m.occupied.sum() == dark.sum()
    assert np.array_equal(m.occupied[::-1], dark)


def test_rectangles_merge_and_round_trip(rng):
    occ = rng.random((60, 80)) < 0.3
    occ[10:30, 20:50] = True  # a solid block becomes few rectangles
    m = maps.Map.from_grid(occ, 0.1, (-2.0, 3.0))
    r = maps.rectangles(m)
    assert len(r) < occ.sum() / 2
    area = np.sum((r[:, 2] - r[:, 0]) * (r[:, 3] - r[:, 1]))
    assert area == pytest.approx(occ.sum() * 0.01)
    assert shapely.union_all(shapely.box(*r.T)).area == pytest.approx(area)  # no overlaps
    back = maps.rasterize(maps.grid_to_polygons(m), 0.1)
    assert back.origin == (-2.0, 3.0) and np.array_equal(back.occupied, occ)
    solid = maps.Map.from_grid(np.ones((5, 7), dtype=bool), 1.0)
    assert len(maps.rectangles(solid)) == 1


def test_rasterize_polygons():
    m = maps.Map((0.0, 0.0, 4.0, 3.0), polygons=(shapely.box(1.0, 1.0, 2.0, 2.0), shapely.Polygon([(2.5, 0.2), (3.8, 0.2), (3.8, 1.5)])))
    g = maps.rasterize(m, 0.5)
    assert g.shape == (6, 8)
    # the square covers exactly cells (2..3, 2..3); touching neighbours are not occupied
    assert g.occupied[2:4, 2:4].all() and not g.occupied[1, 2] and not g.occupied[2, 1] and not g.occupied[4, 2]
    centres = np.column_stack([(np.arange(8) + 0.5) * 0.5, np.full(8, 0.25)])
    assert g.occupied[0].sum() >= shapely.contains_xy(m.polygons[1], centres[:, 0], centres[:, 1]).sum()


def test_footprints():
    b = Footprint.box(0.6, 0.4, rear=0.1)
    assert b.shape.bounds == pytest.approx((-0.1, -0.2, 0.5, 0.2))
    assert b.inscribed_radius == pytest.approx(0.1) and b.circumscribed_radius == pytest.approx(math.hypot(0.5, 0.2))
    c = Footprint.box(0.6, 0.4)
    assert c.inscribed_radius == pytest.approx(0.2) and c.circumscribed_radius == pytest.approx(math.hypot(0.3, 0.2))
    d = Footprint.circle(0.25)
    assert d.inscribed_radius == d.circumscribed_radius == 0.25
    L = Footprint.polygon([(0, 0), (1, 0), (1, 1), (0.5, 0.2), (0, 1)])
    assert len(L.pieces) >= 2 and sum(shapely.Polygon(p).area for p in L.pieces) == pytest.approx(L.shape.area)
    assert L.at((1.0, 2.0, math.pi / 2)).bounds == pytest.approx((0.0, 2.0, 1.0, 3.0))
    for bad, needle in [(lambda: Footprint.circle(0), "radius"), (lambda: Footprint.box(0.5, -1), "width"),
                        (lambda: Footprint.box(0.5, 0.3, rear=0.7), "rear"), (lambda: Footprint.polygon([(0, 0), (1, 1)]), "at least 3"),
                        (lambda: Footprint.polygon([(0, 0), (1, 1), (1, 0), (0, 1)]), "simple")]:
        with pytest.raises(MapFormatError, match=needle):
            bad()


@needs_shared
def test_footprint_from_svg():
    path = os.path.join(SHARED, "polygons", "car.svg")
    root = ET.parse(path).getroot()
    w, h = (float(v) for v in root.get("viewBox").split()[2:])
    car = Footprint.from_svg(path, scale=0.5)
    x0, y0, x1, y1 = car.shape.bounds
    assert x1 - x0 == pytest.approx(0.5 * w, rel=1e-3) and y1 - y0 == pytest.approx(0.5 * h, rel=1e-3)
    assert (x0 + x1) / 2 == pytest.approx(0.0, abs=1e-9) and (y0 + y1) / 2 == pytest.approx(0.0, abs=1e-9)
    assert 0 < car.inscribed_radius < car.circumscribed_radius
