"""The README's Python quick starts run as written, on the files the project ships, and give what they say."""

import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_the_readme_python_blocks_run_and_plan_as_they_say(monkeypatch):
    text = open(os.path.join(ROOT, "README.md")).read()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 2
    monkeypatch.chdir(ROOT)
    scope: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), scope)
    result = scope["result"]
    assert result.status == "exact", result.reason
    assert round(result.path.cost, 2) == 20.31 and result.path.cusps == 1  # as the README's comment says
    sim = scope["sim"]  # the "Following a plan" block
    assert round(scope["traj"].duration, 2) == 26.17
    err = sim.tracking_error()["position"]
    assert round(err["max"], 3) == 0.224 and round(err["final"] * 1000) == 3
    assert round(sim.odometry_drift()["final"] * 1000) == 3
    assert sim.collision_free is False and round(sim.first_contact[0], 1) == 6.8
