"""The wheelplan command line, run as a user runs it: a real subprocess of the installed console script."""

import json
import math
import os
import subprocess
import sys
import time

import pytest

from conftest import pose_error


def _command():
    # the console script installed beside this interpreter, as a user runs it
    exe = os.path.join(os.path.dirname(sys.executable), "wheelplan")
    return [exe] if os.path.exists(exe) else [sys.executable, "-m", "wheelplan.api.cli"]


def wheelplan(*args):
    cmd = _command()
    return subprocess.run(cmd + list(args), capture_output=True, text=True, timeout=120)


def test_demo_prints_the_book_example():
    r = wheelplan("demo")
    assert r.returncode == 0, r.stderr
    assert "5.103" in r.stdout  # LFR
    assert "FRB: cost 4.7491" in r.stdout


def test_steer_json_with_negative_coordinates_and_degrees():
    r = wheelplan("steer", "--robot", "reeds-shepp", "--turning-radius", "0.5", "--start", "-3.5,2,0",
                  "--goal", "-1,-1.5,90", "--degrees", "--json", "--step", "0.1")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["robot"] == "reeds-shepp" and doc["start"] == [-3.5, 2.0, 0.0]
    assert pose_error(doc["poses"][-1], (-1, -1.5, math.pi / 2)) < 1e-9
    assert doc["cost"] == pytest.approx(sum(s["length"] for s in doc["segments"]))
    assert {"kind", "direction", "length", "angle", "duration", "start", "end", "controls"} <= set(doc["segments"][0])


@pytest.mark.parametrize("args,needle", [
    (["steer", "--robot", "dubins", "--turning-radius", "-1", "--start", "0,0,0", "--goal", "1,1,0"], "turning_radius"),
    (["steer", "--robot", "car", "--start", "0,0,0", "--goal", "1,1,0"], "--robot"),
    (["steer", "--robot", "diff-drive", "--start", "0,0", "--goal", "1,1,0"], "x,y,theta"),
    (["steer", "--robot", "omni", "--start", "0,0,nan", "--goal", "1,1,0"], "x,y,theta"),
    (["steer", "--robot", "omni", "--wheels", "mecanum", "--wheel-speed-max", "0", "--start", "0,0,0", "--goal", "1,1,0"], "u_max"),
    (["frobnicate"], "frobnicate"),
])
def test_bad_input_is_one_line_and_exit_2(args, needle):
    r = wheelplan(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr


def test_closed_pipe_is_not_a_traceback():
    cmd = _command()
    p = subprocess.Popen(cmd + ["demo"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # the reader is gone before the demo writes a byte (its imports alone take longer)
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 0 and "Traceback" not in err


def small_ros_map(tmp_path):
    from PIL import Image
    import numpy as np

    a = np.full((20, 30), 254, dtype=np.uint8)
    a[5:10, 10:20] = 0
    a[0, 0] = 205  # unknown
    Image.fromarray(a).save(tmp_path / "room.pgm")
    (tmp_path / "room.yaml").write_text("image: room.pgm\nresolution: 0.1\norigin: [-1.5, -1.0, 0]\n")
    return str(tmp_path / "room.yaml")


def test_map_info(tmp_path):
    path = small_ros_map(tmp_path)
    r = wheelplan("map", "info", path, "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["kind"] == "grid" and info["cells"] == [30, 20] and info["resolution"] == 0.1
    assert info["bounds"] == pytest.approx([-1.5, -1.0, 1.5, 1.0]) and info["occupied_cells"] == 51 and info["unknown_cells"] == 1
    r = wheelplan("map", "info", path)
    assert r.returncode == 0 and "30 x 20 at 0.1 m" in r.stdout


def test_map_show_png_and_svg(tmp_path):
    import xml.etree.ElementTree as ET

    path = small_ros_map(tmp_path)
    for ext in ("png", "svg"):
        out = tmp_path / f"room.{ext}"
        r = wheelplan("map", "show", path, "-o", str(out))
        assert r.returncode == 0, r.stderr
        data = out.read_bytes()
        if ext == "png":
            assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 1000
        else:
            assert ET.fromstring(data).tag.endswith("svg")


@pytest.mark.parametrize("args,needle", [
    (["map", "info", "nothere.yaml"], "no such file"),
    (["map", "show", "ROOM", "-o", "x.gif"], ".png or .svg"),
    (["map", "info", "ROOM", "--cell-size", "2"], "do not apply"),
    (["map", "show", "ROOM", "-o", "/nonexistent/m.png"], "does not exist"),
])
def test_map_errors(tmp_path, args, needle):
    args = [small_ros_map(tmp_path) if a == "ROOM" else a for a in args]
    r = wheelplan(*args)
    assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1


LOT = os.path.join(os.path.dirname(__file__), "..", "examples", "parking_lot.yaml")


def test_solve_writes_plan_and_picture(tmp_path):
    out, pic = tmp_path / "plan.json", tmp_path / "plan.png"
    r = wheelplan("solve", LOT, "--robot", "reeds-shepp", "--turning-radius", "2.5", "--footprint", "box:3.6x1.6,0.7",
                  "--start", "1.8,8.0,0", "--goal", "15.85,1.5,90", "--degrees", "--time-limit", "2", "--seed", "2",
                  "--out", str(out), "--picture", str(pic), "--step", "0.1")
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    # the default planner: the anytime lattice, with its proven bound and its profile
    assert doc["status"] == "exact" and doc["planner"] == "lattice" and doc["robot"]["model"] == "reeds-shepp"
    profile = doc["stats"]["improvements"]
    assert profile and all(b["cost"] < a["cost"] for a, b in zip(profile, profile[1:]))
    assert 1.0 <= doc["stats"]["suboptimality_bound"] <= profile[0]["bound"]
    assert doc["cost"] <= profile[-1]["cost"] + 1e-9  # the shortcut never makes the search's plan worse
    assert "first plan after" in r.stdout or "one plan after" in r.stdout
    assert doc["robot"]["footprint"]["type"] == "polygon" and doc["goal"] == pytest.approx([15.85, 1.5, math.pi / 2])
    assert doc["cost"] == pytest.approx(sum(s["length"] for s in doc["segments"]))
    assert doc["cusps"] >= 1  # it backs into the bay
    assert pose_error(doc["poses"][-1], doc["goal"]) < 0.011 and pose_error(doc["poses"][0], doc["start"]) < 1e-12
    gaps = [math.dist(a[:2], b[:2]) for a, b in zip(doc["poses"], doc["poses"][1:])]
    assert max(gaps) <= 0.1 + 1e-9
    assert {"planning_time", "states", "collision_checks", "motion_checks"} <= set(doc["stats"])
    assert pic.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "nanobind" not in r.stderr and "leaked" not in r.stderr


def test_solve_from_a_movingai_scenario(tmp_path):
    rows = ["." * 12] * 3 + ["....@@@@...."] * 2 + ["." * 12] * 3
    (tmp_path / "m.map").write_text("type octile\nheight 8\nwidth 12\nmap\n" + "\n".join(rows) + "\n")
    (tmp_path / "m.scen").write_text("version 1\n0\tm.map\t12\t8\t1\t4\t10\t4\t9.0\n")
    out = tmp_path / "p.json"
    r = wheelplan("solve", str(tmp_path / "m.map"), "--cell-size", "0.5", "--scen", str(tmp_path / "m.scen"),
                  "--index", "0", "--robot", "omni", "--footprint", "circle:0.2", "--out", str(out))
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    # cell (1, 4) counted from the top of an 8-row map at 0.5 m: centre (0.75, 1.75); goal (10, 4): (5.25, 1.75)
    assert doc["start"][:2] == pytest.approx([0.75, 1.75]) and doc["goal"][:2] == pytest.approx([5.25, 1.75])
    r = wheelplan("solve", str(tmp_path / "m.map"), "--scen", str(tmp_path / "m.scen"), "--index", "3", "--robot", "omni")
    assert r.returncode == 2 and "--index 3" in r.stderr


def test_solve_unreachable_exits_1(tmp_path):
    # the free bay (3 m between its neighbours) is too narrow for a 3.2 m wide robot
    r = wheelplan("solve", LOT, "--robot", "diff-drive", "--footprint", "circle:1.6", "--start", "5,8,0",
                  "--goal", "15.85,2.5,0", "--time-limit", "0.5")
    assert r.returncode == 1 and "invalid_goal" in r.stderr


def test_solve_robot_file_and_negative_poses(tmp_path):
    occ_yaml = small_ros_map(tmp_path)  # x in [-1.5, 1.5], y in [-1, 1]; a block at x -0.5..0.5, y 0..0.5
    robot = tmp_path / "robot.yaml"
    robot.write_text("model: diff-drive\nv_max: 0.3\nomega_max: 1.0\nwheel_radius: 0.05\nfootprint: {type: circle, radius: 0.15}\n")
    out = tmp_path / "p.json"
    r = wheelplan("solve", occ_yaml, "--robot-file", str(robot), "--start", "-1.2,-0.6,0", "--goal", "1.2,0.7,0",
                  "--out", str(out))
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert doc["robot"]["v_max"] == 0.3 and doc["wheel_commands"]["u_left_right"]
    assert all(abs(abs(u) - 6.0) < 1e-9 for pair in doc["wheel_commands"]["u_left_right"] for u in pair)


@pytest.mark.parametrize("args,needle", [
    (["--robot", "reeds-shepp", "--planner", "astar"], "valid planners"),
    (["--robot", "reeds-shepp", "--footprint", "box:1"], "--footprint"),
    (["--robot", "diff-drive", "--turning-radius", "1"], "not turning_radius"),
    (["--robot", "dubins", "--time-limit", "-1"], "time_limit"),
    (["--robot", "omni", "--goal-tolerance", "x"], "goal-tolerance"),
    (["--robot", "omni", "--picture", "p.gif"], ".png or .svg"),
    (["--turning-radius", "1"], "--robot"),
    # the outputs are checked before planning, with no traceback (planning would take the 60 s limit)
    (["--robot", "omni", "--time-limit", "60", "--out", "/nonexistent/p.json"], "does not exist"),
    (["--robot", "omni", "--time-limit", "60", "--picture", "/nonexistent/p.png"], "does not exist"),
    (["--robot", "omni", "--time-limit", "60", "--out", "/tmp"], "is a folder"),
    (["--robot", "omni", "--goal", "8.5,1,-90"], "add --degrees"),
])
def test_solve_bad_flags_exit_2(args, needle):
    base = ["solve", LOT, "--start", "1.8,8,0", "--goal", "5,8,0"]
    r = wheelplan(*(base + args))
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_primitives_generate_show_and_solve_with_them(tmp_path):
    out = tmp_path / "set.json"
    env_cache = {"WHEELPLAN_CACHE": str(tmp_path / "cache")}
    r = subprocess.run(_command() + ["primitives", "generate", "--robot", "reeds-shepp", "--turning-radius", "1.0",
                                     "--resolution", "0.1", "-o", str(out)], capture_output=True, text=True,
                       timeout=120, env={**os.environ, **env_cache})
    assert r.returncode == 0, r.stderr
    # the set readied for the footprint is kept too, so a first plan with it does not make it
    assert "swept cells" in r.stdout and list((tmp_path / "cache" / "lattice").glob("*.npz"))
    doc = json.loads(out.read_text())
    assert doc["lattice_metadata"]["grid_resolution"] == 0.1 and doc["lattice_metadata"]["num_of_headings"] == 16
    assert len(doc["primitives"]) > 64 and all(p["poses"] for p in doc["primitives"])
    r = wheelplan("primitives", "show", "--robot", "reeds-shepp", "--turning-radius", "1.0", str(out))
    assert r.returncode == 0 and f"{len(doc['primitives'])} primitives" in r.stdout
    plan = tmp_path / "plan.json"
    r = wheelplan("solve", LOT, "--robot", "reeds-shepp", "--turning-radius", "1.0", "--footprint", "box:1.0x0.6,0.3",
                  "--start", "1.8,8.0,0", "--goal", "15.85,2.5,-90", "--degrees", "--planner", "lattice",
                  "--primitives", str(out), "--time-limit", "3", "--out", str(plan))
    assert r.returncode == 0, r.stderr
    res = json.loads(plan.read_text())
    assert res["status"] == "exact" and res["planner"] == "lattice" and res["stats"]["expansions"] > 0
    assert pose_error(res["poses"][-1], (15.85, 2.5, -math.pi / 2)) < 1e-6


@pytest.mark.parametrize("args,needle", [
    (["--primitives", "nowhere.json"], "nowhere.json"),
    (["--primitives", "set.txt"], "primitive files are .json (nav2) or .mprim (SBPL)"),
    (["--heuristic-weight", "0.5"], "heuristic_weight must be a factor >= 1"),
    (["--headings", "6"], "headings must be a multiple of 4"),
])
def test_solve_bad_lattice_flags_exit_2(tmp_path, args, needle):
    r = wheelplan("solve", LOT, "--robot", "diff-drive", "--start", "1.8,8.0,0", "--goal", "15.85,2.5,0",
                  "--planner", "lattice", *args)
    assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_serve_with_a_database_it_cannot_use_is_one_line_and_exit_2(tmp_path):
    r = wheelplan("serve", "--db", str(tmp_path), "--port", "1")  # a folder
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.count("\n") == 1 and f"--db {tmp_path}" in r.stderr
    bad = tmp_path / "not.db"
    bad.write_bytes(b"this is not a database" * 100)
    r = wheelplan("serve", "--db", str(bad), "--port", "1")
    assert r.returncode == 2 and "Traceback" not in r.stderr and "not.db" in r.stderr


def test_solve_help_shows_defaults_and_what_is_required():
    r = wheelplan("solve", "--help")
    assert r.returncode == 0
    text = " ".join(r.stdout.split())
    assert "(default: lattice)" in text and "(default: 1.0)" in text  # the planner and the time limit
    assert "required unless --scen gives it" in text and "reeds-shepp; default 1)" in text


def test_the_picture_marks_each_cusp_where_the_gear_changes():
    from wheelplan.api.render import cusp_poses
    from wheelplan.steering import ReedsShepp

    for goal in ((0.0, 1.0, 0.0), (0.0, 0.3, 3.0), (-1.0, 0.2, 0.5), (2.0, 0.0, 0.0)):
        p = ReedsShepp(1.0).path((0.0, 0.0, 0.0), goal)
        marks = cusp_poses(p)
        moving = [s for s in p.segments if s.length > 0]
        flips = [b.start for a, b in zip(moving, moving[1:]) if a.direction != b.direction]
        assert marks == flips and len(marks) == p.cusps



def _descendants(pid: int) -> list[int]:
    out = []
    for p in os.listdir("/proc"):
        if p.isdigit():
            try:
                if int(open(f"/proc/{p}/stat").read().rsplit(")", 1)[1].split()[1]) == pid:
                    out += [int(p), *_descendants(int(p))]
            except (OSError, ValueError, IndexError):
                pass
    return out


def _running(pid: int) -> bool:
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_a_service_killed_with_sigkill_leaves_no_planning_process(tmp_path):
    import signal
    import socket

    import httpx

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    proc = subprocess.Popen(_command() + ["serve", "--port", str(port), "--db", str(tmp_path / "k.db"), "--example", LOT,
                                          "--log-level", "warning"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(1200):
            try:
                if httpx.get(url + "/readyz").json()["planning"] == "ready":
                    break
            except (httpx.HTTPError, ValueError):
                pass
            time.sleep(0.1)
        mid = httpx.get(url + "/v1/maps").json()["maps"][0]["id"]
        body = {"map_id": mid, "robot": {"model": "reeds-shepp", "turning_radius": 2.5}, "start": [1.8, 8, 0],
                "goal": [15.85, 1.5, 1.57], "time_limit": 30, "planner": "BITstar"}  # runs its whole limit
        assert httpx.post(url + "/v1/plans", json=body, headers={"Prefer": "respond-async"}).status_code == 202
        for _ in range(100):  # the zygote and the plan's fork
            kids = _descendants(proc.pid)
            if len(kids) >= 2:
                break
            time.sleep(0.1)
        assert len(kids) >= 2, kids
    finally:
        proc.kill()
        proc.wait()
    for _ in range(50):
        alive = [k for k in kids if _running(k)]
        if not alive:
            break
        time.sleep(0.1)
    for k in alive:
        os.kill(k, signal.SIGKILL)
    assert not alive, f"planning processes ran on after the service was killed: {alive}"


def test_socket_folders_of_dead_zygotes_are_swept(tmp_path, monkeypatch):
    import socket
    import tempfile

    from wheelplan.planner import pool_client

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    dead, live, starting = (tmp_path / f"wheelplan-{n}" for n in ("dead", "live", "starting"))
    for d in (dead, live, starting):
        d.mkdir()
    gone = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    gone.bind(str(dead / "zygote.sock"))
    gone.close()  # bound, then its process went: connections are refused
    listening = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listening.bind(str(live / "zygote.sock"))
    listening.listen(1)
    try:
        pool_client._sweep_stale_dirs()
        assert not dead.exists() and live.exists() and starting.exists()
    finally:
        listening.close()


@pytest.mark.parametrize("planner", ["lattice", "rrtconnect"])
def test_a_footprint_too_large_for_the_cells_is_one_line_and_exit_2(planner):
    r = wheelplan("solve", LOT, "--robot", "reeds-shepp", "--footprint", "box:60x60", "--start", "1.8,8.0,0",
                  "--goal", "15.85,1.5,90", "--degrees", "--planner", planner)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "too large for 0.1 m cells" in r.stderr

