"""A robot: a registered steering model (wheelplan.steering.models) with its parameters, and a footprint."""

from __future__ import annotations

from dataclasses import dataclass, field

from wheelplan.maps.footprint import Footprint
from wheelplan.planner.errors import PlannerError
from wheelplan.steering import SteeringError, SteeringFunction
from wheelplan.steering import model as model_named


def footprint_from(doc: dict) -> Footprint:
    """A footprint from its JSON form: {"type": "circle", "radius"}, {"type": "box", "length", "width"[, "rear"]}
    or {"type": "polygon", "points"} (m, in the robot's frame)."""
    kind = doc.get("type")
    if kind == "circle":
        return Footprint.circle(doc["radius"])
    if kind == "box":
        return Footprint.box(doc["length"], doc["width"], rear=doc.get("rear"))
    if kind == "polygon":
        return Footprint.polygon(doc["points"])
    raise PlannerError(f"a footprint's type must be circle, box or polygon, got {kind!r}")


@dataclass(frozen=True)
class Robot:
    """``model`` (a registered model's name), its ``params`` (SI units; the rest take the model's defaults) and
    ``footprint`` (the model's default footprint when None).  The steering function is built once, here, and
    travels with the robot (a worker process needs no registry entry for it)."""

    model: str
    params: dict = field(default_factory=dict)
    footprint: Footprint | None = None
    _steering: SteeringFunction | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        try:
            spec = model_named(self.model)
            sf = spec.steering(dict(self.params))
        except SteeringError as e:
            raise PlannerError(str(e)) from None
        object.__setattr__(self, "params", {**spec.defaults(), **self.params})
        object.__setattr__(self, "_steering", sf)
        if self.footprint is None:
            object.__setattr__(self, "footprint", footprint_from(spec.footprint))

    @property
    def steering(self) -> SteeringFunction:
        return self._steering

    @property
    def nonholonomic(self) -> bool:
        return not self._steering.holonomic

    def describe(self) -> dict:
        """JSON-ready: model, parameters and footprint."""
        fp = self.footprint
        shape = {"type": "circle", "radius": fp.radius} if fp.radius is not None else {
            "type": "polygon", "points": [list(map(float, xy)) for xy in list(fp.shape.exterior.coords)[:-1]]}
        params = {k: (v if v is None or isinstance(v, str) else float(v)) for k, v in self.params.items()}
        return {"model": self.model, **params, "footprint": shape}

    def wheel_commands(self, path) -> dict | None:
        """What the motors take, per segment (the model's SteeringFunction.wheel_commands)."""
        return self._steering.wheel_commands(path)
