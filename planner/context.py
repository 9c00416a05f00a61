"""The search interface: what every search gets (Context) and what it returns (Found).

A search is a function ``search(problem, ctx) -> Found`` (OMPL's planners in
wheelplan.planner.ompl_backend, the subdivision planner in
wheelplan.planner.subdivision, the lattice in wheelplan.planner.lattice.search);
wheelplan.planner.pipeline runs every one the same way.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

from wheelplan.maps.collision import CollisionWorld
from wheelplan.planner.outcome import Outcome
from wheelplan.planner.problem import Stats
from wheelplan.planner.termination import Termination
from wheelplan.steering import SteeringFunction

#: part of the time limit kept for joining, smoothing, shortcutting and certifying
POST_FRACTION = 0.15


@dataclass
class Context:
    """What a search gets: the steering function, the collision world, its termination and the counters;
    ``started``: the time.perf_counter() second the plan's time counts from (its set-up included)."""

    sf: SteeringFunction
    world: CollisionWorld
    stats: Stats
    term: Termination
    started: float = field(default_factory=time.perf_counter)

    @property
    def deadline(self) -> float:
        """time.perf_counter() seconds at which the whole plan must end."""
        return self.term.deadline

    def search_budget(self) -> float:
        """Seconds the search may take, keeping POST_FRACTION of what is left for the rest."""
        return self.term.left() * (1.0 - POST_FRACTION)

    def with_deadline(self, deadline: float) -> "Context":
        """This context with an earlier deadline (for a search that a planner runs inside its own)."""
        return dataclasses.replace(self, term=dataclasses.replace(self.term, deadline=min(deadline, self.deadline)))


@dataclass
class Found:
    """A search's answer: ``states``, the waypoints from the start (None when it found none); ``legs``, the exact
    path of each leg between them when that is not the steering function's own (lattice primitives); else
    ``outcome`` (TIMEOUT, NO_VALID_PATH, CANCELLED or FAILED) and ``reason``, a sentence for people;
    ``alternatives``, other plans the search found (the pipeline polishes them too and keeps the cheapest)."""

    states: list | None
    legs: list | None = None
    outcome: Outcome | None = None
    reason: str = ""
    #: other plans found on the way, (states, legs) each, most recent first (the anytime lattice's earlier plans)
    alternatives: list = field(default_factory=list)

    @classmethod
    def none(cls, outcome: Outcome, reason: str) -> "Found":
        return cls(None, None, outcome, reason)
