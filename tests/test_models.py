"""The model registry: one registration is all a model derived from an existing one needs, in every planner."""

import math
import os

import pytest
from test_planner import box_corners, check_plan

from wheelplan import maps
from wheelplan.planner import PlannerError, Problem, Robot, solve
from wheelplan.steering import MODELS, Model, Parameter, ReedsShepp, SteeringError, model, register

LOT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples", "parking_lot.yaml")


@pytest.fixture
def slow_car():
    """A slow Reeds-Shepp car that dislikes reversing: nothing but a registry entry."""
    entry = register(Model("slow-car", lambda turning_radius: ReedsShepp(turning_radius, reverse_penalty=3.0, speed=0.3),
                           (Parameter("turning_radius", 1.2, "m", "least turning radius"),),
                           "a slow car that reverses at three times the cost",
                           {"type": "box", "length": 1.0, "width": 0.6, "rear": 0.3}))
    yield entry
    del MODELS["slow-car"]


def test_the_built_in_models_are_registered_with_units_and_defaults():
    assert list(MODELS) == ["dubins", "reeds-shepp", "diff-drive", "omni"]
    for m in MODELS.values():
        assert m.summary and m.parameters and all(p.unit for p in m.parameters)
        sf = m.steering({})
        assert sf.name == m.name and sf.kernel_params().shape == (4,)
    assert model("omni").defaults()["wheels"] == "mecanum"
    with pytest.raises(SteeringError, match="robot model must be one of dubins, reeds-shepp, diff-drive, omni"):
        model("hovercraft")
    with pytest.raises(SteeringError, match="wheels must be one of mecanum, three-omniwheel"):
        model("omni").steering({"wheels": "tank-treads"})
    with pytest.raises(PlannerError, match="reeds-shepp takes turning_radius, speed, reverse_penalty"):
        Robot("reeds-shepp", {"turning_rad": 1.0})


def test_a_model_whose_kernel_has_no_compiled_branch_is_refused_at_registration():
    """A new kind of motion that forgets steering/compiled.py would have the lattice and the refusal run another
    model's motions for it (the default code once fell through to omni's): refused when registered."""

    class Hovercraft(ReedsShepp):
        kernel_code = 7

    with pytest.raises(SteeringError, match="kernel_code 7 has no branch in wheelplan.steering.compiled"):
        register(Model("hovercraft", lambda turning_radius: Hovercraft(turning_radius),
                       (Parameter("turning_radius", 1.0, "m"),)))
    assert "hovercraft" not in MODELS


@pytest.mark.parametrize("planner", ["rrtconnect", "lattice", "subdivision"])
def test_a_model_derived_by_registration_plans_with_every_planner(slow_car, planner):
    m = maps.load(LOT)
    robot = Robot("slow-car")
    assert robot.params == {"turning_radius": 1.2} and robot.footprint.inscribed_radius == pytest.approx(0.3)
    # the goal is a bay the car must back into: the direct path collides
    p = Problem(m, robot, (1.8, 8.0, 0.0), (15.85, 2.5, -math.pi / 2), planner=planner, time_limit=20.0, seed=1)
    r = solve(p)  # in the worker processes, which never saw the registration
    assert r.status == "exact", r.reason
    path = r.path
    forward = sum(s.length for s in path.segments if s.direction > 0)
    reverse = sum(s.length for s in path.segments if s.direction < 0)
    assert path.cost == pytest.approx(forward + 3.0 * reverse, rel=1e-9)  # the entry's reverse penalty
    assert path.duration == pytest.approx(path.length / 0.3, rel=1e-9)  # and its speed
    arcs = [s for s in path.segments if s.kind in ("L", "R")]
    assert arcs and all(abs(s.length / s.angle) == pytest.approx(1.2, rel=1e-9) for s in arcs)  # its radius
    check_plan(m, box_corners(1.0, 0.6, 0.3), r, p)  # collision-free by shapely at 5 cm, the ends met
