"""A plan checked by following it (execution.check_execution), from the library, the command line and HTTP."""

from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pytest
from shapely.geometry import box
from test_cli import _command
from test_execution import LOT
from test_service import plan_request, upload_lot
from test_uploads import server  # noqa: F401  (the fixture: a real service with one worker)

from wheelplan.execution import DEFAULT_NOISE, ExecutionError, Noise, check_execution, simulate, tracker
from wheelplan.maps import Map
from wheelplan.maps.collision import CollisionWorld
from wheelplan.maps.footprint import Footprint
from wheelplan.steering import model
from wheelplan.steering.path import Path, Segment

DD = model("diff-drive").steering({"v_max": 0.5, "omega_max": 1.0})
FOOT = Footprint.box(0.6, 0.4)


def straight(x0: float, x1: float, y: float) -> Path:
    d = x1 - x0
    seg = Segment("S", 1, d, 0.0, d / 0.5, (x0, y, 0.0), (x1, y, 0.0), (0.5, 0.0, 0.0))
    return Path((seg,), seg.duration, "diff-drive", seg.start, seg.end)


def corridor(half_width: float) -> Map:
    """A 10 m corridor along y = 1, ``half_width`` m either side of its centre line, walls beyond."""
    return Map((0.0, 0.0, 10.0, 2.0), polygons=(box(0, 0, 10, 1 - half_width), box(0, 1 + half_width, 10, 2)))


def test_in_an_open_corridor_every_run_is_free_and_the_clearance_bounded_by_the_tracking_error():
    """The true pose is at most the position error plus the heading error times the footprint's reach from the
    desired one, so its clearance is at most that much below the desired pose's (exact, shapely on polygons)."""
    world = CollisionWorld(corridor(0.7), FOOT)
    path = straight(1.0, 9.0, 1.0)
    got = check_execution(path, DD, world, runs=4, seed=3)
    assert got.runs == 4 and got.collision_free == 4 and got.share == 1.0 and got.noise == DEFAULT_NOISE
    reach = math.hypot(0.3, 0.2)
    planned = 0.7 - 0.2  # the box's half width against the walls, along the whole straight
    slack = got.worst_position_error + reach * got.worst_heading_error
    assert planned - slack - 1e-9 <= got.worst_clearance <= planned + slack + 1e-9
    assert got.worst_position_error > 0  # the noise moved it


def test_a_corridor_a_millimetre_wider_than_the_robot_is_touched_and_each_run_is_the_simulation_s():
    world = CollisionWorld(corridor(0.201), FOOT)
    path = straight(1.0, 9.0, 1.0)
    got = check_execution(path, DD, world, runs=5, noise=Noise(0.05, 0.02), seed=11)
    ctrl = tracker(path, DD)
    free = [simulate(ctrl, 50.0, noise=Noise(0.05, 0.02), seed=11 + k, world=world).collision_free for k in range(5)]
    assert got.collision_free == sum(free) < 5 and got.worst_clearance == 0.0
    quiet = check_execution(path, DD, world, runs=2, noise=Noise(0.0, 0.0))
    assert quiet.collision_free == 2 and quiet.worst_position_error < 1e-9  # no noise: the plan itself


@pytest.mark.parametrize("runs", [0, 101, True, 2.5])
def test_the_runs_are_bounded(runs):
    with pytest.raises(ExecutionError) as e:
        check_execution(straight(1, 9, 1), DD, CollisionWorld(corridor(0.7), FOOT), runs=runs)
    assert e.value.field == "runs"
    with pytest.raises(ExecutionError, match="ask for fewer runs") as e:
        check_execution(straight(1, 9, 1), DD, CollisionWorld(corridor(0.7), FOOT), runs=10, max_periods=5000)
    assert e.value.field == "runs"


def test_solve_reports_the_check_and_writes_it_in_the_plan(tmp_path):
    out = tmp_path / "plan.json"
    r = subprocess.run(_command() + ["solve", LOT, "--robot", "diff-drive", "--footprint", "circle:0.25", "--start",
                                     "2,8,0", "--goal", "21,6.5,0", "--time-limit", "5", "--max-iterations", "20000",
                                     "--check-execution", "3", "--noise", "wheel=0.01,slip=0.005", "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    ex = json.loads(out.read_text())["stats"]["execution"]
    assert ex["runs"] == 3 and 0 <= ex["collision_free"] <= 3 and ex["noise"] == {"wheel": 0.01, "slip": 0.005}
    assert f"{ex['collision_free']} of 3 collision-free" in r.stdout
    bad = subprocess.run(_command() + ["solve", LOT, "--robot", "diff-drive", "--start", "2,8,0", "--goal", "21,6.5,0",
                                       "--noise", "wheel=0.01"], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "--check-execution" in bad.stderr and "Traceback" not in bad.stderr


def test_a_plan_request_may_ask_for_the_check(server):  # noqa: F811
    with server.client() as c:
        mid = upload_lot(c).json()["id"]
        req = plan_request(mid, "reeds-shepp", {"turning_radius": 1.0}, check_execution={"runs": 2, "seed": 5})
        doc = c.post("/v1/plans", json=req).json()
        ex = doc["stats"]["execution"]
        assert doc["status"] == "exact" and ex["runs"] == 2 and ex["seed"] == 5 and ex["noise"] == {
            "wheel": DEFAULT_NOISE.wheel, "slip": DEFAULT_NOISE.slip}
        assert np.isfinite(ex["worst_position_error"]) and ex["worst_clearance"] >= 0
        stored = c.get(f"/v1/plans/{doc['id']}").json()["stats"]["execution"]
        assert stored == ex
        r = c.post("/v1/plans", json={**req, "check_execution": {"runs": 1000}})
        assert r.status_code == 422 and r.json()["field"] == "check_execution.runs"
