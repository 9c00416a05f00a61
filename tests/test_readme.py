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
    # as the README's comments say (the plan's last pass, via poses, goes on until it stops gaining or the limit
    # comes, which it does here, so the cost depends a little on the machine's speed: 20.116 - 20.241 m in nine runs)
    assert 20.1 <= result.path.cost <= 20.32 and result.path.cusps == 1
    sim = scope["sim"]  # the "Following a plan" block
    assert 25.9 <= scope["traj"].duration <= 26.2
    err = sim.tracking_error()["position"]
    # the initial offset (0.2, 0.1) at first; at the end millimetres, which vary with the plan (1.0 to 3.6 mm, and a
    # drift of 1.2 to 5.2 mm, over nine runs on one machine)
    assert round(err["max"], 3) == 0.224 and err["final"] * 1000 < 10
    assert sim.odometry_drift()["final"] * 1000 < 10
    assert sim.collision_free is False and round(sim.first_contact[0], 1) == 6.8
