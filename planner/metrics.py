"""Path-quality figures (those of Bench-MR), exact from the segments where the definition allows.

- length (m), duration (s), cusps: sums and gear changes over the segments.
- max_curvature (1/m): the largest |omega / v| of any translating segment (1/r
  on an arc, 0 on a straight, |omega| / |v| for an omni twist); inf when the
  path turns in place (a spin has no radius).
- normalized_curvature (rad): Bench-MR's sum of curvature x length, the total
  turning of the reference point's track: the integral of |kappa| ds.
- aol (rad/m): angle over length, the total heading change (spins included)
  divided by the length.
- smoothness (1/m^2): OMPL's PathGeometric::smoothness, which Bench-MR reports:
  over consecutive sample triples, (2 (pi - angle) / (a + b))^2 summed, on the
  path sampled every SMOOTHNESS_STEP m; it depends on that step by definition.
- min_clearance, mean_clearance (m): the footprint's distance to the nearest
  obstacle or the map's edge at poses every CLEARANCE_STEP m (and rad) along
  the path, by CollisionWorld.clearance.
"""

from __future__ import annotations

import math

import numpy as np

from wheelplan.steering import Path

SMOOTHNESS_STEP = 0.1
CLEARANCE_STEP = 0.05


def curvature_figures(path: Path) -> dict:
    """length, duration, cusps, max_curvature, normalized_curvature, aol: exact, from the segments."""
    kmax, turning, heading = 0.0, 0.0, 0.0
    for s in path.segments:
        v = math.hypot(s.twist[0], s.twist[1])
        w = abs(s.twist[2])
        heading += abs(s.angle)
        if s.length > 0:
            k = w / v if v > 0 else math.inf
            kmax = max(kmax, k)
            turning += k * s.length
        elif w > 0:
            kmax = math.inf  # turning in place
    length = path.length
    return {"length": length, "duration": path.duration, "cusps": path.cusps, "max_curvature": kmax,
            "normalized_curvature": turning, "aol": heading / length if length > 0 else (math.inf if heading > 0 else 0.0)}


def smoothness(points: np.ndarray) -> float:
    """OMPL's PathGeometric::smoothness of a polyline (N, 2), over all its triples at once."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(p) < 3:
        return 0.0
    a = np.hypot(*(p[1:-1] - p[:-2]).T)
    b = np.hypot(*(p[2:] - p[1:-1]).T)
    c = np.hypot(*(p[2:] - p[:-2]).T)
    ok = (a > 1e-12) & (b > 1e-12)
    a, b, c = a[ok], b[ok], c[ok]
    cos = (a * a + b * b - c * c) / (2 * a * b)
    keep = (cos >= -1.0) & (cos <= 1.0)
    k = 2.0 * (math.pi - np.arccos(cos[keep])) / (a[keep] + b[keep])
    return float(np.sum(k * k))


def clearance_profile(path: Path, world) -> np.ndarray:
    """(N, 2): distance along the path (m, of the reference point) and the footprint's clearance (m) at poses
    every CLEARANCE_STEP m (and rad) along it."""
    poses = path.sample(CLEARANCE_STEP)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(poses[:, :2], axis=0).T))])
    return np.column_stack([s, world.clearances(poses)])


def path_metrics(path: Path, world=None, profile: np.ndarray | None = None) -> dict:
    """Every figure of this module for ``path``; clearances only with a CollisionWorld (from ``profile``, the
    path's clearance_profile, when it is given)."""
    out = curvature_figures(path)
    moving = [p for p in path.sample(SMOOTHNESS_STEP)]
    pts = np.array(moving)[:, :2]
    # drop repeated positions (spins), which have no turning angle in OMPL's definition
    keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-12]) if len(pts) else np.zeros(0, bool)
    out["smoothness"] = smoothness(pts[keep])
    if world is not None or profile is not None:
        c = (clearance_profile(path, world) if profile is None else profile)[:, 1]
        out["min_clearance"], out["mean_clearance"] = float(c.min()), float(c.mean())
    return out
