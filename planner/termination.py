"""When a search must stop: one object passed down every planner, like OMPL's PlannerTerminationCondition."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from wheelplan.planner.outcome import Outcome


@dataclass
class Termination:
    """Stop at ``deadline`` (time.perf_counter() seconds), when ``cancel`` is set, or after ``max_iterations``
    of a search's own iterations (the lattice's expansions; OMPL's planners and subdivision have none;
    None: no budget)."""

    deadline: float
    max_iterations: int | None = None
    cancel: threading.Event | None = None

    def left(self) -> float:
        """Seconds until the deadline (negative once it has passed)."""
        return self.deadline - time.perf_counter()

    def stop(self) -> Outcome | None:
        """CANCELLED or TIMEOUT when the search must stop now, else None."""
        if self.cancel is not None and self.cancel.is_set():
            return Outcome.CANCELLED
        if time.perf_counter() >= self.deadline:
            return Outcome.TIMEOUT
        return None
