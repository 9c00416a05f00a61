"""Exact obstacle-free steering functions for wheeled robots (numpy and numba only).

Importing the package registers its models (``MODELS``, in this order): dubins,
reeds-shepp, diff-drive, omni.
"""

from wheelplan.steering.base import SteeringError, SteeringFunction, wrap_angle
from wheelplan.steering.dubins import Dubins
from wheelplan.steering.reeds_shepp import ReedsShepp
from wheelplan.steering.diff_drive import DiffDrive
from wheelplan.steering.omni import Omni
from wheelplan.steering.kinematics import TwistPolyhedron, Wheel
from wheelplan.steering.models import MODELS, Model, Parameter, model, register
from wheelplan.steering.path import Path, Segment

__all__ = ["DiffDrive", "Dubins", "MODELS", "Model", "Omni", "Parameter", "Path", "ReedsShepp", "Segment",
           "SteeringError", "SteeringFunction", "TwistPolyhedron", "Wheel", "model", "register", "wrap_angle"]
