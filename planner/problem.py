"""Planning problems and their results."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wheelplan.maps import Map
from wheelplan.planner.errors import PlannerError
from wheelplan.planner.outcome import Outcome
from wheelplan.planner.registry import DEFAULT_PLANNER
from wheelplan.planner.robot import Robot
from wheelplan.steering import Path
from wheelplan.steering.base import SteeringError, as_pose



@dataclass(frozen=True)
class Problem:
    """Plan for ``robot`` on ``map`` from ``start`` to ``goal`` (poses x, y, theta in m, m, rad).

    goal_tolerance: (position m, heading rad) within which the end counts as the goal.
    time_limit: seconds of planning; seed: the planner's random seed; planner: its name.
    """

    map: Map
    robot: Robot
    start: tuple
    goal: tuple
    planner: str = DEFAULT_PLANNER
    time_limit: float = 1.0
    seed: int = 1
    goal_tolerance: tuple = (0.01, 0.01)
    smooth: str | None = None  # "subdivision": smooth the search's waypoints before shortcutting
    shortcut: str = "deterministic"  # or "random" (seeded by seed)
    # the lattice planners: a nav2 .json or SBPL .mprim file (default: a set generated for the robot),
    # headings of a generated set, the cost factor on turning primitives, limits on expansions and stored states
    primitives: str | None = None
    headings: int = 16
    non_straight_penalty: float = 1.0
    heuristic_weight: float = 1.0  # lattice: stop once the plan is proven within this factor of the lattice optimum
    max_iterations: int | None = None
    max_states: int | None = None

    def __post_init__(self):
        for name in ("start", "goal"):
            try:
                object.__setattr__(self, name, as_pose(getattr(self, name), name))
            except SteeringError as e:
                raise PlannerError(str(e), name) from None
        t = self.time_limit
        if not isinstance(t, (int, float)) or not math.isfinite(t) or t <= 0:
            raise PlannerError(f"time_limit must be a number of seconds > 0, got {t!r}", "time_limit")
        if not isinstance(self.seed, (int, np.integer)) or isinstance(self.seed, bool) or self.seed < 0:
            raise PlannerError(f"seed must be a whole number >= 0, got {self.seed!r}", "seed")
        try:
            pos, head = (float(v) for v in self.goal_tolerance)
        except (TypeError, ValueError):
            raise PlannerError(f"goal_tolerance must be (metres, radians), got {self.goal_tolerance!r}",
                               "goal_tolerance") from None
        if not (pos >= 0 and head >= 0 and math.isfinite(pos) and math.isfinite(head)):
            raise PlannerError(f"goal_tolerance must be finite and >= 0, got {self.goal_tolerance!r}", "goal_tolerance")
        object.__setattr__(self, "goal_tolerance", (pos, head))
        from wheelplan.planner.registry import canonical_planner

        object.__setattr__(self, "planner", canonical_planner(self.planner))
        if self.smooth not in (None, "subdivision"):
            raise PlannerError(f"smooth must be None or 'subdivision', got {self.smooth!r}", "smooth")
        if self.shortcut not in ("deterministic", "random"):
            raise PlannerError(f"shortcut must be 'deterministic' or 'random', got {self.shortcut!r}", "shortcut")
        if self.primitives is not None and not isinstance(self.primitives, str):
            raise PlannerError(f"primitives must be a file name, got {self.primitives!r}", "primitives")
        if not isinstance(self.headings, (int, np.integer)) or isinstance(self.headings, bool) or \
                self.headings < 4 or self.headings % 4:
            raise PlannerError(f"headings must be a multiple of 4 (>= 4), got {self.headings!r}", "headings")
        nsp = self.non_straight_penalty
        if not isinstance(nsp, (int, float)) or not math.isfinite(nsp) or nsp < 1.0:
            raise PlannerError(f"non_straight_penalty must be a factor >= 1, got {nsp!r}", "non_straight_penalty")
        hw = self.heuristic_weight
        if not isinstance(hw, (int, float)) or isinstance(hw, bool) or not math.isfinite(hw) or hw < 1.0:
            raise PlannerError(f"heuristic_weight must be a factor >= 1, got {hw!r}", "heuristic_weight")
        for name in ("max_iterations", "max_states"):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1):
                raise PlannerError(f"{name} must be a whole number >= 1, got {v!r}", name)


@dataclass
class Stats:
    planning_time: float = 0.0  # s, from the job's sending to its answer's being ready: set-up, search, polish, figures
    setup_time: float = 0.0  # s of planning_time spent building the collision world (0: the process held it)
    wall_time: float = 0.0  # s, the caller's whole wait: planning_time plus the worker's start and the answer's way back
    states: int = 0  # vertices in the planner's graph
    collision_checks: int = 0  # pose checks
    motion_checks: int = 0  # exact steering-path checks
    expansions: int = 0  # states expanded (the lattice planners)
    shortcut_gain: float = 0.0  # cost removed by shortcutting
    # the lattice planners: the search's plan costs at most this factor above the lattice optimum (1.0: proven
    # optimal), and each plan it found on the way: {"time": s since the plan began, "cost", "bound"}
    suboptimality_bound: float | None = None
    improvements: list = field(default_factory=list)


@dataclass
class Result:
    """What a plan gives: ``status``, how it ended, and, when there is one, the path.

    ``path`` is one steering Path from the start, every segment exact and
    certified collision-free; ``reason`` says why, in words, when the status is not exact.
    """

    status: Outcome
    reason: str = ""
    path: Path | None = None
    planner: str = ""
    stats: Stats = field(default_factory=Stats)
    metrics: dict = field(default_factory=dict)  # planner.metrics.path_metrics of the path
    #: (N, 2) distance along the path (m) and the footprint's clearance there (m): planner.metrics.clearance_profile
    clearance: np.ndarray | None = None

    def __post_init__(self):
        self.status = Outcome(self.status)  # a plan document's status string reads back as the same Outcome

    @property
    def cost(self) -> float | None:
        return None if self.path is None else self.path.cost

    @property
    def length(self) -> float | None:
        return None if self.path is None else self.path.length

    @property
    def duration(self) -> float | None:
        return None if self.path is None else self.path.duration

    @property
    def cusps(self) -> int | None:
        return None if self.path is None else self.path.cusps


def goal_reached(end, goal, tolerance) -> bool:
    dx, dy = end[0] - goal[0], end[1] - goal[1]
    dth = (end[2] - goal[2] + math.pi) % (2 * math.pi) - math.pi
    return math.hypot(dx, dy) <= tolerance[0] + 1e-9 and abs(dth) <= tolerance[1] + 1e-9
