"""Planning among obstacles: problems, results, and the planners (OMPL's, run in worker processes)."""

from wheelplan.planner.errors import PlannerError
from wheelplan.planner.pool_client import solve
from wheelplan.planner.outcome import NAV2_CODE, Outcome
from wheelplan.planner.problem import Problem, Result, Stats
from wheelplan.planner.termination import Termination
from wheelplan.planner.registry import PLANNERS, canonical_planner
from wheelplan.planner.robot import MODELS, PARAMETERS, Robot

__all__ = ["MODELS", "NAV2_CODE", "Outcome", "PARAMETERS", "PLANNERS", "PlannerError", "Problem", "Result", "Robot", "Stats", "Termination",
           "canonical_planner", "solve"]
