"""Planning among obstacles: problems, outcomes, results, and the planners (run in worker processes by solve)."""

from wheelplan.planner.errors import PlannerError
from wheelplan.planner.outcome import NAV2_CODE, Outcome
from wheelplan.planner.pool_client import solve
from wheelplan.planner.problem import Problem, Result, Stats
from wheelplan.planner.registry import PLANNERS, canonical_planner
from wheelplan.planner.robot import Robot
from wheelplan.planner.termination import Termination

__all__ = ["NAV2_CODE", "Outcome", "PLANNERS", "PlannerError", "Problem", "Result", "Robot", "Stats", "Termination",
           "canonical_planner", "solve"]
