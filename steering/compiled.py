"""The models' compiled kernels behind one switch: the pieces of a model's optimal path, and its lower bound.

The only code that switches on a model: each SteeringFunction names its kernel
(``kernel_code``) and hands its parameters as one array (``kernel_params()``),
laid out by model:

- Dubins: (turning radius r, 1, 0, 1);
- Reeds-Shepp: (r, reverse_penalty, gear_change_penalty / r, min(1, reverse_penalty));
- diff drive: (2 v_max / omega_max, omega_max, 0, 0);
- omni: (the fastest speed, the fastest turn rate the wheels allow, 0, 0).

The compiled planners (the sampled refusal of wheelplan.maps.refusal, the
lattice's kernel) call these with those two values and need no Path.
"""

from __future__ import annotations

import math

import numba

from wheelplan.steering.base import KERNEL_DIFF_DRIVE, KERNEL_DUBINS, KERNEL_REEDS_SHEPP
from wheelplan.steering.car import to_local
from wheelplan.steering.diff_drive import dd_unit, dd_unit_args
from wheelplan.steering.dubins import KAPPA, dubins_best
from wheelplan.steering.reeds_shepp import rs_best_into
from wheelplan.steering.twist import relative_pose, twist_between, twist_pose


@numba.njit(cache=True)
def steer_pieces(code, pp, x, y, th, goal, raw, bk, bl, spin, val, out) -> int:
    """The constant twists of the steering path from (x, y, th) to the goal, as the steering function of
    kernel ``code`` and kernel_params ``pp`` makes it: rows (x, y, theta at the piece's start, vx, vy, omega, duration) of ``out``
    (at least 5 x 7); returns how many."""
    gx, gy, gt = goal[0], goal[1], goal[2]
    m = 0
    if code == KERNEL_DUBINS or code == KERNEL_REEDS_SHEPP:
        r = pp[0]
        lx, ly, phi = to_local(x, y, th, gx, gy, gt, r)
        if code == KERNEL_DUBINS:
            best, lengths, _ = dubins_best(lx, ly, phi)
            n = 3
            for i in range(3):
                bk[i], bl[i] = KAPPA[best, i], lengths[i]
        else:
            n = rs_best_into(lx, ly, phi, pp[1], pp[2], raw, bk, bl)[0]
        for i in range(n):
            d = 1.0 if bl[i] >= 0.0 else -1.0
            t = abs(bl[i]) * r
            if t <= 1e-12:
                continue
            out[m, 0], out[m, 1], out[m, 2], out[m, 3], out[m, 4], out[m, 5], out[m, 6] = x, y, th, d, 0.0, bk[i] * d / r, t
            m += 1
            x, y, th = twist_pose(x, y, th, d, 0.0, bk[i] * d / r, t)
        return m
    if code == KERNEL_DIFF_DRIVE:
        two_b = pp[0]
        ux, uy, uphi = dd_unit_args(x, y, th, gx, gy, gt, two_b)
        n = dd_unit(ux, uy, uphi, spin, val)
        for i in range(n):
            t = val[i]
            if abs(t) <= 1e-12:
                continue
            sign = 1.0 if t > 0.0 else -1.0
            if spin[i]:
                vx, w, dur = 0.0, sign, 2.0 * abs(t)
            else:
                vx, w, dur = sign, 0.0, abs(t) * two_b
            out[m, 0], out[m, 1], out[m, 2], out[m, 3], out[m, 4], out[m, 5], out[m, 6] = x, y, th, vx, 0.0, w, dur
            m += 1
            x, y, th = twist_pose(x, y, th, vx, 0.0, w, dur)
        return m
    dx, dy, dth = relative_pose(x, y, th, gx, gy, gt)
    vx, vy, w = twist_between(dx, dy, dth)
    out[0, 0], out[0, 1], out[0, 2], out[0, 3], out[0, 4], out[0, 5], out[0, 6] = x, y, th, vx, vy, w, 1.0
    return 1



@numba.njit(cache=True)
def steer_bound(code, pp, x0, y0, t0, x1, y1, t1, raw, bk, bl, spin, val):
    """A lower bound on the cost of any motion from (x0, y0, t0) to (x1, y1, t1), among obstacles or not, of the
    model of kernel ``code`` and kernel_params ``pp`` (its SteeringFunction.lower_bound, compiled)."""
    if code == KERNEL_DUBINS:
        x, y, phi = to_local(x0, y0, t0, x1, y1, t1, pp[0])
        return dubins_best(x, y, phi)[2] * pp[0]
    if code == KERNEL_REEDS_SHEPP:
        x, y, phi = to_local(x0, y0, t0, x1, y1, t1, pp[0])
        return rs_best_into(x, y, phi, 1.0, 0.0, raw, bk, bl)[1] * pp[0] * pp[3]
    if code == KERNEL_DIFF_DRIVE:
        x, y, phi = dd_unit_args(x0, y0, t0, x1, y1, t1, pp[0])
        n = dd_unit(x, y, phi, spin, val)
        t = 0.0
        for k in range(n):
            t += abs(val[k])
        return t * 2.0 / pp[1]
    dx, dy, dth = relative_pose(x0, y0, t0, x1, y1, t1)
    return max(math.hypot(dx, dy) / pp[0], abs(dth) / pp[1])
