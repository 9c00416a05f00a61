"""The planners by name: OMPL's geometric planners and the project's own."""

from __future__ import annotations

from wheelplan.planner.errors import PlannerError

#: canonical names, as OMPL spells them; lookups are case-insensitive
OMPL_PLANNERS = ("RRTConnect", "RRT", "RRTstar", "InformedRRTstar", "BITstar", "AORRTC", "PRMstar", "FMT", "BFMT", "KPIECE1")
#: the project's own planners
OWN_PLANNERS = ("subdivision", "lattice")
PLANNERS = OMPL_PLANNERS + OWN_PLANNERS
#: the planner a problem gets when it names none: the anytime lattice planner applies to every map and model, and
#: in bench/lattice.py (five maps, two robots) it solved all RRTConnect solved and more, its first plan came 17 -
#: 300 times sooner than RRTConnect's (with our shortcut), and its plan at the limit was as cheap or cheaper
#: (docs/benchmarks.md)
DEFAULT_PLANNER = "lattice"
#: other names a planner answers to (``lattice-anytime``: the lattice planner is anytime itself)
ALIASES = {"lattice-anytime": "lattice"}
_BY_LOWER = {**{p.lower(): p for p in PLANNERS}, **ALIASES}


def canonical_planner(name: str) -> str:
    """The canonical spelling of a planner name (an alias's planner), or PlannerError listing the valid ones."""
    if isinstance(name, str) and name.lower() in _BY_LOWER:
        return _BY_LOWER[name.lower()]
    raise PlannerError(f"unknown planner {name!r}; valid planners: {', '.join(PLANNERS)}", "planner")
