"""The registry of steering models: each model's name, its parameters (units, defaults) and how to build it.

A model module registers itself once (``register``) when ``wheelplan.steering`` is
imported; the robots, the planners, the command line and the HTTP service read
the models from here and from the SteeringFunction interface, and name none.
A model derived from another with other parameters is one registration::

    register(Model("slow-car", lambda turning_radius: ReedsShepp(turning_radius, speed=0.3),
                   (Parameter("turning_radius", 2.0, "m", "least turning radius"),), "a slow car"))
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from wheelplan.steering.base import COMPILED_KERNELS, SteeringError, SteeringFunction


@dataclass(frozen=True)
class Parameter:
    """A model parameter: ``default`` (None: optional, unset), ``unit`` (SI, or what the value names),
    ``help`` (a few words), ``choices`` for a parameter that takes one of some words."""

    name: str
    default: object
    unit: str
    help: str = ""
    choices: tuple[str, ...] | None = None


@dataclass(frozen=True)
class Model:
    """A steering model: ``build(**parameters) -> SteeringFunction``, its parameters, a one-line summary, and
    the footprint a robot of it gets when none is given (as the HTTP API spells a footprint)."""

    name: str
    build: Callable[..., SteeringFunction]
    parameters: tuple[Parameter, ...]
    summary: str = ""
    footprint: dict = field(default_factory=lambda: {"type": "box", "length": 0.6, "width": 0.4})

    def defaults(self) -> dict:
        """{parameter: default} for every parameter."""
        return {p.name: p.default for p in self.parameters}

    def steering(self, params: dict) -> SteeringFunction:
        """The steering function for ``params`` (missing ones take their defaults); SteeringError naming what is
        wrong."""
        unknown = set(params) - {p.name for p in self.parameters}
        if unknown:
            raise SteeringError(f"{self.name} takes {', '.join(p.name for p in self.parameters)}; "
                                f"not {', '.join(sorted(unknown))}")
        full = {**self.defaults(), **params}
        for p in self.parameters:
            if p.choices is not None and full[p.name] not in p.choices:
                raise SteeringError(f"{self.name} {p.name} must be one of {', '.join(p.choices)}, "
                                    f"got {full[p.name]!r}")
        try:
            return self.build(**full)
        except TypeError as e:
            raise SteeringError(f"bad {self.name} parameters: {e}") from None


MODELS: dict[str, Model] = {}


def register(model: Model) -> Model:
    """Add ``model`` to the registry (a name registered already is replaced).  SteeringError when the steering
    function its defaults build names a kernel code that steering/compiled.py has no branch for: the compiled
    planners would run another model's motions for it."""
    code = model.steering({}).kernel_code
    if code not in COMPILED_KERNELS:
        raise SteeringError(f"model {model.name!r}: its steering function's kernel_code {code} has no branch in "
                            f"wheelplan.steering.compiled (it has {sorted(COMPILED_KERNELS)}); a new kind of motion "
                            "adds its branch there and its code in steering/base.py")
    MODELS[model.name] = model
    return model


def model(name: str) -> Model:
    """The registered model called ``name``; SteeringError listing the registered ones."""
    if isinstance(name, str) and name in MODELS:
        return MODELS[name]
    raise SteeringError(f"robot model must be one of {', '.join(MODELS)}, got {name!r}")
