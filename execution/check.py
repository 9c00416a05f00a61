"""A plan checked by following it: the robot drives it several times in the simulation, with noise, on the map.

A plan is judged as a robot would judge it. Each run follows the path's
trajectory under the model's default tracking law, with wheel noise and slip
and odometry feedback (``execution.simulate``), from its own seed; the true
motion is checked on the map by the exact continuous check. What comes back
is the share of runs whose true motion touched nothing, the worst clearance
of the true motion (at its control periods; 0 for a run that touched), and
the worst tracking error (position and heading, true against desired).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wheelplan.execution.errors import ExecutionError
from wheelplan.execution.simulate import Noise, check_periods, simulate, tracker
from wheelplan.execution.trajectory import TimeScaling

#: the noise a check runs with unless told: 2 % per wheel and period, 1 % slip (the issue tracker's standard case)
DEFAULT_NOISE = Noise(wheel=0.02, slip=0.01)
#: the most runs one check may ask for
MAX_RUNS = 100


@dataclass(frozen=True)
class ExecutionCheck:
    """The outcome of :func:`check_execution`: ``runs`` and how many were ``collision_free``; over all runs the
    ``worst_clearance`` (m) of the true motion and the worst tracking error, ``worst_position_error`` (m) and
    ``worst_heading_error`` (rad); what it ran with (controller, rate Hz, noise, first seed)."""

    runs: int
    collision_free: int
    worst_clearance: float
    worst_position_error: float
    worst_heading_error: float
    controller: str
    rate: float
    noise: Noise
    seed: int

    @property
    def share(self) -> float:
        """The share of runs whose true motion touched nothing (0 .. 1)."""
        return self.collision_free / self.runs

    def document(self) -> dict:
        """JSON-ready, as a plan document's ``stats.execution``."""
        return {"runs": self.runs, "collision_free": self.collision_free, "share": self.share,
                "worst_clearance": self.worst_clearance, "worst_position_error": self.worst_position_error,
                "worst_heading_error": self.worst_heading_error, "controller": self.controller, "rate": self.rate,
                "noise": {"wheel": self.noise.wheel, "slip": self.noise.slip}, "seed": self.seed,
                "feedback": "estimate"}


def check_execution(path, steering, world, runs: int = 5, noise: Noise | None = None, rate: float = 50.0,
                    seed: int = 1, scaling: TimeScaling | None = None, max_periods: int | None = None,
                    zones=None) -> ExecutionCheck:
    """Follow ``path`` (time-scaled for ``steering`` with ``scaling``) ``runs`` times at ``rate`` Hz with
    ``noise`` (DEFAULT_NOISE when None), seeds ``seed``, ``seed + 1``, ..., each true motion checked on
    ``world`` (a maps.CollisionWorld of the robot's footprint).  ``max_periods``: the control periods all runs
    together may take, refused before any work (ExecutionError naming ``runs``); ``zones``: speed zones
    (maps.zones.SpeedZones) the trajectory keeps to."""
    if isinstance(runs, bool) or not isinstance(runs, int) or not 1 <= runs <= MAX_RUNS:
        raise ExecutionError(f"an execution check takes 1 to {MAX_RUNS} runs, got {runs!r}", "runs")
    noise = DEFAULT_NOISE if noise is None else noise
    ctrl = tracker(path, steering, scaling, zones=zones, footprint=world.footprint)
    check_periods(ctrl.trajectory, rate)
    if max_periods is not None and ctrl.trajectory.duration * rate * runs > max_periods:
        raise ExecutionError(f"{runs} runs of {ctrl.trajectory.duration:.6g} s at {rate:g} Hz are more than "
                             f"{max_periods} control periods: ask for fewer runs", "runs")
    free, clearance, position, heading = 0, np.inf, 0.0, 0.0
    for k in range(runs):
        sim = simulate(ctrl, rate, noise=noise, seed=seed + k, feedback="estimate", world=world)
        e = sim.errors()
        position, heading = max(position, float(e["position"].max())), max(heading, float(e["heading"].max()))
        if sim.collision_free:
            free += 1
            clearance = min(clearance, float(world.clearances(sim.true).min()))
        else:
            clearance = 0.0
    return ExecutionCheck(runs, free, float(clearance), position, heading, ctrl.name, float(rate), noise, seed)
