"""Executing a plan: time-scaled trajectories, the book's tracking controllers, odometry and simulation.

``time_scale`` turns a steering path into a :class:`Trajectory` whose nominal
controls leave a margin of the control set free (13.3.4); ``controller``
builds one of the tracking laws (13.11, 13.29 with 13.21, 13.31); ``simulate``
drives a robot model along a trajectory with wheel noise and slip and its
odometry (13.4); ``check_execution`` follows a plan several times, with noise, on
its map, and says how often the robot touched nothing.  Depends on ``wheelplan.steering`` and ``wheelplan.maps``
(the swept footprint of the simulated motion is checked on the map).
"""

from wheelplan.execution.check import DEFAULT_NOISE, ExecutionCheck, check_execution
from wheelplan.execution.control import CONTROLLERS, Controller, controller
from wheelplan.execution.errors import ExecutionError
from wheelplan.execution.simulate import Noise, Simulation, simulate, tracker
from wheelplan.execution.trajectory import DEFAULT_MARGIN, TimeScaling, Trajectory, time_scale

__all__ = ["CONTROLLERS", "Controller", "DEFAULT_MARGIN", "DEFAULT_NOISE", "ExecutionCheck", "ExecutionError", "Noise",
           "Simulation", "TimeScaling", "Trajectory", "check_execution", "controller", "simulate", "time_scale",
           "tracker"]
