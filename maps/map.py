"""The Map type: the obstacles of a planar world, as an occupancy grid or as polygons."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from wheelplan.maps.errors import MapFormatError, MapTooLarge

#: default largest grid a loader accepts (cells)
MAX_CELLS = 50_000_000
#: the cell sizes a grid may have (m): finer or coarser is a unit mistake, and far out of this range the planners'
#: arithmetic loses its meaning (1e300 m cells overflow a primitive's cell offsets)
RESOLUTION_RANGE = (1e-3, 100.0)
#: the largest |coordinate| of a map's origin (m)
MAX_ORIGIN = 1e7


def check_resolution(value, name: str, source: str) -> float:
    """``value`` as a cell size in metres, or MapFormatError naming ``name`` and the range it must be in."""
    lo, hi = RESOLUTION_RANGE
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) or not lo <= value <= hi:
        raise MapFormatError(f"{source}: {name} must be a number of metres from {lo:g} to {hi:g}, got "
                             f"{repr(value)[:40]}")
    return float(value)


def check_origin(x0: float, y0: float, source: str) -> tuple[float, float]:
    """(x0, y0) as a grid's origin in metres, or MapFormatError: finite and within MAX_ORIGIN of (0, 0)."""
    x0, y0 = float(x0), float(y0)
    if not (abs(x0) <= MAX_ORIGIN and abs(y0) <= MAX_ORIGIN):
        raise MapFormatError(f"{source}: the origin must be within {MAX_ORIGIN:g} m of (0, 0), got ({x0:g}, {y0:g})")
    return x0, y0


@dataclass(frozen=True, eq=False)
class Map:
    """A planar world in metres: an occupancy grid, obstacle polygons, or both.

    Grid maps: ``occupied`` (H, W) bool with row 0 the lowest y; cell (i, j)
    covers x in origin_x + [j, j + 1) * resolution and y likewise with row i.
    Unknown cells count as occupied or free as the loader's ``unknown=``
    option said; ``unknown`` keeps where they were.
    Polygon maps: ``polygons``, shapely Polygons in metres.
    ``bounds`` (xmin, ymin, xmax, ymax): the world; outside is not free.
    """

    bounds: tuple[float, float, float, float]
    occupied: np.ndarray | None = None
    resolution: float | None = None
    origin: tuple[float, float] | None = None
    unknown: np.ndarray | None = None
    polygons: tuple = field(default_factory=tuple)
    source: str = ""

    def __post_init__(self):
        name = self.source or "map"
        xmin, ymin, xmax, ymax = self.bounds
        if not (np.isfinite(self.bounds).all() and xmax > xmin and ymax > ymin):
            raise MapFormatError(f"{name}: bounds must be finite with xmax > xmin and ymax > ymin, got {self.bounds}")
        if self.occupied is not None:
            if self.occupied.ndim != 2 or self.occupied.dtype != np.bool_:
                raise MapFormatError(f"{name}: occupied must be a 2-D bool array")
            if self.resolution is None or not self.resolution > 0 or self.origin is None:
                raise MapFormatError(f"{name}: a grid needs a resolution > 0 and an origin")

    @classmethod
    def from_grid(cls, occupied: np.ndarray, resolution: float, origin=(0.0, 0.0), unknown=None, source="") -> "Map":
        """A grid map whose bounds are the grid's extent."""
        h, w = occupied.shape
        resolution = check_resolution(resolution, "resolution", source or "map")
        x0, y0 = check_origin(origin[0], origin[1], source or "map")
        return cls((x0, y0, x0 + w * resolution, y0 + h * resolution), np.ascontiguousarray(occupied),
                   float(resolution), (x0, y0), unknown, (), source)

    @property
    def is_grid(self) -> bool:
        return self.occupied is not None

    @property
    def shape(self) -> tuple[int, int] | None:
        """(H, W) of the grid, or None for a polygon map."""
        return None if self.occupied is None else self.occupied.shape

    def cell_of(self, xy) -> np.ndarray:
        """(N, 2) integer (row, col) of the grid cells holding the points (N, 2) in metres (may be out of range)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        col = np.floor((xy[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        row = np.floor((xy[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        return np.column_stack([row, col])

    def occupancy(self) -> float:
        """Fraction of the world covered by obstacles (grid cells, or polygon area over the bounds)."""
        if self.occupied is not None:
            return float(self.occupied.mean())
        import shapely

        xmin, ymin, xmax, ymax = self.bounds
        area = shapely.union_all(list(self.polygons)).intersection(shapely.box(*self.bounds)).area if self.polygons else 0.0
        return float(area / ((xmax - xmin) * (ymax - ymin)))


def check_cells(h: int, w: int, source: str, max_cells: int) -> None:
    """MapFormatError unless an (h, w) grid is non-empty and within ``max_cells``."""
    if h <= 0 or w <= 0:
        raise MapFormatError(f"{source}: the map is empty ({w} x {h} cells)")
    if h * w > max_cells:
        raise MapTooLarge(f"{source}: {w} x {h} = {w * h} cells is over the limit of {max_cells} (the max_cells option)")
