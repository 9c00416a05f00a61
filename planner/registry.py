"""The planners by name: OMPL's geometric planners and the project's own."""

from __future__ import annotations

from wheelplan.planner.errors import PlannerError

#: canonical names, as OMPL spells them; lookups are case-insensitive
OMPL_PLANNERS = ("RRTConnect", "RRT", "RRTstar", "InformedRRTstar", "BITstar", "AORRTC", "PRMstar", "FMT", "BFMT", "KPIECE1")
#: planners that keep improving until the time limit
OPTIMIZING = {"RRTstar", "InformedRRTstar", "BITstar", "AORRTC", "PRMstar", "FMT", "BFMT", "lattice-anytime"}
#: the project's own planners
OWN_PLANNERS = ("subdivision", "lattice", "lattice-anytime")
PLANNERS = OMPL_PLANNERS + OWN_PLANNERS
_BY_LOWER = {p.lower(): p for p in PLANNERS}


def canonical_planner(name: str) -> str:
    """The canonical spelling of a planner name, or PlannerError listing the valid ones."""
    if isinstance(name, str) and name.lower() in _BY_LOWER:
        return _BY_LOWER[name.lower()]
    raise PlannerError(f"unknown planner {name!r}; valid planners: {', '.join(PLANNERS)}")
