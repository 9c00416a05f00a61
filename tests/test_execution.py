"""Trajectories, the book's tracking controllers, odometry and the simulation (13.2.3, 13.3.4, 13.4).

The references are the book's statements and independent computations written here: a dense numerical time
scaling, finite differences of the sampled controls, the linearised covariance of odometry drift, shapely on
the true motion's poses.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from shapely.geometry import Point

from wheelplan.execution import ExecutionError, Noise, TimeScaling, controller, simulate, time_scale
from wheelplan.maps import Map
from wheelplan.maps.collision import CollisionWorld
from wheelplan.maps.footprint import Footprint
from wheelplan.steering import model
from wheelplan.steering.path import Path, Segment


def steering(name, **params):
    return model(name).steering(params)


LOT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples", "parking_lot.yaml")
CAR = steering("reeds-shepp", turning_radius=0.5)
DD = steering("diff-drive", v_max=0.5, omega_max=1.0)
OMNI = steering("omni")


def one_twist_path(q0, twist, duration) -> Path:
    """A path of one constant body twist, integrated here by small steps of the unicycle equations (not by the
    package's exponential)."""
    x, y, th = q0
    n = 20000
    dt = duration / n
    for _ in range(n):  # midpoint rule: second order, ample at this step
        thm = th + 0.5 * twist[2] * dt
        x += (math.cos(thm) * twist[0] - math.sin(thm) * twist[1]) * dt
        y += (math.sin(thm) * twist[0] + math.cos(thm) * twist[1]) * dt
        th += twist[2] * dt
    end = (x, y, (th + math.pi) % (2 * math.pi) - math.pi)
    seg = Segment("twist", 1, math.hypot(twist[0], twist[1]) * duration, twist[2] * duration, duration, tuple(q0),
                  end, tuple(twist))
    return Path((seg,), duration, "T", tuple(q0), end)


PATHS = {
    "car with cusps": (CAR, CAR.path((0, 0, 0), (0.3, 1.2, math.pi))),
    "diff drive with spins": (DD, DD.path((0, 0, 0), (2.0, 1.0, -2.0))),
    "omni": (OMNI, OMNI.path((0, 0, 0), (2.0, 1.0, 1.0))),
}
SCALINGS = [TimeScaling(), TimeScaling(margin=0.2, accel=0.4, alpha=0.8), TimeScaling(margin=0.0, accel=2.0)]


# --- time scaling -------------------------------------------------------------------------------------------------

def dense_time(sf, path, scaling, n=4000) -> float:
    """The least time along ``path`` by a numerical forward-backward pass over n + 1 points a segment, written
    from the rules of execution.trajectory's docstring: each segment's twist capped at (1 - margin) of the limits;
    its share u of that twist changes no faster than the acceleration limits allow on its linear and angular
    parts (d(u^2)/2 <= rate * d(progress)); the linear speed carries across a junction only between segments
    that both move the same way, and the robot is at rest at the others and at both ends."""
    cap = 1.0 - scaling.margin
    segs = []
    for s in (s for s in path.segments if s.duration > 0):
        usage = float(sf.twist_usage(np.array([s.twist]))[0])
        tw = np.array(s.twist) * cap / usage
        lin, ang = math.hypot(tw[0], tw[1]), abs(tw[2])
        rate = min(scaling.accel / lin if scaling.accel and lin else math.inf,
                   scaling.alpha / ang if scaling.alpha and ang else math.inf)
        segs.append({"dir": tw[:2] / lin if lin else None, "speed": lin, "rate": rate,
                     "ds": s.duration * usage / cap / n, "u": np.ones(n + 1)})
    limited = any(math.isfinite(g["rate"]) for g in segs)
    for k, g in enumerate(segs):
        for other, end in ((segs[k - 1] if k else None, 0), (segs[k + 1] if k + 1 < len(segs) else None, -1)):
            same = other is not None and g["dir"] is not None and other["dir"] is not None and \
                float(np.dot(g["dir"], other["dir"])) > 1 - 1e-9
            if limited and math.isfinite(g["rate"]) and not same:
                g["u"][end] = 0.0
    for forward in (True, False):
        carry = None  # the physical linear speed at the junction just passed
        for k in (range(len(segs)) if forward else range(len(segs) - 1, -1, -1)):
            g = segs[k]
            u, idx = g["u"], (range(n + 1) if forward else range(n, -1, -1))
            if carry is not None and g["speed"] > 0:
                u[idx[0]] = min(u[idx[0]], carry / g["speed"])
            if math.isfinite(g["rate"]):
                for a, b in zip(idx, idx[1:]):
                    u[b] = min(u[b], math.sqrt(u[a] ** 2 + 2 * g["rate"] * g["ds"]))
            carry = u[idx[-1]] * g["speed"]
    # constant acceleration between neighbouring points: dt = 2 ds / (u0 + u1)
    return sum(float(np.sum(2 * g["ds"] / (g["u"][1:] + g["u"][:-1]))) for g in segs)


@pytest.mark.parametrize("name", list(PATHS))
@pytest.mark.parametrize("scaling", SCALINGS, ids=["margin", "accel+alpha", "accel"])
def test_time_scaling_keeps_every_limit_and_is_as_fast_as_a_dense_reference(name, scaling):
    sf, path = PATHS[name]
    traj = time_scale(path, sf, scaling)
    rate = 2000.0
    s = traj.sample(rate)
    cap = 1.0 - scaling.margin
    usage = sf.twist_usage(s["twists"])
    assert usage.max() <= cap + 1e-9
    # the acceleration limits, by finite differences of the sampled twists
    dv = np.diff(s["twists"], axis=0) / np.diff(s["t"])[:, None]
    jumps = np.zeros(len(dv), dtype=bool)  # the breakpoints, where a nominal twist may jump
    for b in traj.breakpoints:
        jumps |= (s["t"][:-1] <= b + 1e-12) & (s["t"][1:] >= b - 1e-12)
    if scaling.accel:
        assert np.abs(np.hypot(dv[~jumps, 0], dv[~jumps, 1])).max() <= scaling.accel * (1 + 1e-6)
    if scaling.alpha:
        assert np.abs(dv[~jumps, 2]).max() <= scaling.alpha * (1 + 1e-6)
    # the ends at rest with acceleration limits, and the geometry kept: the path's end reached
    if scaling.accel or scaling.alpha:
        assert usage[0] == pytest.approx(0.0, abs=1e-9) and usage[-1] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(traj.pose_at(traj.duration)[:2], path.end[:2], atol=1e-9)
    # every segment reaches its limit: the speed cap, or (short segments) the acceleration limit throughout
    for k, b in enumerate(traj.breakpoints[:-1]):
        inside = (s["t"] > b) & (s["t"] < traj.breakpoints[k + 1])
        if not inside.any():
            continue
        peak = usage[inside].max()
        if not (scaling.accel or scaling.alpha):
            assert peak == pytest.approx(cap, rel=1e-9)
    # minimal time: the dense numerical reference agrees
    assert traj.duration == pytest.approx(dense_time(sf, path, scaling), rel=2e-3)
    if not (scaling.accel or scaling.alpha):
        assert traj.duration == pytest.approx(path.duration / cap, rel=1e-12)


def test_a_car_keeps_its_speed_through_an_arc_into_a_straight_and_stops_at_a_cusp():
    path = CAR.path((0, 0, 0), (3.0, 1.0, 0.0))  # forward only: L S R or the like
    assert path.cusps == 0 and len(path.segments) >= 2
    traj = time_scale(path, CAR, TimeScaling(accel=0.5))
    inner = traj.breakpoints[1:-1]
    assert all(np.linalg.norm(traj.twist_at(b)[:2]) > 0.1 for b in inner)
    cusped = CAR.path((0, 0, 0), (0.3, 1.2, math.pi))
    traj = time_scale(cusped, CAR, TimeScaling(accel=0.5))
    for k in range(1, len(cusped.segments)):
        if cusped.segments[k].direction != cusped.segments[k - 1].direction:
            assert np.linalg.norm(traj.twist_at(traj.breakpoints[k] - 1e-9)) < 1e-4


def test_bad_time_scaling_is_named():
    for kwargs, word in (({"margin": 1.0}, "margin"), ({"margin": -0.1}, "margin"), ({"accel": 0.0}, "accel"),
                         ({"alpha": math.inf}, "alpha")):
        with pytest.raises(ExecutionError, match=word):
            TimeScaling(**kwargs)
    traj = time_scale(PATHS["omni"][1], OMNI)
    with pytest.raises(ExecutionError, match="rate"):
        traj.sample(0.0)


# --- the controllers ----------------------------------------------------------------------------------------------

CASES = [("nonlinear", "car with cusps"), ("nonlinear", "diff drive with spins"),
         ("reference-point", "car with cusps"), ("reference-point", "diff drive with spins"),
         ("feedforward-pi", "omni")]


@pytest.mark.parametrize("law,name", CASES)
@pytest.mark.parametrize("scaling", SCALINGS[:2], ids=["margin", "accel+alpha"])
def test_with_no_error_every_controller_reproduces_its_trajectory(law, name, scaling):
    sf, path = PATHS[name]
    traj = time_scale(path, sf, scaling)
    sim = simulate(controller(law, traj), rate=50)
    err = np.hypot(*(sim.true[:, :2] - sim.desired[:, :2]).T)
    assert err.max() < 1e-6
    assert np.abs(np.angle(np.exp(1j * (sim.true[:, 2] - sim.desired[:, 2])))).max() < 1e-6
    # the desired poses are the trajectory's: the path's own end at the last sample
    np.testing.assert_allclose(sim.desired[-1, :2], path.end[:2], atol=1e-9)


@pytest.mark.parametrize("sf,twist", [(DD, (0.3, 0.0, 0.0)), (DD, (0.3, 0.0, 0.2)), (CAR, (1.0, 0.0, 0.0)),
                                      (CAR, (1.0, 0.0, 0.5))], ids=["dd straight", "dd arc", "car straight", "car arc"])
@pytest.mark.parametrize("gains", [(1.0, 1.0, 1.0), (2.0, 2.0, 2.0), (0.5, 0.5, 0.5)])
def test_the_nonlinear_law_pulls_an_initial_offset_in(sf, twist, gains):
    """(13.31) on a straight and on a constant-curvature reference of 20 s, starting 0.2 m, 0.1 m, 0.1 rad off:
    the position error falls at least tenfold."""
    usage = sf.twist_usage(np.array([twist]))[0]
    traj = time_scale(one_twist_path((0.0, 0.0, 0.0), twist, 20.0 * 0.9 / usage), sf)
    assert traj.duration == pytest.approx(20.0)
    sim = simulate(controller("nonlinear", traj, gains), rate=50, initial_offset=(0.2, 0.1, 0.1))
    err = np.hypot(*(sim.true[:, :2] - sim.desired[:, :2]).T)
    assert err[0] == pytest.approx(math.hypot(0.2, 0.1))
    assert err[-1] < err[0] / 10
    assert abs(sim.true[-1, 2] - sim.desired[-1, 2]) < 0.1 / 5


def test_the_reference_point_law_may_reverse_the_chassis_as_figure_13_19_shows():
    """(13.29) with P 0.3 m ahead on a straight reference: started nearly aligned the robot drives forward all
    along (Figure 13.19, middle); started facing backwards it backs up first, a cusp the law did not intend
    (right).  Either way P converges to its desired trajectory."""
    traj = time_scale(one_twist_path((0.0, 0.0, 0.0), (0.3, 0.0, 0.0), 20.0 * 0.5 / 0.6), DD, TimeScaling(margin=0.5))
    assert traj.duration == pytest.approx(20.0)  # at 0.25 m/s: half the speed left to catch up with
    for offset, cusps in (((0.0, 0.2, 0.3), 0), ((0.0, 0.2, math.pi - 0.3), 1)):
        ctrl = controller("reference-point", traj, (1.0,), point=(0.3, 0.0))
        sim = simulate(ctrl, rate=50, initial_offset=offset)
        v = sim.controls[:, 0]
        signs = np.sign(v[np.abs(v) > 1e-6])
        assert int(np.sum(signs[1:] != signs[:-1])) == cusps
        assert np.linalg.norm(ctrl.point(sim.true[-1]) - ctrl.point(sim.desired[-1])) < 0.01


def test_commands_stay_in_the_control_set():
    for law, name in CASES:
        sf, path = PATHS[name]
        sim = simulate(controller(law, time_scale(path, sf)), rate=50, initial_offset=(0.3, -0.2, 0.4))
        assert sf.twist_usage(sim.controls).max() <= 1.0 + 1e-9
        if sf is CAR:
            assert np.all(np.abs(sim.controls[:, 2]) <= np.abs(sim.controls[:, 0]) / 0.5 + 1e-9)
        if not sf.holonomic:
            assert np.all(sim.controls[:, 1] == 0.0)


def test_controller_errors_name_the_problem():
    traj = time_scale(PATHS["diff drive with spins"][1], DD)
    with pytest.raises(ExecutionError, match="omnidirectional"):
        controller("feedforward-pi", traj)
    with pytest.raises(ExecutionError, match="nonholonomic"):
        controller("nonlinear", time_scale(PATHS["omni"][1], OMNI))
    with pytest.raises(ExecutionError, match="3 gains"):
        controller("nonlinear", traj, (1.0, 2.0))
    with pytest.raises(ExecutionError, match="k2"):
        controller("nonlinear", traj, (1.0, -2.0, 1.0))
    with pytest.raises(ExecutionError, match="x_r"):
        controller("reference-point", traj, point=(0.0, 0.1))
    with pytest.raises(ExecutionError, match="controller must be one of"):
        controller("pid", traj)
    with pytest.raises(ExecutionError, match="feedback"):
        simulate(controller("nonlinear", traj), feedback="gps")
    with pytest.raises(ExecutionError, match="noise slip"):
        Noise(slip=-0.1)


# --- odometry and noise -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", list(PATHS))
def test_noise_free_odometry_is_the_truth_and_wheel_noise_the_encoders_see_adds_no_drift(name):
    sf, path = PATHS[name]
    law = "feedforward-pi" if sf.holonomic else "nonlinear"
    traj = time_scale(path, sf, TimeScaling(accel=0.5, alpha=1.0))
    sim = simulate(controller(law, traj), rate=50, initial_offset=(0.1, -0.1, 0.2))
    assert np.abs(sim.estimate - sim.true).max() < 1e-9
    noisy = simulate(controller(law, traj), rate=50, noise=Noise(wheel=0.05), seed=3)
    assert np.abs(noisy.estimate[:, :2] - noisy.true[:, :2]).max() < 1e-9
    assert np.hypot(*(noisy.true[:, :2] - noisy.desired[:, :2]).T).max() > 1e-4  # the noise did move the robot


def test_slip_drift_matches_the_propagated_covariance():
    """A diff drive 0.45 m/s straight for 10 s, 1 % slip per wheel and 20 ms period: the spread over 100 seeds of
    the odometry drift, along and across the track, against the linearised propagation written here."""
    sf = steering("diff-drive", v_max=0.5, omega_max=1.0)
    traj = time_scale(one_twist_path((0.0, 0.0, 0.0), (0.5, 0.0, 0.0), 10.0 * 0.9), sf)
    sigma, dt, v, d = 0.01, 0.02, 0.45, 0.5
    drifts = []
    for seed in range(100):
        sim = simulate(controller("nonlinear", traj), rate=1 / dt, noise=Noise(slip=sigma), seed=seed)
        drifts.append(sim.estimate[-1] - sim.true[-1])
    drifts = np.array(drifts)
    # the reference: error state (along, across, heading) of the estimate against the truth, per period
    steps = round(traj.duration / dt)
    a = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, v * dt], [0.0, 0.0, 1.0]])
    q = np.diag([(v * dt) ** 2 * sigma ** 2 / 2, 0.0, (v * dt) ** 2 * sigma ** 2 / (2 * d * d)])
    p = np.zeros((3, 3))
    for _ in range(steps):
        p = a @ p @ a.T + q
    for i in range(3):
        std = math.sqrt(p[i, i])
        assert np.std(drifts[:, i]) == pytest.approx(std, rel=0.25)
        assert abs(np.mean(drifts[:, i])) < 3.5 * std / math.sqrt(len(drifts))


# --- collisions of the true motion --------------------------------------------------------------------------------

def walled_corridor() -> Map:
    occ = np.zeros((40, 120), dtype=bool)
    occ[0:2, :] = occ[-2:, :] = True  # walls at y < 0.2 m and y > 3.8 m (0.1 m cells)
    return Map.from_grid(occ, resolution=0.1, origin=(0.0, 0.0))


def test_the_true_motion_is_checked_on_the_map():
    m = walled_corridor()
    fp = Footprint.box(0.6, 0.4)
    world = CollisionWorld(m, fp)
    traj = time_scale(one_twist_path((1.0, 2.0, 0.0), (0.5, 0.0, 0.0), 8.0), DD)
    sim = simulate(controller("nonlinear", traj), rate=50, world=world)
    assert sim.collision_free is True and sim.first_contact is None
    # started 1.6 m to the left, the robot's swept footprint meets the wall at y = 3.8 m before it is pulled back
    sim = simulate(controller("nonlinear", traj), rate=50, initial_offset=(0.0, 1.65, 0.3), world=world)
    assert sim.collision_free is False
    t_hit, pose = sim.first_contact
    # independent: dense poses of the true motion against the occupied cells by shapely, before and at the contact
    occ_cells = [Point(0.05 + 0.1 * j, 0.05 + 0.1 * i).buffer(0.05, cap_style=3)
                 for i, j in zip(*np.nonzero(m.occupied))]
    from shapely import STRtree

    tree = STRtree(occ_cells)
    before = [q for q, t in zip(sim.true, sim.t) if t < t_hit - 0.05]
    assert all(len(tree.query(fp.at(q), predicate="intersects")) == 0 for q in before[::5])
    assert len(tree.query(fp.at(pose).buffer(1e-6), predicate="intersects")) > 0


# --- the plan document and the command line -----------------------------------------------------------------------

def test_a_plan_document_reads_back_to_its_path_and_robot():
    from wheelplan.api.documents import DocumentError, path_of, plan_document, robot_of
    from wheelplan.planner import Problem, Robot
    from wheelplan.planner.pipeline import plan

    m = walled_corridor()
    robot = Robot("reeds-shepp", {"turning_radius": 0.5}, Footprint.box(0.6, 0.4))
    problem = Problem(m, robot, (1.0, 2.0, 0.0), (9.0, 2.5, 0.0), planner="lattice", time_limit=1.0)
    result = plan(problem)
    doc = json.loads(json.dumps(plan_document(problem, result, trajectory_rate=10.0)))
    path = path_of(doc)
    np.testing.assert_allclose([s.twist for s in path.segments], [s.twist for s in result.path.segments])
    assert robot_of(doc).describe() == robot.describe()
    tr = doc["trajectory"]
    assert tr["t"][-1] == pytest.approx(time_scale(result.path, robot.steering).duration)
    assert len(tr["t"]) == len(tr["poses"]) == len(tr["controls"]) == len(tr["commands"]["values"])
    assert tr["commands"]["names"] == ["speed", "yaw_rate"]
    bad = json.loads(json.dumps(doc))
    bad["segments"][1]["duration"] = "long"
    with pytest.raises(DocumentError, match=r"segments\[1\]\.duration"):
        path_of(bad)
    bad["segments"] = [{}] * 200_000
    with pytest.raises(DocumentError, match="more than"):
        path_of(bad)
    with pytest.raises(DocumentError, match="robot"):
        robot_of({"robot": {"model": "tank"}})


def run_cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "wheelplan.api.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


def test_solve_with_a_trajectory_then_simulate_on_the_map(tmp_path):
    example_lot = LOT
    r = run_cli("solve", example_lot, "--robot", "reeds-shepp", "--turning-radius", "2.5", "--footprint",
                "box:3.6x1.6,0.7", "--start", "1.8,8.0,0", "--goal", "15.85,1.5,90", "--degrees", "--time-limit",
                "1", "--out", "plan.json", "--trajectory-rate", "20", "--max-accel", "0.5", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "plan.json").read_text())
    assert doc["trajectory"]["rate"] == 20.0 and doc["trajectory"]["accel"] == 0.5
    r = run_cli("simulate", "plan.json", "--map", example_lot, "--out", "sim.json", "--picture", "sim.png",
                cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    sim = json.loads((tmp_path / "sim.json").read_text())
    assert sim["collision_free"] is True and sim["tracking_error"]["position"]["max"] < 1e-6
    assert (tmp_path / "sim.png").read_bytes()[:4] == b"\x89PNG"
    r = run_cli("simulate", "plan.json", "--initial-offset", "0.05,0.02,0.02", "--noise", "wheel=0.02,slip=0.01",
                "--seed", "2", "--gains", "2,2,2", "--out", "sim2.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    sim2 = json.loads((tmp_path / "sim2.json").read_text())
    assert sim2["collision_free"] is None and sim2["gains"] == [2.0, 2.0, 2.0]
    assert 0 < sim2["odometry_drift"]["final"] < 0.5
    assert set(sim2) >= {"t", "desired", "true", "estimate", "controls", "wheel_commands", "tracking_error",
                         "odometry_drift", "collision_free"}
    for args, word in ((("--noise", "wind=1"), "--noise"), (("--controller", "feedforward-pi"), "omnidirectional"),
                       (("--margin", "1.5"), "margin")):
        r = run_cli("simulate", "plan.json", *args, cwd=tmp_path)
        assert r.returncode == 2 and word in r.stderr and "Traceback" not in r.stderr, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1
    # the other bad flags, through the same main() in this process
    from wheelplan.api.cli import main

    for args, word in ((("--gains", "1,x"), "--gains"), (("--rate", "0"), "rate"),
                       (("--initial-offset", "1,2"), "--initial-offset"), (("--reference-point", "0.3"), "reference-point")):
        import contextlib
        import io

        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            status = main(["simulate", str(tmp_path / "plan.json"), *args])
        assert status == 2 and word in err.getvalue() and len(err.getvalue().strip().splitlines()) == 1, (args, err.getvalue())
    (tmp_path / "broken.json").write_text('{"robot": {"model": "reeds-shepp"}, "segments": [{"kind": "L"}]}')
    r = run_cli("simulate", "broken.json", cwd=tmp_path)
    assert r.returncode == 2 and "segments[0]" in r.stderr and "Traceback" not in r.stderr
    (tmp_path / "notjson.json").write_text("{")
    r = run_cli("simulate", "notjson.json", cwd=tmp_path)
    assert r.returncode == 2 and "not JSON" in r.stderr


def test_optimal_segments_lie_on_the_control_set_boundary_measured_at_the_wheels():
    """twist_usage against the wheels: a diff drive built from its wheels (r 0.1 m, d 0.25 m, 5 rad/s) and the
    mecanum robot use their fastest wheel at its limit on every segment of an optimal path; a car its speed."""
    from wheelplan.steering import DiffDrive
    from wheelplan.steering.kinematics import diff_drive_wheel_speeds

    dd = DiffDrive.from_wheels(0.1, 0.25, 5.0)
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = rng.uniform(-2, 2, 3)
        for seg in dd.path((0, 0, 0), q).segments:
            u = diff_drive_wheel_speeds(seg.twist[0], seg.twist[2], 0.1, 0.25)
            assert np.abs(u).max() / 5.0 == pytest.approx(1.0)
            assert dd.twist_usage(np.array([seg.twist]))[0] == pytest.approx(1.0)
        for seg in OMNI.path((0, 0, 0), q).segments:
            u = np.array([w.u_max for w in OMNI.wheels])
            speeds = OMNI.actuators()[0] @ np.array(seg.twist)
            assert np.max(np.abs(speeds) / u) == pytest.approx(1.0)
            assert OMNI.twist_usage(np.array([seg.twist]))[0] == pytest.approx(1.0)
        for seg in CAR.path((0, 0, 0), q).segments:
            assert CAR.twist_usage(np.array([seg.twist]))[0] == pytest.approx(1.0)
    # a car's saturation keeps it in the bowtie of Figure 13.11 (and forward for a Dubins car)
    sat = CAR.saturate(np.array([[2.0, 0.3, 5.0], [-0.5, 0.0, -3.0], [0.0, 0.0, 1.0]]))
    np.testing.assert_allclose(sat, [[1.0, 0.0, 2.0], [-0.5, 0.0, -1.0], [0.0, 0.0, 0.0]])
    dubins = steering("dubins", turning_radius=0.5)
    np.testing.assert_allclose(dubins.saturate(np.array([[-0.5, 0.0, 1.0]])), [[0.0, 0.0, 0.0]])
    # a diff drive's and an omni robot's: scaled along the twist onto the boundary
    np.testing.assert_allclose(DD.saturate(np.array([[1.0, 0.5, 1.0]])), [[1 / 3, 0.0, 1 / 3]])
    big = np.array([[3.0, -2.0, 4.0]])
    sat = OMNI.saturate(big)
    assert OMNI.twist_usage(sat)[0] == pytest.approx(1.0)
    np.testing.assert_allclose(np.cross(sat[0], big[0]), 0.0, atol=1e-12)
