"""Keepout zones: places a robot must not enter, given as a mask map the way nav2's keepout filter reads one.

A keepout mask is an occupancy grid (a map_server YAML and its image, or any
grid format ``maps.load`` reads): its occupied cells are keepout, its free
cells allowed. ``with_keepout`` makes every place the mask keeps out an
obstacle of the map, so that every planner and the exact certification keep
the robot's whole footprint out of it, as they keep it off a wall (nav2 once
checked only the robot's centre against a zone, navigation2 #3102). The mask
may have its own resolution and origin: a map cell becomes an obstacle when
any keepout cell overlaps it with positive area, which never lets a zone
shrink.
"""

from __future__ import annotations

import math

import numpy as np
import shapely

from wheelplan.maps.convert import rectangles
from wheelplan.maps.errors import MapFormatError
from wheelplan.maps.map import Map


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


def keepout_area(m: Map, mask: Map) -> float:
    """The area (m^2) of the mask's keepout cells inside the map's bounds."""
    boxes = rectangles(mask)
    if not len(boxes):
        return 0.0
    return float(shapely.union_all(shapely.box(*boxes.T)).intersection(shapely.box(*m.bounds)).area)


__all__ = ["keepout_area", "with_keepout"]
