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
    # as the README's comments say.  The plan's last pass, via poses, goes on until it stops gaining or the limit
    # comes, which it does here, so the cost and the cusps depend on the machine's speed (on the development machine
    # 20.085 m with 1 cusp or 20.085 m with 3 at 10 s alone, 20.41 m with two suites at once, 20.44 m at 2 s, 20.52 m
    # at 1 s): what holds on any machine is that the plan is no dearer than the search's own and no cheaper than the
    # obstacle-free optimum; the 20.6 m holds on a machine ten times slower
    car, (start, goal) = scope["car"], ((1.8, 8.0, 0.0), (15.85, 1.5, 1.5708))
    free = car.steering.distance(start, goal)
    assert free <= result.path.cost <= min(20.6, result.stats.improvements[-1]["cost"])
    assert result.path.cusps in (1, 3)
    sim = scope["sim"]  # the "Following a plan" block
    assert 25.8 <= scope["traj"].duration <= 28.0  # 25.9 s with 1 cusp, 27.7 s with 3
    err = sim.tracking_error()["position"]
    # the initial offset (0.2, 0.1) at first; at the end millimetres, which vary with the plan (1.0 to 3.6 mm, and a
    # drift of 1.2 to 5.2 mm, over nine runs on one machine)
    assert round(err["max"], 3) == 0.224 and err["final"] * 1000 < 10
    assert sim.odometry_drift()["final"] * 1000 < 10
    assert sim.collision_free is False and round(sim.first_contact[0], 1) == 6.8
