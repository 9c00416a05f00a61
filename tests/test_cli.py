"""The wheelplan command line, run as a user runs it: a real subprocess of the installed console script."""

import json
import math
import shutil
import subprocess
import sys

import pytest

from conftest import pose_error


def wheelplan(*args):
    exe = shutil.which("wheelplan")
    cmd = [exe] if exe else [sys.executable, "-m", "api.cli"]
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
    (["steer", "--robot", "omni", "--omni", "mecanum", "--wheel-speed-max", "0", "--start", "0,0,0", "--goal", "1,1,0"], "u_max"),
    (["frobnicate"], "frobnicate"),
])
def test_bad_input_is_one_line_and_exit_2(args, needle):
    r = wheelplan(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr


def test_closed_pipe_is_not_a_traceback():
    exe = shutil.which("wheelplan")
    cmd = [exe] if exe else [sys.executable, "-m", "api.cli"]
    p = subprocess.Popen(cmd + ["demo"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # the reader is gone before the demo writes a byte (its imports alone take longer)
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 0 and "Traceback" not in err
