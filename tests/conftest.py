import math

import numpy as np
import pytest


def random_poses(rng: np.random.Generator, n: int, extent: float = 5.0) -> np.ndarray:
    """(n, 3) poses uniform in a square of half-side ``extent`` with headings in [-pi, pi)."""
    return np.column_stack([rng.uniform(-extent, extent, (n, 2)), rng.uniform(-math.pi, math.pi, n)])


def pose_error(a, b) -> float:
    """max(|dx|, |dy|, |wrapped dtheta|)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    dth = (a[..., 2] - b[..., 2] + math.pi) % (2 * math.pi) - math.pi
    return float(max(np.abs(a[..., :2] - b[..., :2]).max(), np.abs(dth).max()))


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)


def ompl_distances(space, q0, q1) -> np.ndarray:
    """OMPL's own space.distance for each pair of (N, 3) poses, called one at a time."""
    a, b = space.allocState(), space.allocState()
    out = np.empty(len(q0))
    for i, (p, q) in enumerate(zip(q0, q1)):
        a.setX(p[0]); a.setY(p[1]); a.setYaw(p[2])
        b.setX(q[0]); b.setY(q[1]); b.setYaw(q[2])
        out[i] = space.distance(a, b)
    return out
