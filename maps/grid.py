"""The Map type: an occupancy grid in the world frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from maps.errors import MapFormatError

#: default largest grid a loader accepts (cells)
MAX_CELLS = 50_000_000


@dataclass(frozen=True, eq=False)
class Map:
    """An occupancy grid: cell (i, j) covers x in origin_x + [j, j+1) * resolution and y likewise with row i.

    occupied: (H, W) bool, row 0 = lowest y (the image's bottom row); unknown
    cells count as occupied or free as the loader's ``unknown=`` option said,
    and ``unknown`` keeps where they were.  resolution in m per cell; origin
    (x, y) in m of the lower-left corner of cell (0, 0).
    """

    occupied: np.ndarray
    resolution: float
    origin: tuple[float, float]
    unknown: np.ndarray | None = None
    source: str = ""

    def __post_init__(self):
        if self.occupied.ndim != 2 or self.occupied.dtype != np.bool_:
            raise MapFormatError(f"{self.source or 'map'}: occupied must be a 2-D bool array")
        if not (self.resolution > 0):
            raise MapFormatError(f"{self.source or 'map'}: resolution must be > 0, got {self.resolution!r}")

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) in metres."""
        h, w = self.occupied.shape
        x0, y0 = self.origin
        return (x0, y0, x0 + w * self.resolution, y0 + h * self.resolution)

    def cell_of(self, xy) -> np.ndarray:
        """(N, 2) integer (row, col) of the cells holding the points (N, 2) in metres (may be out of range)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        col = np.floor((xy[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        row = np.floor((xy[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        return np.column_stack([row, col])

    def cell_centre(self, row, col) -> np.ndarray:
        """(..., 2) world (x, y) of cell centres."""
        row, col = np.asarray(row, dtype=np.float64), np.asarray(col, dtype=np.float64)
        return np.stack([self.origin[0] + (col + 0.5) * self.resolution,
                         self.origin[1] + (row + 0.5) * self.resolution], axis=-1)


def check_cells(h: int, w: int, source: str, max_cells: int) -> None:
    if h <= 0 or w <= 0:
        raise MapFormatError(f"{source}: the map is empty ({w} x {h} cells)")
    if h * w > max_cells:
        raise MapFormatError(f"{source}: {w} x {h} = {w * h} cells is over the limit of {max_cells} (max_cells=)")
