"""Pictures of maps (and, later, plans) with matplotlib, axes in metres."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import PathPatch  # noqa: E402
from matplotlib.path import Path as MplPath  # noqa: E402

from maps import Map  # noqa: E402

FORMATS = (".png", ".svg")


def draw_map(ax, m: Map) -> None:
    """Occupied cells dark, unknown grey, free white; polygons filled dark; the bounds outlined."""
    xmin, ymin, xmax, ymax = m.bounds
    if m.is_grid:
        img = np.where(m.occupied, 0.15, 1.0)
        if m.unknown is not None:
            img = np.where(m.unknown & m.occupied, 0.6, img)
        ax.imshow(img, cmap="gray", vmin=0, vmax=1, origin="lower", interpolation="nearest",
                  extent=(m.origin[0], m.origin[0] + m.occupied.shape[1] * m.resolution,
                          m.origin[1], m.origin[1] + m.occupied.shape[0] * m.resolution))
    for p in m.polygons:
        rings = [np.asarray(p.exterior.coords)] + [np.asarray(i.coords) for i in p.interiors]
        verts = np.concatenate(rings)
        codes = np.concatenate([[MplPath.MOVETO] + [MplPath.LINETO] * (len(r) - 2) + [MplPath.CLOSEPOLY] for r in rings])
        ax.add_patch(PathPatch(MplPath(verts, codes), facecolor="0.25", edgecolor="black", linewidth=0.5))
    ax.plot([xmin, xmax, xmax, xmin, xmin], [ymin, ymin, ymax, ymax, ymin], color="black", linewidth=0.8)
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def save_map_picture(m: Map, out: str, title: str | None = None) -> None:
    """Draw the map to ``out`` (.png or .svg)."""
    ext = os.path.splitext(out)[1].lower()
    if ext not in FORMATS:
        raise ValueError(f"the picture must be .png or .svg, got {out!r}")
    xmin, ymin, xmax, ymax = m.bounds
    aspect = (ymax - ymin) / (xmax - xmin)
    fig, ax = plt.subplots(figsize=(8, max(3.0, min(12.0, 8 * aspect + 1))))
    try:
        draw_map(ax, m)
        if title:
            ax.set_title(title, fontsize=9)
        fig.tight_layout()
        fig.savefig(out, dpi=150)
    finally:
        plt.close(fig)
