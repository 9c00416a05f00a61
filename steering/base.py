"""What every steering function shares: the error type, input checks, the abstract contract.

Frames and units: a pose is ``(x, y, theta)`` in metres and radians in the world
frame, ``theta`` wrapped to [-pi, pi).  Many poses are a float64 array (N, 3).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import TYPE_CHECKING

import numba
import numpy as np

if TYPE_CHECKING:
    from wheelplan.steering.path import Path

TWO_PI = 2.0 * math.pi

#: the model codes of the compiled kernels (wheelplan.steering.compiled switches on them, and nothing else does)
KERNEL_DUBINS, KERNEL_REEDS_SHEPP, KERNEL_DIFF_DRIVE, KERNEL_OMNI = range(4)
#: the codes wheelplan.steering.compiled has a branch for (a model naming another is refused at registration)
COMPILED_KERNELS = frozenset((KERNEL_DUBINS, KERNEL_REEDS_SHEPP, KERNEL_DIFF_DRIVE, KERNEL_OMNI))
#: length of every model's kernel_params() array
KERNEL_PARAMS = 4


class SteeringError(ValueError):
    """Invalid input to a steering function or kinematic model (a ValueError)."""


def wrap_angle(theta: float) -> float:
    """``theta`` wrapped to [-pi, pi) (radians); an angle already in range is returned as it is."""
    if -math.pi <= theta < math.pi:
        return theta
    return (theta + math.pi) % TWO_PI - math.pi


def wrap_angles(theta: np.ndarray) -> np.ndarray:
    """Vectorised :func:`wrap_angle`."""
    theta = np.asarray(theta, dtype=np.float64)
    inside = (theta >= -math.pi) & (theta < math.pi)
    return np.where(inside, theta, np.mod(theta + math.pi, TWO_PI) - math.pi)


#: the range of a physical parameter (SI units): a length of a micrometre to a thousand kilometres, a speed of a
#: micrometre a second to a thousand kilometres a second.  Beyond it no robot is meant, and the arithmetic of the
#: paths overflows: a denormal speed makes a segment last for ever and its poses NaN (the collision kernels call
#: a non-finite pose colliding, but no plan comes of it)
PHYSICAL_RANGE = (1e-6, 1e6)


def positive(value: float, name: str) -> float:
    """``value`` as a float, or SteeringError unless it is a number in PHYSICAL_RANGE."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SteeringError(f"{name} must be a number, got {value!r}") from None
    lo, hi = PHYSICAL_RANGE
    if not (lo <= v <= hi):  # also NaN
        raise SteeringError(f"{name} must be between {lo:g} and {hi:g} (SI units), got {value!r}")
    return v


def as_pose(q, name: str = "pose") -> tuple[float, float, float]:
    """``q`` as a tuple (x, y, theta) with theta wrapped; SteeringError if it is not 3 finite numbers."""
    try:
        x, y, th = (float(v) for v in q)
    except (TypeError, ValueError):
        raise SteeringError(f"{name} must be 3 numbers (x, y, theta), got {q!r}") from None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)):
        raise SteeringError(f"{name} must be finite, got {q!r}")
    return (x, y, wrap_angle(th))


@numba.njit(cache=True)
def _checked_poses(a: np.ndarray, n: int) -> tuple[np.ndarray, int]:
    """(n, 3) copies of the rows of ``a`` (one row repeated when ``a`` has one), theta wrapped as
    :func:`wrap_angle` does; and the first row with a value not finite, or -1.  One pass: the planners' hot
    loops call the steering functions' batched distances with short arrays, where numpy's checks cost more than
    the distances."""
    out = np.empty((n, 3))
    for i in range(a.shape[0]):
        x, y, th = a[i, 0], a[i, 1], a[i, 2]
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)):
            return out, i
        if not (-math.pi <= th < math.pi):
            th = (th + math.pi) % TWO_PI - math.pi
        out[i, 0], out[i, 1], out[i, 2] = x, y, th
    if a.shape[0] == 1:
        for i in range(1, n):
            out[i, 0], out[i, 1], out[i, 2] = out[0, 0], out[0, 1], out[0, 2]
    return out, -1


def _pose_array(q, name: str) -> np.ndarray:
    try:
        a = np.asarray(q, dtype=np.float64)
    except (TypeError, ValueError):
        raise SteeringError(f"{name} must be an (N, 3) array of poses") from None
    if a.ndim == 1:
        a = a.reshape(1, -1)
    if a.ndim != 2 or a.shape[1] != 3:
        raise SteeringError(f"{name} must have shape (N, 3), got {np.shape(q)}")
    return np.ascontiguousarray(a)  # one layout: the kernel the warm-up loaded, never one compiled in a plan


def _checked(a: np.ndarray, n: int, name: str) -> np.ndarray:
    out, bad = _checked_poses(a, n)
    if bad >= 0:
        raise SteeringError(f"{name}[{bad}] is not finite: {a[bad].tolist()}")
    return out


def as_poses(q, name: str = "poses") -> np.ndarray:
    """``q`` as a float64 (N, 3) array with theta wrapped; a single pose becomes (1, 3)."""
    a = _pose_array(q, name)
    return _checked(a, len(a), name)


def pose_pairs(q0, q1) -> tuple[np.ndarray, np.ndarray]:
    """Two pose arrays broadcast to a common (N, 3) shape (one side may be a single pose)."""
    a, b = _pose_array(q0, "Q0"), _pose_array(q1, "Q1")
    if len(a) != len(b) and len(a) != 1 and len(b) != 1:
        raise SteeringError(f"Q0 and Q1 must have the same length, got {len(a)} and {len(b)}")
    n = max(len(a), len(b))
    return _checked(a, n, "Q0"), _checked(b, n, "Q1")


class SteeringFunction(ABC):
    """The exact obstacle-free optimal motion between two poses, for one robot model.

    ``cost`` is what the model minimises: length (m) for the cars, time (s) for
    the diff drive and omni robots.  Besides the motions, a model tells the
    planners what they need of it through this interface alone (no planner
    looks at which class it is): its geometry (turning radius, gears), the
    least cost of a metre, a lower bound, and what its compiled kernels take.
    """

    #: whether cost(a, b) == cost(b, a) for every pair
    symmetric: bool = True
    #: short model name, as the CLI and the HTTP API spell it
    name: str = ""
    #: the least turning radius of the reference point (m); 0 for a robot that turns in place
    turning_radius: float = 0.0
    #: whether the robot drives backwards (a Dubins car does not)
    reverses: bool = True
    #: whether the robot moves sideways (omnidirectional)
    holonomic: bool = False
    #: cost factor on driving in reverse, and cost added per change of gear (the cars' penalties; m)
    reverse_penalty: float = 1.0
    gear_change_penalty: float = 0.0
    #: nav2's name of the motion model, for motion-primitive files: "ackermann", "diff" or "omni"
    nav2_motion_model: str = ""
    #: the code of this model's compiled kernels (wheelplan.steering.compiled)
    kernel_code: int = -1

    @abstractmethod
    def path(self, q0, q1) -> "Path":
        """The optimal path from pose ``q0`` to pose ``q1``."""

    def distance(self, q0, q1) -> float:
        """The cost of :meth:`path` alone."""
        return float(self.distance_many(as_poses(q0, "q0"), as_poses(q1, "q1"))[0])

    @abstractmethod
    def distance_many(self, Q0, Q1) -> np.ndarray:
        """(N,) costs for (N, 3) arrays of start and goal poses (one side may be a single pose)."""

    @abstractmethod
    def kernel_params(self) -> np.ndarray:
        """(KERNEL_PARAMS,) float64: what the compiled kernels take of this model beside its kernel_code (the
        layout is the model's own; wheelplan.steering.compiled reads it)."""

    def cost_per_metre(self) -> float:
        """The least cost of driving one metre (cost units per m), for admissible heuristics."""
        return 1.0

    def lower_bound(self):
        """A function (q0, q1) -> a cost that no motion between the poses beats, among obstacles or not: the
        optimal cost itself where the model's path is a proven optimum."""
        return self.distance

    def step_scale(self, q0, q1) -> float:
        """What a short step from q0 to q1 costs at most when the robot can follow it (the chord at the cost per
        metre of the dearer gear, plus the turn at the turn rate); inf where the model sets no such scale.
        Motion-primitive files are checked against it."""
        return math.inf

    def twist_usage(self, twists) -> np.ndarray:
        """(N,) the share of the speed limits each body twist (N, 3) uses (v_x, v_y, omega in m/s and rad/s): 1 on
        the boundary of the control set, below 1 inside.  Scaling a twist scales its usage.  A car's turning
        limit is the path's curvature, which no speed changes: :meth:`saturate` holds it."""
        raise SteeringError(f"the {self.name or type(self).__name__} model states no control set")

    def saturate(self, twists) -> np.ndarray:
        """(N, 3) the body twists brought into the control set: what the model cannot drive (a nonholonomic
        robot's v_y) dropped, then each twist over the speed limits scaled down along itself."""
        t = np.array(twists, dtype=np.float64, ndmin=2)
        if not self.holonomic:
            t[:, 1] = 0.0
        return t / np.maximum(1.0, self.twist_usage(t))[:, None]

    def actuators(self) -> tuple[np.ndarray, tuple[str, ...], str]:
        """(M, names, unit): the matrix M (k, 3) taking a body twist to the k actuator speeds the robot's
        encoders read (wheel speeds), their names, and their unit.  Odometry inverts it (13.33)."""
        raise SteeringError(f"the {self.name or type(self).__name__} model states no actuators")

    def wheel_commands(self, path: "Path") -> dict | None:
        """What the motors take, per segment of ``path``, as a JSON-ready dict; None when the model lacks the
        geometry (wheel radius, wheelbase)."""
        return None
