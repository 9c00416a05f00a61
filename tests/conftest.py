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
