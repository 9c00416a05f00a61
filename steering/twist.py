"""Exact integration of a constant body twist: every segment of every model is one.

A body twist is ``(v_x, v_y, omega)``: m/s along and across the chassis and rad/s
about the vertical axis, constant in the body frame.  An arc of a car is
``(v, 0, v / r)``, a straight ``(v, 0, 0)``, a spin in place ``(0, 0, omega)``; an
omnidirectional robot may use any twist.  The displacement after time ``t`` is
the exponential of the twist, (13.35) and (13.36) of the book, written with
sin(z)/z forms so it stays exact as omega goes to zero.
"""

from __future__ import annotations

import math

import numba
import numpy as np

PI = math.pi
TWO_PI = 2.0 * math.pi


@numba.njit(cache=True, inline="always")
def _sinc(z: float) -> float:
    if abs(z) < 1e-4:
        z2 = z * z
        return 1.0 - z2 / 6.0 + z2 * z2 / 120.0
    return math.sin(z) / z


@numba.njit(cache=True)
def twist_pose(x: float, y: float, th: float, vx: float, vy: float, w: float, t: float):
    """The world pose (x, y, theta) reached from (x, y, th) after time ``t`` under the body twist."""
    a = w * t
    s = t * _sinc(a)  # sin(a) / w
    h = 0.5 * a
    c = t * math.sin(h) * _sinc(h)  # (1 - cos(a)) / w
    dxb = vx * s - vy * c
    dyb = vy * s + vx * c
    ct, st = math.cos(th), math.sin(th)
    nt = (th + a + PI) % TWO_PI - PI
    return x + ct * dxb - st * dyb, y + st * dxb + ct * dyb, nt


@numba.njit(cache=True)
def twist_poses(x: float, y: float, th: float, vx: float, vy: float, w: float, ts: np.ndarray) -> np.ndarray:
    """(len(ts), 3) poses of :func:`twist_pose` at the times ``ts``."""
    out = np.empty((ts.shape[0], 3))
    for i in range(ts.shape[0]):
        px, py, pt = twist_pose(x, y, th, vx, vy, w, ts[i])
        out[i, 0] = px
        out[i, 1] = py
        out[i, 2] = pt
    return out


@numba.njit(cache=True)
def segment_poses(starts: np.ndarray, twists: np.ndarray, counts: np.ndarray, durations: np.ndarray) -> np.ndarray:
    """(sum(counts), 3): per segment k (start pose starts[k], body twist twists[k] for durations[k] s), the
    poses at counts[k] evenly spaced times after its start, its end last (exactly at its duration)."""
    out = np.empty((int(counts.sum()), 3))
    i = 0
    for k in range(starts.shape[0]):
        n = counts[k]
        dt = durations[k] / n
        for j in range(1, n + 1):
            t = durations[k] if j == n else j * dt
            px, py, pt = twist_pose(starts[k, 0], starts[k, 1], starts[k, 2], twists[k, 0], twists[k, 1],
                                    twists[k, 2], t)
            out[i, 0] = px
            out[i, 1] = py
            out[i, 2] = pt
            i += 1
    return out


@numba.njit(cache=True)
def relative_pose(x0: float, y0: float, t0: float, x1: float, y1: float, t1: float):
    """Pose 1 expressed in the frame of pose 0: (dx, dy, dtheta), dtheta wrapped to [-pi, pi)."""
    dx, dy = x1 - x0, y1 - y0
    c, s = math.cos(t0), math.sin(t0)
    return c * dx + s * dy, -s * dx + c * dy, (t1 - t0 + PI) % TWO_PI - PI


@numba.njit(cache=True)
def twist_between(dx: float, dy: float, dth: float):
    """The unit-time body twist (v_x, v_y, omega) whose exponential is the relative pose (dx, dy, dth).

    ``dth`` must be in [-pi, pi); this is the SE(2) logarithm.
    """
    h = 0.5 * dth
    a = _sinc(dth)  # sin(w) / w for unit time
    b = math.sin(h) * _sinc(h)  # (1 - cos(w)) / w
    den = a * a + b * b
    return (a * dx + b * dy) / den, (-b * dx + a * dy) / den, dth
