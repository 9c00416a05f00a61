"""Lower bounds on the cost of any motion of a model, among obstacles or not (for admissible heuristics)."""

from __future__ import annotations

import math

import numpy as np

from wheelplan.steering import DiffDrive, Omni, ReedsShepp, SteeringFunction


def omni_limits(sf: Omni) -> tuple[float, float]:
    """The fastest speed (m/s) and turn rate (rad/s) the wheels allow at all: the largest over the
    corners of the feasible-twist polyhedron (a convex function's maximum over a polytope is at a corner)."""
    corners = sf.polyhedron.vertices()
    return float(np.max(np.hypot(corners[:, 0], corners[:, 1]))), float(np.max(np.abs(corners[:, 2])))


def cost_per_metre(sf: SteeringFunction) -> float:
    """The least cost of driving one metre: 1 for the cars (min(1, reverse_penalty) with Reeds-Shepp
    penalties), 1 / v_max for the diff drive, 1 / the fastest speed for omni."""
    if isinstance(sf, Omni):
        return 1.0 / omni_limits(sf)[0]
    if isinstance(sf, DiffDrive):
        return 1.0 / sf.v_max
    if isinstance(sf, ReedsShepp):
        return min(1.0, sf.reverse_penalty)
    return 1.0


def lower_bound(sf: SteeringFunction):
    """A function (q0, q1) -> a cost no motion between the poses can beat, among obstacles or not.

    The optimal steering cost is one for the cars and the diff drive.  The
    omni robot's constant twist is not a proven optimum, so its bound is the
    time at the fastest speed and turn rate (:func:`omni_limits`).  The
    penalised Reeds-Shepp cost is at least min(1, reverse_penalty) times the
    shortest length.
    """
    if isinstance(sf, Omni):
        speed, turn = omni_limits(sf)

        def omni_bound(q0, q1):
            dth = abs((q1[2] - q0[2] + math.pi) % (2 * math.pi) - math.pi)
            return max(math.hypot(q1[0] - q0[0], q1[1] - q0[1]) / speed, dth / turn)

        return omni_bound
    if isinstance(sf, ReedsShepp) and (sf.reverse_penalty != 1.0 or sf.gear_change_penalty != 0.0):
        plain = ReedsShepp(sf.turning_radius, speed=sf.speed)
        factor = min(1.0, sf.reverse_penalty)
        return lambda q0, q1: factor * plain.distance(q0, q1)
    return sf.distance
