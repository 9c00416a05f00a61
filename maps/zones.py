"""Zones: places a robot must not enter (keepout) or must cross slowly (speed), from masks as nav2's filters
read them.

A keepout mask is an occupancy grid (a map_server YAML and its image, or any
grid format ``maps.load`` reads): its occupied cells are keepout, its free
cells allowed. ``with_keepout`` makes every place the mask keeps out an
obstacle of the map, so that every planner and the exact certification keep
the robot's whole footprint out of it, as they keep it off a wall (nav2 once
checked only the robot's centre against a zone, navigation2 #3102). The mask
may have its own resolution and origin: a map cell becomes an obstacle when
any keepout cell overlaps it with positive area, which never lets a zone
shrink.

A speed mask (``load_speed_mask``) limits the robot's speed to a percent of
its top speed while any part of its footprint is on a zone's cell
(``SpeedZones``); the time scaling (``wheelplan.execution``) keeps to it.
"""

from __future__ import annotations

import math

import numpy as np
import shapely

from wheelplan.maps.convert import rectangles
from wheelplan.maps.errors import MapFormatError
from wheelplan.maps.map import Map, check_origin, check_resolution


#: how far into a cell (a share of its side) a keepout rectangle must reach to make it an obstacle
EDGE = 1e-9


def with_keepout(m: Map, mask: Map) -> Map:
    """``m`` with the keepout cells of the grid ``mask`` (its occupied cells) made obstacles: on a grid map
    every cell a keepout cell overlaps with positive area, on a polygon map the keepout cells as polygons."""
    if not mask.is_grid:
        raise MapFormatError(f"{mask.source or 'keepout mask'}: a keepout mask is a grid (nav2's keepout filter "
                             "reads an occupancy grid)")
    boxes = rectangles(mask)
    if not m.is_grid:
        extra = tuple(shapely.box(*b) for b in boxes)
        return Map(m.bounds, polygons=(*m.polygons, *extra), source=m.source)
    occupied = m.occupied.copy()
    h, w = occupied.shape
    ox, oy, res = m.origin[0], m.origin[1], m.resolution
    for x0, y0, x1, y1 in boxes:
        # the cells whose open interior the rectangle meets: a rectangle ending on a cell's edge leaves it be
        # (to within EDGE of a cell: a mask on the map's own grid lands on its edges but for rounding)
        c0, c1 = max(0, math.floor((x0 - ox) / res + EDGE)), min(w, math.ceil((x1 - ox) / res - EDGE))
        r0, r1 = max(0, math.floor((y0 - oy) / res + EDGE)), min(h, math.ceil((y1 - oy) / res - EDGE))
        if c0 < c1 and r0 < r1:
            occupied[r0:r1, c0:c1] = True
    return Map(m.bounds, occupied, m.resolution, m.origin, m.unknown, m.polygons, m.source)


class SpeedZones:
    """Speed limits over the map, as nav2's speed filter reads its mask (percent type, base 0, multiplier 1): a
    cell's value 1 - 99 limits the robot to that percent of its top speed while any part of its footprint is on
    the cell; 0, 100 and unknown cells limit nothing.  ``percent`` (H, W), row 0 the lowest y, cells of
    ``resolution`` m from ``origin`` (m)."""

    def __init__(self, percent: np.ndarray, resolution: float, origin: tuple[float, float], source: str = ""):
        self.percent, self.source = percent, source
        self.resolution = check_resolution(resolution, "resolution", source or "speed mask")
        self.origin = check_origin(origin[0], origin[1], source or "speed mask")
        self._levels = []  # (share of the top speed, the cells that limit to it as one geometry), slowest first
        for level in sorted(set(np.unique(percent).tolist()) - {0}):
            if level >= 100:
                continue
            cells = Map.from_grid(percent == level, self.resolution, origin)
            geom = shapely.union_all(shapely.box(*rectangles(cells).T))
            shapely.prepare(geom)
            self._levels.append((level / 100.0, geom))

    def __reduce__(self):  # pickled as its cells: the prepared geometries are made again where it arrives
        return SpeedZones, (self.percent, self.resolution, self.origin, self.source)

    @property
    def levels(self) -> list[float]:
        """The limits the zones set, as shares of the top speed, slowest first."""
        return [share for share, _ in self._levels]

    def limits(self, polygons) -> np.ndarray:
        """(N,) the share of the top speed allowed to each of the (N,) shapely footprints (1 outside every zone)."""
        polygons = np.asarray(polygons, dtype=object)
        out = np.ones(len(polygons))
        for share, geom in reversed(self._levels):  # the slowest zone a footprint touches wins
            out[shapely.intersects(geom, polygons)] = share
        return out


def load_speed_mask(path: str, confined: bool = False) -> SpeedZones:
    """A map_server YAML speed mask (nav2's speed filter): its cells' occupancy values as map_server gives them
    (``scale``: 99 (p - free) / (occupied - free) between the thresholds, 100 above, 0 below; ``raw``: the pixel
    values), as percents of the top speed.  ``confined`` (an upload's files): its image must lie beside it, as a
    map's must (maps.load)."""
    from wheelplan.maps.files import quoted
    from wheelplan.maps.ros import read_image, ros_header

    h = ros_header(path, confined)  # checked as a map's YAML is
    if h.mode not in ("scale", "raw"):
        raise MapFormatError(f"{path}: a speed mask is read in mode scale or raw (its values are percents), got "
                             f"{quoted(h.mode)}")
    grey = read_image(h.image).astype(np.float64)
    if h.mode == "raw":
        percent = grey
    else:
        p = grey / 255.0 if h.negate else (255.0 - grey) / 255.0
        occ, free = h.occupied_thresh, h.free_thresh  # ros_header has checked free < occupied
        percent = np.where(p > occ, 100.0, np.where(p < free, 0.0, np.rint(99.0 * (p - free) / (occ - free))))
    return SpeedZones(np.ascontiguousarray(np.flipud(percent)).astype(np.int16), h.resolution, h.origin, path)


__all__ = ["SpeedZones", "load_speed_mask", "with_keepout"]
