"""Planning among obstacles: problems, results, and the planners (OMPL's, run in worker processes)."""

from planner.errors import PlannerError
from planner.isolation import solve
from planner.problem import STATUSES, Problem, Result, Stats
from planner.registry import PLANNERS, canonical_planner
from planner.robot import MODELS, PARAMETERS, Robot

__all__ = ["MODELS", "PARAMETERS", "PLANNERS", "PlannerError", "Problem", "Result", "Robot", "STATUSES", "Stats",
           "canonical_planner", "solve"]
