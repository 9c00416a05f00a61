"""Robot footprints in the robot frame: x forward, y left, metres, about the reference point."""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np
import shapely
from shapely.geometry import Point, Polygon

from wheelplan.maps.errors import MapFormatError


def _positive(v, name) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise MapFormatError(f"footprint {name} must be a number, got {v!r}") from None
    if not (math.isfinite(f) and f > 0):
        raise MapFormatError(f"footprint {name} must be finite and > 0, got {v!r}")
    return f


class Footprint:
    """A circle or a simple polygon, fixed to the robot.

    ``pieces``: convex polygons (K, 2) arrays whose union is the footprint (one
    for a convex footprint), as collision checking wants them.
    """

    def __init__(self, shape: Polygon | None, radius: float | None = None):
        self.radius = radius  # set for circles
        if radius is not None:
            self.shape = Point(0.0, 0.0).buffer(radius, quad_segs=64)
            self.pieces: tuple[np.ndarray, ...] = ()
        else:
            if not shape.is_valid or shape.area <= 0 or shape.geom_type != "Polygon":
                raise MapFormatError(f"a footprint polygon must be simple with positive area ({shapely.is_valid_reason(shape)})")
            self.shape = shapely.orient_polygons(shape) if hasattr(shapely, "orient_polygons") else shapely.geometry.polygon.orient(shape)
            if self.shape.convex_hull.area - self.shape.area <= 1e-12 * self.shape.area:
                pieces = [self.shape.convex_hull]
            else:
                tri = shapely.constrained_delaunay_triangles(self.shape)
                pieces = [t for t in tri.geoms if t.area > 0]
            self.pieces = tuple(np.asarray(shapely.geometry.polygon.orient(p).exterior.coords)[:-1] for p in pieces)

    @classmethod
    def circle(cls, radius: float) -> "Footprint":
        """A disc of ``radius`` (m) centred on the reference point."""
        return cls(None, _positive(radius, "radius"))

    @classmethod
    def box(cls, length: float, width: float, rear: float | None = None) -> "Footprint":
        """A rectangle ``length`` (x) by ``width`` (y), m; ``rear``: distance from the back edge to the
        reference point (a car's rear axle); default length / 2 (the centre, as for a diff drive)."""
        length, width = _positive(length, "length"), _positive(width, "width")
        rear = length / 2 if rear is None else float(rear)
        if not (math.isfinite(rear) and 0 <= rear <= length):
            raise MapFormatError(f"footprint rear must be in [0, length], got {rear!r}")
        return cls(shapely.box(-rear, -width / 2, length - rear, width / 2))

    @classmethod
    def polygon(cls, points) -> "Footprint":
        """A simple polygon through ``points`` [(x, y), ...] in the robot frame (m), at least 3."""
        try:
            pts = np.asarray(points, dtype=np.float64)
        except (TypeError, ValueError):
            raise MapFormatError(f"footprint points must be (x, y) pairs, got {points!r}") from None
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3 or not np.isfinite(pts).all():
            raise MapFormatError(f"footprint points must be at least 3 finite (x, y) pairs, got {points!r}")
        return cls(Polygon(pts))

    @classmethod
    def from_svg(cls, path: str, scale: float = 1.0, reference=None) -> "Footprint":
        """The first shape of an SVG file (world coordinates (x, -y) * scale), with the robot's reference point
        at ``reference`` (x, y) in those coordinates; default the centre of its bounding box."""
        from wheelplan.maps.polygons import svg_polygons

        polys, _ = svg_polygons(path, scale)
        if not polys:
            raise MapFormatError(f"{path}: no shape for a footprint")
        p = max(polys, key=lambda q: q.area)
        if reference is None:
            x0, y0, x1, y1 = p.bounds
            reference = ((x0 + x1) / 2, (y0 + y1) / 2)
        return cls(shapely.affinity.translate(p, -reference[0], -reference[1]))

    @cached_property  # a footprint is not changed once made
    def circumscribed_radius(self) -> float:
        """Largest distance from the reference point to the footprint (m)."""
        if self.radius is not None:
            return self.radius
        return float(np.max(np.hypot(*np.asarray(self.shape.exterior.coords).T)))

    @cached_property
    def inscribed_radius(self) -> float:
        """Radius of the largest disc about the reference point inside the footprint (m; 0 if the point is outside)."""
        if self.radius is not None:
            return self.radius
        o = Point(0.0, 0.0)
        return float(self.shape.exterior.distance(o)) if self.shape.contains(o) else 0.0

    def at(self, pose) -> Polygon:
        """The footprint placed at the world pose (x, y, theta), as a shapely polygon."""
        x, y, th = (float(v) for v in pose)
        return shapely.affinity.translate(shapely.affinity.rotate(self.shape, th, origin=(0, 0), use_radians=True), x, y)

    def key(self) -> bytes:
        """The footprint's exact shape, as bytes for a cache key."""
        return self._key

    @cached_property
    def _key(self) -> bytes:
        return repr((self.radius, self.shape.wkb if self.radius is None else b"")).encode()

    def at_many(self, poses: np.ndarray) -> np.ndarray:
        """(N,) shapely polygons: the footprint placed at each of the (N, 3) world poses."""
        q = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        ring = np.asarray(self.shape.exterior.coords)  # closed: the last point repeats the first
        c, s = np.cos(q[:, 2])[:, None], np.sin(q[:, 2])[:, None]
        xs = q[:, :1] + c * ring[:, 0] - s * ring[:, 1]
        ys = q[:, 1:2] + s * ring[:, 0] + c * ring[:, 1]
        return shapely.polygons(np.stack([xs, ys], axis=-1))

    def __repr__(self) -> str:
        if self.radius is not None:
            return f"Footprint.circle({self.radius})"
        return f"Footprint.polygon({np.asarray(self.shape.exterior.coords)[:-1].round(4).tolist()})"
