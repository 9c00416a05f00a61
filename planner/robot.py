"""A robot: a steering model with its parameters, and a footprint."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from wheelplan.maps.footprint import Footprint
from wheelplan.planner.errors import PlannerError
from wheelplan.steering import DiffDrive, Dubins, Omni, ReedsShepp, SteeringFunction

MODELS = ("dubins", "reeds-shepp", "diff-drive", "omni")

#: each model's parameters, their defaults and units
PARAMETERS: dict[str, dict[str, tuple[object, str]]] = {
    "dubins": {"turning_radius": (1.0, "m"), "speed": (1.0, "m/s"), "wheelbase": (None, "m, for steering angles")},
    "reeds-shepp": {"turning_radius": (1.0, "m"), "speed": (1.0, "m/s"), "reverse_penalty": (1.0, "factor"),
                    "gear_change_penalty": (0.0, "m per cusp"), "wheelbase": (None, "m, for steering angles")},
    "diff-drive": {"v_max": (0.5, "m/s"), "omega_max": (1.0, "rad/s"), "wheel_radius": (None, "m, for wheel speeds")},
    "omni": {"wheels": ("mecanum", "mecanum | three-omniwheel"), "wheel_radius": (0.05, "m"),
             "half_length": (0.3, "m (l of 13.10, d of 13.9)"), "half_width": (0.2, "m (w of 13.10)"),
             "wheel_speed_max": (10.0, "rad/s")},
}


@dataclass(frozen=True)
class Robot:
    """``model`` (dubins, reeds-shepp, diff-drive, omni), its ``params`` (SI units) and ``footprint``."""

    model: str
    params: dict = field(default_factory=dict)
    footprint: Footprint = field(default_factory=lambda: Footprint.box(0.6, 0.4))

    def __post_init__(self):
        if self.model not in MODELS:
            raise PlannerError(f"robot model must be one of {', '.join(MODELS)}, got {self.model!r}")
        unknown = set(self.params) - set(PARAMETERS[self.model])
        if unknown:
            raise PlannerError(f"{self.model} takes {', '.join(PARAMETERS[self.model])}; "
                               f"not {', '.join(sorted(unknown))}")
        full = {k: v for k, (v, _) in PARAMETERS[self.model].items()}
        full.update(self.params)
        object.__setattr__(self, "params", full)
        _ = self.steering  # validates the parameters now, with the steering package's messages

    @property
    def steering(self) -> SteeringFunction:
        p = self.params
        try:
            if self.model == "dubins":
                return Dubins(p["turning_radius"], speed=p["speed"], wheelbase=p["wheelbase"])
            if self.model == "reeds-shepp":
                return ReedsShepp(p["turning_radius"], reverse_penalty=p["reverse_penalty"],
                                  gear_change_penalty=p["gear_change_penalty"], speed=p["speed"], wheelbase=p["wheelbase"])
            if self.model == "diff-drive":
                return DiffDrive(p["v_max"], p["omega_max"], wheel_radius=p["wheel_radius"])
            if p["wheels"] == "mecanum":
                return Omni.four_mecanum(p["wheel_radius"], p["half_length"], p["half_width"], p["wheel_speed_max"])
            if p["wheels"] == "three-omniwheel":
                return Omni.three_omniwheel(p["wheel_radius"], p["half_length"], p["wheel_speed_max"])
        except (TypeError, KeyError) as e:
            raise PlannerError(f"bad {self.model} parameters: {e}") from None
        raise PlannerError(f"omni wheels must be 'mecanum' or 'three-omniwheel', got {p['wheels']!r}")

    @property
    def nonholonomic(self) -> bool:
        return self.model != "omni"

    def describe(self) -> dict:
        """JSON-ready: model, parameters and footprint."""
        fp = self.footprint
        shape = {"type": "circle", "radius": fp.radius} if fp.radius is not None else {
            "type": "polygon", "points": [list(map(float, xy)) for xy in list(fp.shape.exterior.coords)[:-1]]}
        params = {k: (v if v is None or isinstance(v, str) else float(v)) for k, v in self.params.items()}
        return {"model": self.model, **params, "footprint": shape}

    def wheel_commands(self, path) -> dict | None:
        """What the motors take, per segment: (u_L, u_R) rad/s for a diff drive, (v m/s, psi rad) for a car,
        u_i rad/s for omni wheels; None when the robot lacks the geometry (wheel radius, wheelbase)."""
        sf = self.steering
        if not path.segments:
            return None
        if self.model == "diff-drive":
            return None if sf.wheel_radius is None else {"u_left_right": sf.wheel_speeds(path).tolist()}
        if self.model == "omni":
            return {"wheel_speeds": sf.wheel_speeds(path).tolist()}
        return None if sf.wheelbase is None else {"speed_steering_angle": sf.steering_commands(path).tolist()}


def turning_radius_of(robot: Robot) -> float:
    """The car models' turning radius (m), or inf for robots that can turn in place."""
    return float(robot.params["turning_radius"]) if robot.model in ("dubins", "reeds-shepp") else math.inf
