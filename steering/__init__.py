"""Exact obstacle-free steering functions for wheeled robots (numpy and numba only)."""

from wheelplan.steering.base import SteeringError, SteeringFunction, wrap_angle
from wheelplan.steering.diff_drive import DiffDrive
from wheelplan.steering.dubins import Dubins
from wheelplan.steering.kinematics import TwistPolyhedron, Wheel
from wheelplan.steering.omni import Omni
from wheelplan.steering.reeds_shepp import ReedsShepp
from wheelplan.steering.path import Path, Segment

__all__ = ["DiffDrive", "Dubins", "Omni", "Path", "ReedsShepp", "Segment", "SteeringError", "SteeringFunction", "TwistPolyhedron", "Wheel", "wrap_angle"]
