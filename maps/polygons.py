"""Polygon worlds: GeoJSON, WKT and SVG files as obstacle polygons in metres."""

from __future__ import annotations

import json
import logging

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon, shape

from wheelplan.maps.errors import MapFormatError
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
            fixed = shapely.make_valid(p)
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


def _scaled(polys, scale: float):
    return [shapely.affinity.scale(p, scale, scale, origin=(0, 0)) for p in polys] if scale != 1.0 else polys


def load_geojson(path: str, scale: float = 1.0, bounds=None) -> Map:
    """Polygon, MultiPolygon, Feature or FeatureCollection; bounds from ``bounds=``, a ``bbox`` member, or the obstacles."""
    text = read_text(path)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise MapFormatError(f"{path}: not valid JSON ({e.msg} at line {e.lineno})") from None
    if not isinstance(doc, dict) or "type" not in doc:
        raise MapFormatError(f"{path}: not a GeoJSON object (no 'type')")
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


def load_wkt(path: str, scale: float = 1.0, bounds=None) -> Map:
    """One WKT geometry per line (or one GEOMETRYCOLLECTION); bounds from ``bounds=`` or the obstacles."""
    lines = read_text(path).splitlines()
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


def svg_polygons(path: str, scale: float = 1.0) -> tuple[list[Polygon], tuple | None]:
    """The filled shapes of an SVG as polygons in world coordinates (x, -y) * scale, and the viewBox bounds.

    Each closed subpath is one polygon; holes are not cut (filled, which is conservative).
    """
    rings, view = svg_shapes(path)
    polys = []
    for k, r in enumerate(rings):
        polys += _polygons(Polygon(np.column_stack([r[:, 0], -r[:, 1]]) * scale), f"{path}: shape {k}")
    b = None if view is None else (view[0] * scale, -view[3] * scale, view[2] * scale, -view[1] * scale)
    return polys, b


def load_svg(path: str, scale: float = 1.0, bounds=None) -> Map:
    """Inkscape/SVG obstacles; bounds from ``bounds=`` or the viewBox."""
    polys, view = svg_polygons(path, scale)
    if not polys:
        raise MapFormatError(f"{path}: no <path>, <rect> or <polygon> shapes")
    return Map(_bounds(polys, bounds if bounds is not None else view, path), polygons=tuple(polys), source=path)


__all__ = ["MultiPolygon", "load_geojson", "load_svg", "load_wkt", "svg_polygons"]
