"""maps.load: one entry point that picks the reader from the file."""

from __future__ import annotations

import os

from maps.errors import MapFormatError
from maps.grid import MAX_CELLS, Map
from maps.movingai import load_movingai
from maps.ros import load_ros


def load(path: str, *, unknown: str = "blocked", cell_size: float = 1.0, max_cells: int = MAX_CELLS) -> Map:
    """Read a map file: ROS map_server ``.yaml`` (+ PGM/PNG) or MovingAI ``.map``.

    unknown: 'blocked' or 'free', for ROS cells between the thresholds.
    cell_size: metres per MovingAI cell.  max_cells: refuse larger grids.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext in (".yaml", ".yml"):
        return load_ros(path, unknown=unknown, max_cells=max_cells)
    if ext == ".map":
        return load_movingai(path, cell_size=cell_size, max_cells=max_cells)
    if not os.path.exists(path):
        raise MapFormatError(f"{path}: no such file")
    raise MapFormatError(f"{path}: unknown map format {ext or '(no extension)'!r}; expected .yaml or .map")
