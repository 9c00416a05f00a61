"""How a plan ended, as data: the Outcome enum, and its nav2 ComputePathToPose error code.

Every search returns an Outcome beside its reason (a sentence for people);
the command line's exit status and the service's answers are mapped from
the Outcome in one table each (``wheelplan.api.cli.exit_status``,
``wheelplan.api.service.PLAN_STATE``), never from the reason's words.
"""

from __future__ import annotations

from enum import StrEnum


class Outcome(StrEnum):
    """How a plan ended.  A str: ``Outcome.EXACT == "exact"``, and it serialises as its value."""

    EXACT = "exact"  # a certified path to the goal within the goal tolerance
    APPROXIMATE = "approximate"  # a certified path that ends short of the goal
    TIMEOUT = "timeout"  # the time limit or an iteration budget ended the search before it found a path
    NO_VALID_PATH = "no_valid_path"  # the search ended without a path (the lattice: proven that it holds none)
    START_OUTSIDE_MAP = "start_outside_map"
    GOAL_OUTSIDE_MAP = "goal_outside_map"
    INVALID_START = "invalid_start"  # the footprint at the start collides
    INVALID_GOAL = "invalid_goal"  # the footprint at the goal collides
    CANCELLED = "cancelled"  # the caller cancelled the plan
    CRASHED = "crashed"  # the planning process died (a signal or an exit); the service goes on
    FAILED = "failed"  # anything else: an error inside the planner, or a path that failed certification


#: nav2's nav2_msgs/action/ComputePathToPose error codes
NAV2_CODE: dict[Outcome, int] = {
    Outcome.EXACT: 0,  # NONE
    Outcome.APPROXIMATE: 208,  # NO_VALID_PATH: nav2 has no code for a path short of the goal
    Outcome.TIMEOUT: 207,  # TIMEOUT
    Outcome.NO_VALID_PATH: 208,  # NO_VALID_PATH
    Outcome.START_OUTSIDE_MAP: 203,
    Outcome.GOAL_OUTSIDE_MAP: 204,
    Outcome.INVALID_START: 205,  # START_OCCUPIED
    Outcome.INVALID_GOAL: 206,  # GOAL_OCCUPIED
    Outcome.CANCELLED: 200,  # UNKNOWN: nav2 reports a cancel through the action's status, not a code
    Outcome.CRASHED: 200,  # UNKNOWN
    Outcome.FAILED: 200,  # UNKNOWN
}
#: the code nav2 gives a request naming an unknown planner (refused before any plan has an Outcome)
NAV2_INVALID_PLANNER = 201
