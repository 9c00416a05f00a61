"""Polygon worlds: GeoJSON, WKT and SVG files as obstacle polygons in metres."""

from __future__ import annotations

import json
import logging

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon, shape

from wheelplan.maps.errors import MapFormatError, MapTooLarge
from wheelplan.maps.files import read_text
from wheelplan.maps.map import Map
from wheelplan.maps.svg import svg_shapes

log = logging.getLogger("wheelplan.maps")


def _polygons(geom, where: str) -> list[Polygon]:
    """The polygons of a geometry, each valid: invalid ones are repaired by shapely.make_valid (logged)."""
    if geom.is_empty:
        return []
    if geom.geom_type == "Polygon":
        parts = [geom]
    elif geom.geom_type in ("MultiPolygon", "GeometryCollection"):
        parts = [p for g in geom.geoms for p in _polygons(g, where)]
        return parts
    else:
        raise MapFormatError(f"{where}: obstacles must be polygons, got a {geom.geom_type}")
    out = []
    for p in parts:
        if not p.is_valid:
            reason = shapely.is_valid_reason(p)
            # 'structure' fills by the nonzero rule (SVG's default fill-rule), which covers the even-odd reading:
            # the conservative repair, and near-linear where 'linework' takes minutes on a few hundred crossings
            fixed = shapely.make_valid(p, method="structure", keep_collapsed=False)
            log.warning("%s: repaired an invalid polygon (%s)", where, reason)
            out.extend(g for g in getattr(fixed, "geoms", [fixed]) if g.geom_type == "Polygon" and g.area > 0)
        elif p.area > 0:
            out.append(p)
    return out


def _bounds(polys, given, where) -> tuple[float, float, float, float]:
    if given is not None:
        try:
            b = tuple(float(v) for v in given)
        except (TypeError, ValueError):
            raise MapFormatError(f"{where}: bounds must be (xmin, ymin, xmax, ymax), got {given!r}") from None
        if len(b) != 4:
            raise MapFormatError(f"{where}: bounds must be (xmin, ymin, xmax, ymax), got {given!r}")
        return b
    if not polys:
        raise MapFormatError(f"{where}: no obstacle polygons and no bounds")
    return tuple(float(v) for v in shapely.total_bounds(np.array(polys, dtype=object)))


#: default largest number of vertices a polygon map may have, counted before its geometry is built
MAX_VERTICES = 200_000


def _check_vertices(n: int, where: str, max_vertices: int) -> None:
    if n > max_vertices:
        raise MapTooLarge(f"{where}: {n} vertices or more is over the limit of {max_vertices}")


def _coordinates(geom, where: str, max_vertices: int) -> int:
    """How many positions a GeoJSON geometry holds, stopping (MapTooLarge) past ``max_vertices``."""
    n, stack = 0, [geom]
    while stack:
        g = stack.pop()
        if isinstance(g, dict):
            stack.extend(g.get(k) for k in ("coordinates", "geometries", "geometry", "features") if k in g)
        elif isinstance(g, list):
            if g and all(isinstance(v, (int, float)) for v in g):
                n += 1
                _check_vertices(n, where, max_vertices)
            else:
                stack.extend(g)
    return n


def _check_scale(scale, where: str) -> float:
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not 1e-9 <= scale <= 1e9:
        raise MapFormatError(f"{where}: scale must be a number from 1e-09 to 1e+09, got {repr(scale)[:40]}")
    return float(scale)


def _scaled(polys, scale: float):
    return [shapely.affinity.scale(p, scale, scale, origin=(0, 0)) for p in polys] if scale != 1.0 else polys


def load_geojson(path: str, scale: float = 1.0, bounds=None, max_vertices: int = MAX_VERTICES) -> Map:
    """Polygon, MultiPolygon, Feature or FeatureCollection; bounds from ``bounds=``, a ``bbox`` member, or the obstacles."""
    scale = _check_scale(scale, path)
    text = read_text(path)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise MapFormatError(f"{path}: not valid JSON ({e.msg} at line {e.lineno})") from None
    if not isinstance(doc, dict) or "type" not in doc:
        raise MapFormatError(f"{path}: not a GeoJSON object (no 'type')")
    _coordinates(doc, path, max_vertices)
    geoms = doc.get("features") if doc["type"] == "FeatureCollection" else [doc]
    polys = []
    for k, g in enumerate(geoms or []):
        geom = g.get("geometry") if isinstance(g, dict) and g.get("type") == "Feature" else g
        try:
            polys += _polygons(shape(geom), f"{path}: feature {k}")
        except (ValueError, TypeError, AttributeError, KeyError) as e:
            raise MapFormatError(f"{path}: feature {k} is not a valid geometry ({e})") from None
    polys = _scaled(polys, scale)
    if bounds is None and "bbox" in doc:
        bounds = [scale * float(v) for v in doc["bbox"][:4]]
    return Map(_bounds(polys, bounds, path), polygons=tuple(polys), source=path)


def load_wkt(path: str, scale: float = 1.0, bounds=None, max_vertices: int = MAX_VERTICES) -> Map:
    """One WKT geometry per line (or one GEOMETRYCOLLECTION); bounds from ``bounds=`` or the obstacles."""
    scale = _check_scale(scale, path)
    text = read_text(path)
    # every vertex but a ring's last is followed by a comma: a bound on the vertices before any is parsed
    _check_vertices(text.count(",") + 1, path, max_vertices)
    lines = text.splitlines()
    polys = []
    for k, line in enumerate(lines, start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            geom = shapely.from_wkt(line)
        except shapely.errors.GEOSException as e:
            raise MapFormatError(f"{path}:{k}: not valid WKT ({e})") from None
        polys += _polygons(geom, f"{path}:{k}")
    polys = _scaled(polys, scale)
    return Map(_bounds(polys, bounds, path), polygons=tuple(polys), source=path)


def svg_polygons(path: str, scale: float = 1.0, max_vertices: int = MAX_VERTICES) -> tuple[list[Polygon], tuple | None]:
    """The filled shapes of an SVG as polygons in world coordinates (x, -y) * scale, and the viewBox bounds.

    Each closed subpath is one polygon; holes are not cut (filled, which is conservative).
    """
    scale = _check_scale(scale, path)
    rings, view = svg_shapes(path, max_vertices)
    polys = []
    for k, r in enumerate(rings):
        polys += _polygons(Polygon(np.column_stack([r[:, 0], -r[:, 1]]) * scale), f"{path}: shape {k}")
    b = None if view is None else (view[0] * scale, -view[3] * scale, view[2] * scale, -view[1] * scale)
    return polys, b


def load_svg(path: str, scale: float = 1.0, bounds=None, max_vertices: int = MAX_VERTICES) -> Map:
    """Inkscape/SVG obstacles; bounds from ``bounds=`` or the viewBox."""
    polys, view = svg_polygons(path, scale, max_vertices)
    if not polys:
        raise MapFormatError(f"{path}: no <path>, <rect> or <polygon> shapes")
    return Map(_bounds(polys, bounds if bounds is not None else view, path), polygons=tuple(polys), source=path)


__all__ = ["MultiPolygon", "load_geojson", "load_svg", "load_wkt", "svg_polygons"]
