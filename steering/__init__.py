"""Exact obstacle-free steering functions for wheeled robots (numpy and numba only)."""

from steering.base import SteeringError, SteeringFunction, wrap_angle
from steering.diff_drive import DiffDrive
from steering.dubins import Dubins
from steering.kinematics import TwistPolyhedron, Wheel
from steering.omni import Omni
from steering.reeds_shepp import ReedsShepp
from steering.path import Path, Segment

__all__ = ["DiffDrive", "Dubins", "Omni", "Path", "ReedsShepp", "Segment", "SteeringError", "SteeringFunction", "TwistPolyhedron", "Wheel", "wrap_angle"]
