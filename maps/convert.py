"""Grids to polygons and back."""

from __future__ import annotations

import math

import numpy as np
import shapely

from wheelplan.maps.errors import MapFormatError
from wheelplan.maps.map import MAX_CELLS, Map, check_cells


def rectangles(m: Map) -> np.ndarray:
    """(K, 4) rectangles (xmin, ymin, xmax, ymax) in metres covering exactly the occupied cells.

    Runs of occupied cells in a row are merged, then runs with the same columns
    in consecutive rows, so a solid block is one rectangle, not one per cell.
    """
    if not m.is_grid:
        raise MapFormatError(f"{m.source or 'map'}: rectangles() needs a grid map")
    occ = m.occupied
    h, w = occ.shape
    pad = np.zeros((h, w + 2), dtype=np.int8)
    pad[:, 1:-1] = occ
    d = np.diff(pad, axis=1)
    open_runs: dict[tuple[int, int], int] = {}  # (c0, c1) -> first row
    out = []
    for r in range(h + 1):
        if r < h:
            starts, ends = np.flatnonzero(d[r] == 1), np.flatnonzero(d[r] == -1)
            runs = set(zip(starts.tolist(), ends.tolist()))
        else:
            runs = set()
        for key in list(open_runs):
            if key not in runs:
                out.append((key[0], open_runs.pop(key), key[1], r))
        for key in runs:
            open_runs.setdefault(key, r)
    if not out:
        return np.zeros((0, 4))
    a = np.array(out, dtype=np.float64)  # c0, r0, c1, r1 in cells
    x0, y0 = m.origin
    res = m.resolution
    return np.column_stack([x0 + a[:, 0] * res, y0 + a[:, 1] * res, x0 + a[:, 2] * res, y0 + a[:, 3] * res])


def grid_to_polygons(m: Map) -> Map:
    """The same world with the occupied cells as (merged) rectangle polygons."""
    boxes = shapely.box(*rectangles(m).T) if m.occupied.any() else []
    return Map(m.bounds, polygons=tuple(boxes), source=m.source)


def rasterize(m: Map, resolution: float, max_cells: int = MAX_CELLS) -> Map:
    """A grid over the map's bounds: a cell is occupied when an obstacle polygon overlaps it with positive area."""
    if m.is_grid:
        raise MapFormatError(f"{m.source or 'map'}: rasterize() takes a polygon map")
    if not (math.isfinite(resolution) and resolution > 0):
        raise MapFormatError(f"resolution must be > 0, got {resolution!r}")
    xmin, ymin, xmax, ymax = m.bounds
    w, h = math.ceil((xmax - xmin) / resolution - 1e-9), math.ceil((ymax - ymin) / resolution - 1e-9)
    check_cells(h, w, m.source or "map", max_cells)
    occ = np.zeros((h, w), dtype=bool)
    if m.polygons:
        rows, cols = np.divmod(np.arange(h * w), w)
        cells = shapely.box(xmin + cols * resolution, ymin + rows * resolution,
                            xmin + (cols + 1) * resolution, ymin + (rows + 1) * resolution)
        tree = shapely.STRtree(cells)
        for p in m.polygons:
            hit = tree.query(p, predicate="intersects")
            if len(hit):
                touching = shapely.touches(cells[hit], p)
                occ.flat[hit[~touching]] = True
    return Map.from_grid(occ, resolution, (xmin, ymin), None, m.source)
