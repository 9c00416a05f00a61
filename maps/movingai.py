"""Moving AI Lab grid benchmarks: `.map` grids and `.scen` start/goal lists."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wheelplan.maps.errors import MapFormatError
from wheelplan.maps.files import read_text
from wheelplan.maps.map import MAX_CELLS, Map, check_cells, check_resolution

PASSABLE = frozenset(".G")
BLOCKED = frozenset("@OTSW")


def load_movingai(path: str, cell_size: float = 1.0, max_cells: int = MAX_CELLS) -> Map:
    """A `.map` file: '.' and 'G' passable; '@', 'O', 'T', 'S', 'W' blocked; cell_size in m; origin (0, 0)."""
    cell_size = check_resolution(cell_size, "cell_size", path)
    lines = read_text(path).splitlines()
    head: dict[str, str] = {}
    i = 0
    while i < len(lines) and lines[i].strip() != "map":
        parts = lines[i].split()
        if len(parts) == 2:
            head[parts[0]] = parts[1]
        elif parts:
            raise MapFormatError(f"{path}:{i + 1}: expected 'key value' or 'map', got {lines[i]!r}")
        i += 1
    if i == len(lines):
        raise MapFormatError(f"{path}: no 'map' line")
    try:
        h, w = int(head["height"]), int(head["width"])
    except KeyError as e:
        raise MapFormatError(f"{path}: no '{e.args[0]}' in the header") from None
    except ValueError:
        raise MapFormatError(f"{path}: height and width must be whole numbers") from None
    check_cells(h, w, path, max_cells)
    rows = [r.rstrip("\r") for r in lines[i + 1:]]
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) != h:
        raise MapFormatError(f"{path}: the header says height {h} but there are {len(rows)} rows")
    grid = np.empty((h, w), dtype=np.bool_)
    for k, r in enumerate(rows):
        if len(r) != w:
            raise MapFormatError(f"{path}:{i + 2 + k}: the header says width {w} but the row has {len(r)} cells")
        bad = set(r) - PASSABLE - BLOCKED
        if bad:
            raise MapFormatError(f"{path}:{i + 2 + k}: unknown cell character(s) {''.join(sorted(bad))!r}")
        grid[k] = [c not in PASSABLE for c in r]
    return Map.from_grid(np.flipud(grid), float(cell_size), (0.0, 0.0), None, path)


@dataclass(frozen=True)
class Scenario:
    """One `.scen` query.  Cells are (x = column, y = row from the top) as in the file; ``optimal`` in cells."""

    bucket: int
    map: str
    width: int
    height: int
    start_cell: tuple[int, int]
    goal_cell: tuple[int, int]
    optimal: float

    def poses(self, cell_size: float = 1.0) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """World start and goal poses at the cell centres (m), in the frame of :func:`load_movingai`.

        The format has no headings: both poses face from the start towards the
        goal (heading 0 when they share a cell).
        """
        sx, sy = (self.start_cell[0] + 0.5) * cell_size, (self.height - 1 - self.start_cell[1] + 0.5) * cell_size
        gx, gy = (self.goal_cell[0] + 0.5) * cell_size, (self.height - 1 - self.goal_cell[1] + 0.5) * cell_size
        th = math.atan2(gy - sy, gx - sx) if (gx, gy) != (sx, sy) else 0.0
        return (sx, sy, th), (gx, gy, th)


def load_scen(path: str) -> list[Scenario]:
    """All queries of a `.scen` file (version 1)."""
    lines = read_text(path).splitlines()
    if not lines or not lines[0].startswith("version"):
        raise MapFormatError(f"{path}:1: expected 'version 1'")
    out = []
    for k, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        f = line.split("\t")
        if len(f) != 9:
            raise MapFormatError(f"{path}:{k}: expected 9 tab-separated fields, got {len(f)}")
        try:
            b, w, h, sx, sy, gx, gy = (int(v) for v in (f[0], *f[2:8]))
            opt = float(f[8])
        except ValueError:
            raise MapFormatError(f"{path}:{k}: fields 1 and 3-8 must be whole numbers, 9 a number") from None
        for name, (cx, cy) in (("start", (sx, sy)), ("goal", (gx, gy))):
            if not (0 <= cx < w and 0 <= cy < h):
                raise MapFormatError(f"{path}:{k}: {name} cell ({cx}, {cy}) is outside the {w} x {h} map")
        out.append(Scenario(b, f[1], w, h, (sx, sy), (gx, gy), opt))
    return out
