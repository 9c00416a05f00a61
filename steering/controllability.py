"""Controllability of driftless systems q_dot = G(q) u (13.25): Lie brackets, the Lie algebra's rank (13.3.2).

A vector field is a function q -> q_dot over configurations of any dimension
(numpy arrays).  ``lie_bracket`` is (13.28), [g_i, g_j] = (dg_j/dq) g_i -
(dg_i/dq) g_j, with the Jacobians by central differences; nested brackets
differentiate the brackets below them in turn.  By Theorem 13.7 of the book: a
system whose Lie algebra has full rank at q is small-time locally accessible
(STLA) there, and small-time locally controllable (STLC) when besides its
control set positively spans R^m (pos(U) = R^m).

``model_vector_fields`` gives a steering model's fields on the chassis
configuration (x, y, theta) (our order; the book writes (phi, x, y)): a
forward and a spin field for a robot that turns in place, the two extreme arcs
(v, 0, +-v / r) for a car, and the body's three unit twists for an
omnidirectional robot.  ``controllability(model)`` applies the test: the
unicycle, the diff drive, the car with a reverse gear and the omnidirectional
robot are STLC; the forward-only (Dubins) car is STLA and not STLC, since its
control set does not span R^2 positively (Example 13.8).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import product
from typing import Callable

import numpy as np

from wheelplan.steering.base import SteeringError, SteeringFunction

VectorField = Callable[[np.ndarray], np.ndarray]

#: the central-difference step of the Jacobians, relative to max(1, |q_i|)
STEP = 1e-5


def jacobian(g: VectorField, q) -> np.ndarray:
    """(n, n) dg/dq at q by central differences."""
    q = np.asarray(q, dtype=np.float64)
    cols = []
    for i in range(len(q)):
        h = STEP * max(1.0, abs(q[i]))
        e = np.zeros_like(q)
        e[i] = h
        cols.append((np.asarray(g(q + e)) - np.asarray(g(q - e))) / (2.0 * h))
    return np.column_stack(cols)


def lie_bracket(gi: VectorField, gj: VectorField) -> VectorField:
    """The vector field [g_i, g_j] of (13.28)."""

    def bracket(q):
        q = np.asarray(q, dtype=np.float64)
        return jacobian(gj, q) @ np.asarray(gi(q)) - jacobian(gi, q) @ np.asarray(gj(q))

    return bracket


def lie_products(fields: dict[str, VectorField], degree: int) -> dict[str, VectorField]:
    """The Lie products of degree 1 .. ``degree`` as Definition 13.6 lists them: the fields, [g_i, g_j] for i < j
    (the others are 0 or their negatives), then [g, P] for every field g and product P of the degree below;
    named like "[g1, [g1, g2]]"."""
    if not (isinstance(degree, int) and 1 <= degree <= 6):
        raise SteeringError(f"degree must be an integer from 1 to 6, got {degree!r}")
    out = dict(fields)
    names = list(fields)
    last = {f"[{a}, {b}]": lie_bracket(fields[a], fields[b]) for i, a in enumerate(names) for b in names[i + 1:]}
    if degree >= 2:
        out.update(last)
    for _ in range(degree - 2):
        last = {f"[{a}, {b}]": lie_bracket(ga, gb) for (a, ga), (b, gb) in product(fields.items(), last.items())}
        out.update(last)
    return out


def lie_algebra_rank(fields: dict[str, VectorField], q, max_degree: int = 4, tol: float = 1e-6) -> tuple[int, int]:
    """(rank, degree): the dimension of the span of the Lie products at q, and the least degree reaching it
    (it stops at full rank or at ``max_degree``).  Singular values below ``tol`` (relative) count as zero."""
    q = np.asarray(q, dtype=np.float64)
    n = len(q)
    best = (0, 1)
    for d in range(1, max_degree + 1):
        vecs = np.array([np.asarray(g(q), dtype=np.float64) for g in lie_products(fields, d).values()])
        s = np.linalg.svd(vecs, compute_uv=False)
        rank = int(np.sum(s > tol * max(1.0, s[0])))
        if rank > best[0]:
            best = (rank, d)
        if rank == n:
            break
    return best


def twist_field(twist) -> VectorField:
    """The chassis vector field (x, y, theta) of a constant body twist (v_x, v_y, omega)."""
    vx, vy, w = (float(v) for v in twist)

    def field(q):
        c, s = math.cos(q[2]), math.sin(q[2])
        return np.array([c * vx - s * vy, s * vx + c * vy, w])

    return field


def model_vector_fields(sf: SteeringFunction) -> tuple[dict[str, VectorField], bool]:
    """(fields, spans): the model's control vector fields on (x, y, theta), and whether its control set
    positively spans the controls' space (pos(U) = R^m)."""
    if sf.holonomic:
        return {"x": twist_field((1, 0, 0)), "y": twist_field((0, 1, 0)), "spin": twist_field((0, 0, 1))}, True
    if sf.turning_radius == 0.0:
        return {"forward": twist_field((1, 0, 0)), "spin": twist_field((0, 0, 1))}, True
    r = sf.turning_radius
    return {"left": twist_field((1, 0, 1 / r)), "right": twist_field((1, 0, -1 / r))}, bool(sf.reverses)


@dataclass(frozen=True)
class Controllability:
    """The test's outcome: the Lie algebra's ``rank`` and the ``degree`` of bracket it took, and the properties."""

    rank: int
    degree: int
    stla: bool
    stlc: bool


def controllability(sf: SteeringFunction, q=(0.0, 0.0, 0.0), max_degree: int = 4) -> Controllability:
    """Theorem 13.7 on the model's chassis configuration at q: STLA when the Lie algebra has rank 3, STLC when
    besides pos(U) = R^m."""
    fields, spans = model_vector_fields(sf)
    rank, degree = lie_algebra_rank(fields, q, max_degree)
    return Controllability(rank, degree, rank == 3, rank == 3 and spans)
