"""Pictures of maps (and, later, plans) with matplotlib, axes in metres."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import PathPatch  # noqa: E402
from matplotlib.path import Path as MplPath  # noqa: E402

from wheelplan.maps import Map  # noqa: E402
from wheelplan.api.documents import anytime_summary  # noqa: E402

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
            # names are the user's: plain text (mathtext would parse '$...$', slowly, and fail on a bad one)
            ax.set_title(title if len(title) <= 120 else title[:117] + "...", fontsize=9, parse_math=False)
        fig.tight_layout()
        fig.savefig(out, dpi=150)
    finally:
        plt.close(fig)


#: the colour of turning in place (start and goal are green and purple)
SPIN = "tab:orange"


def cusp_poses(path) -> list[tuple]:
    """The poses where the path changes gear: between consecutive translating segments of opposite directions."""
    out, last = [], None
    for seg in path.segments:
        if seg.length > 0:
            if last is not None and last.direction != seg.direction:
                out.append(seg.start)
            last = seg
    return out


def _arrow(ax, pose, color, label):
    import math

    x, y, th = pose
    ax.annotate("", xy=(x + 0.8 * math.cos(th), y + 0.8 * math.sin(th)), xytext=(x, y),
                arrowprops=dict(arrowstyle="-|>", color=color, lw=2))
    ax.plot([x], [y], "o", color=color, markersize=5, label=label)


def save_plan_picture(problem, result, out: str, step: float = 0.02) -> None:
    """The map, the path coloured by gear (forward blue, reverse red, turning in place orange), cusps marked,
    footprint outlines along it, start and goal arrows (and the end of a path that stops short), a legend beside
    the map, and the numbers in a caption; to ``out`` (.png or .svg)."""
    ext = os.path.splitext(out)[1].lower()
    if ext not in FORMATS:
        raise ValueError(f"the picture must be .png or .svg, got {out!r}")
    m = problem.map
    xmin, ymin, xmax, ymax = m.bounds
    aspect = (ymax - ymin) / (xmax - xmin)
    fig, ax = plt.subplots(figsize=(10.5, max(3.5, min(12.0, 9 * aspect + 1.2))))  # the legend beside the map
    try:
        draw_map(ax, m)
        fp = problem.robot.footprint
        path = result.path
        if path is not None and path.segments:
            total = 0.0
            next_outline = 0.0
            spacing = max(0.5, 2.0 * fp.circumscribed_radius)
            for seg in path.segments:
                from wheelplan.steering.twist import twist_poses

                n = max(2, int(np.ceil(max(seg.length, abs(seg.angle) * fp.circumscribed_radius) / step)) + 1)
                q = twist_poses(*seg.start, *seg.twist, np.linspace(0, seg.duration, n))
                color = SPIN if seg.length == 0 else ("tab:blue" if seg.direction > 0 else "tab:red")
                ax.plot(q[:, 0], q[:, 1], color=color, linewidth=1.6)
                # footprint outlines every `spacing` metres of travel (and at each turn in place)
                s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(q[:, :2], axis=0).T))]) + total
                for i in np.flatnonzero(s >= next_outline):
                    if s[i] >= next_outline:
                        x, y = fp.at(q[i]).exterior.xy
                        ax.plot(x, y, color=color, linewidth=0.5, alpha=0.6)
                        next_outline = s[i] + spacing
                if seg.length == 0:  # a turn in place: its outline, and a spot to see it by
                    x, y = fp.at(q[-1]).exterior.xy
                    ax.plot(x, y, color=color, linewidth=0.5, alpha=0.6)
                    ax.plot([q[-1][0]], [q[-1][1]], "o", color=SPIN, markersize=4)
                total = s[-1]
        for pose, color, label in ((problem.start, "tab:green", "start"), (problem.goal, "tab:purple", "goal")):
            x, y = fp.at(pose).exterior.xy
            ax.plot(x, y, color=color, linewidth=1.2)
            _arrow(ax, pose, color, label)
        ax.plot([], [], color="tab:blue", label="forward")
        ax.plot([], [], color="tab:red", label="reverse")
        if path is not None and path.segments:
            if any(seg.length == 0 for seg in path.segments):
                ax.plot([], [], color=SPIN, label="turn in place")
            cusps = cusp_poses(path)
            if cusps:
                ax.plot([c[0] for c in cusps], [c[1] for c in cusps], "X", color="black", markersize=7,
                        label=f"cusp{'s' if len(cusps) > 1 else ''} (gear change)")
            if str(result.status) == "approximate":
                ax.plot([path.end[0]], [path.end[1]], "s", color="black", markersize=6, label="end (short of the goal)")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, framealpha=0.8, borderaxespad=0.0)
        if path is not None:
            st = result.stats
            wall = f", {st.wall_time * 1000:.0f} ms in all" if st.wall_time > st.planning_time else ""
            caption = (f"{result.status} | {problem.robot.model}, {result.planner or problem.planner} | cost {path.cost:.2f}, "
                       f"length {path.length:.2f} m, {path.duration:.2f} s, {path.cusps} cusp"
                       f"{'' if path.cusps == 1 else 's'}\nplanned in {st.planning_time * 1000:.0f} ms{wall}"
                       f"{anytime_summary(st, ' | ')}")
        else:
            caption = f"{result.status}: {result.reason}"
        ax.set_title(caption, fontsize=8, parse_math=False)
        fig.tight_layout()
        fig.savefig(out, dpi=150)
    finally:
        plt.close(fig)



def save_simulation_picture(sim, footprint, out: str, m: Map | None = None) -> None:
    """A simulation (execution.Simulation): above, the desired path, the true motion with footprint outlines
    and the odometry estimate (on the map when given); below, the tracking error and the odometry drift over
    time; to ``out`` (.png or .svg)."""
    ext = os.path.splitext(out)[1].lower()
    if ext not in FORMATS:
        raise ValueError(f"the picture must be .png or .svg, got {out!r}")
    fig, (ax, ex) = plt.subplots(2, 1, figsize=(9, 10), gridspec_kw={"height_ratios": [2.2, 1]})
    try:
        if m is not None:
            draw_map(ax, m)
        else:
            ax.set_aspect("equal")
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            ax.grid(True, linewidth=0.3)
        ax.plot(sim.desired[:, 0], sim.desired[:, 1], "--", color="black", linewidth=1.0, label="planned")
        ax.plot(sim.true[:, 0], sim.true[:, 1], color="tab:blue", linewidth=1.4, label="true motion")
        ax.plot(sim.estimate[:, 0], sim.estimate[:, 1], ":", color="tab:orange", linewidth=1.4, label="odometry")
        travelled = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(sim.true[:, :2], axis=0).T))])
        spacing, nxt = max(0.5, 2.0 * footprint.circumscribed_radius), 0.0
        for i in range(len(travelled)):
            if travelled[i] >= nxt or i == len(travelled) - 1:
                x, y = footprint.at(sim.true[i]).exterior.xy
                ax.plot(x, y, color="tab:blue", linewidth=0.4, alpha=0.5)
                nxt = travelled[i] + spacing
        if sim.first_contact is not None:
            x, y = footprint.at(sim.first_contact[1]).exterior.xy
            ax.plot(x, y, color="tab:red", linewidth=1.2, label=f"first contact, t = {sim.first_contact[0]:.2f} s")
        if m is None:
            pts = np.vstack([sim.desired[:, :2], sim.true[:, :2]])
            pad = footprint.circumscribed_radius + 0.2
            ax.set_xlim(pts[:, 0].min() - pad, pts[:, 0].max() + pad)
            ax.set_ylim(pts[:, 1].min() - pad, pts[:, 1].max() + pad)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0.0)
        e, d = sim.tracking_error(), sim.odometry_drift()
        free = {None: "", True: " | true motion collision-free", False: " | true motion COLLIDES"}[sim.collision_free]
        ax.set_title(f"{sim.controller}: position error {e['position']['max']:.3f} m max, {e['position']['final']:.3f}"
                     f" m final; odometry drift {d['final']:.3f} m final{free}", fontsize=8, parse_math=False)
        errors = sim.errors()
        ex.plot(sim.t, errors["position"], color="tab:blue", label="position error (m)")
        ex.plot(sim.t, errors["drift"], color="tab:orange", label="odometry drift (m)")
        hx = ex.twinx()
        hx.plot(sim.t, errors["heading"], color="tab:red", linewidth=0.8, label="heading error (rad)")
        hx.set_ylabel("heading error (rad)")
        ex.set_xlabel("t (s)")
        ex.set_ylabel("m")
        ex.grid(True, linewidth=0.3)
        lines = ex.get_legend_handles_labels()
        more = hx.get_legend_handles_labels()
        ex.legend(lines[0] + more[0], lines[1] + more[1], fontsize=7, loc="upper right")
        fig.tight_layout()
        fig.savefig(out, dpi=130)
    finally:
        plt.close(fig)


#: the longest side of a map's cell image (larger grids are shown at a coarser cell, an obstacle kept visible)
CELLS_MAX_SIDE = 4096


def cells_png(m: Map) -> bytes:
    """The map as a PNG covering exactly its bounds, north up: occupied cells dark, unknown grey, free white, one
    pixel a cell (a block of cells on grids over CELLS_MAX_SIDE, occupied if any cell is; polygon maps
    rasterised to at most that many pixels a side)."""
    import io
    import math

    from PIL import Image

    if not m.is_grid:
        from wheelplan.maps.convert import rasterize

        xmin, ymin, xmax, ymax = m.bounds
        m = rasterize(m, max(xmax - xmin, ymax - ymin) / min(CELLS_MAX_SIDE, 2048))
    occ = m.occupied
    unk = m.unknown if m.unknown is not None else np.zeros_like(occ)
    k = max(1, math.ceil(max(occ.shape) / CELLS_MAX_SIDE))
    if k > 1:  # max-pool k x k blocks
        h, w = (occ.shape[0] + k - 1) // k * k, (occ.shape[1] + k - 1) // k * k
        pad = lambda a: np.pad(a, ((0, h - a.shape[0]), (0, w - a.shape[1])))  # noqa: E731
        occ = pad(occ).reshape(h // k, k, w // k, k).any(axis=(1, 3))
        unk = pad(unk).reshape(h // k, k, w // k, k).any(axis=(1, 3))
    img = np.where(occ, np.where(unk, 150, 40), 255).astype(np.uint8)[::-1]  # row 0 is the lowest y
    out = io.BytesIO()
    Image.fromarray(img, mode="L").save(out, format="PNG", optimize=False)
    return out.getvalue()
