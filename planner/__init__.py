"""Planning among obstacles: problems, results, and the planners (OMPL's, run in worker processes)."""

from wheelplan.planner.errors import PlannerError
from wheelplan.planner.pool_client import solve
from wheelplan.planner.problem import STATUSES, Problem, Result, Stats
from wheelplan.planner.registry import PLANNERS, canonical_planner
from wheelplan.planner.robot import MODELS, PARAMETERS, Robot

__all__ = ["MODELS", "PARAMETERS", "PLANNERS", "PlannerError", "Problem", "Result", "Robot", "STATUSES", "Stats",
           "canonical_planner", "solve"]
