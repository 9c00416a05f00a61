"""A plain image as an occupancy grid: darker than a threshold is occupied."""

from __future__ import annotations

import numpy as np

from wheelplan.maps.errors import MapFormatError
from wheelplan.maps.map import MAX_CELLS, Map, check_resolution
from wheelplan.maps.ros import read_image


def load_image(path: str, resolution: float = 0.05, threshold: float = 0.5, origin=(0.0, 0.0),
               max_cells: int = MAX_CELLS) -> Map:
    """A PNG/PGM/JPEG: a pixel is occupied when grey / 255 < threshold; resolution in m per pixel."""
    resolution = check_resolution(resolution, "resolution", path)
    if isinstance(threshold, bool) or not isinstance(threshold, (int, float)) or not (0.0 < threshold <= 1.0):
        raise MapFormatError(f"{path}: threshold must be in (0, 1], got {repr(threshold)[:40]}")
    grey = read_image(path, max_cells)
    return Map.from_grid(np.flipud(grey.astype(np.float64) / 255.0 < threshold), float(resolution), origin, None, path)
