"""Batch benchmarks: experiments checked, run locally and on a real Dask cluster, into OMPL's benchmark formats,
resumed after a kill, a crashing run recorded as such."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest
import yaml

from wheelplan.batch import ExperimentError, load_experiment, run_experiment

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LOT = os.path.join(ROOT, "examples", "parking_lot.yaml")
BIN = os.path.dirname(sys.executable)


def experiment(**changes) -> dict:
    doc = {"name": "lot-small", "time_limit": 0.5, "runs": 2,
           "maps": [{"file": LOT, "problems": 2},
                    {"file": LOT, "problems": [[[1.8, 8.0, 0.0], [15.85, 1.5, 1.5708]]]}],
           "robots": [{"name": "car", "model": "reeds-shepp", "turning_radius": 1.0,
                       "footprint": {"type": "box", "length": 1.0, "width": 0.6, "rear": 0.3}}],
           "planners": ["rrtconnect", {"name": "lattice-w2", "planner": "lattice", "heuristic_weight": 2.0}]}
    doc.update(changes)
    return doc


def write(tmp_path, doc, name="exp.yaml") -> str:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc))
    return str(path)


def runs_of(db: str) -> list[tuple]:
    c = sqlite3.connect(db)
    rows = c.execute("SELECT plannerConfigs.name, map, problem, seed, solved, round(cost, 9), status FROM runs "
                     "JOIN plannerConfigs ON runs.plannerid = plannerConfigs.id ORDER BY 1, 2, 3, 4").fetchall()
    c.close()
    return rows


BAD = [
    ({"colour": "red"}, "unknown key 'colour'"),
    ({"runs": 0}, "runs: must be an integer from 1"),
    ({"time_limit": -1}, "time_limit: must be a number"),
    ({"name": "a/b"}, "name: must be"),
    ({"maps": []}, "maps: must be a non-empty list"),
    ({"maps": [{"problems": 2}]}, "maps[0]: must be a mapping with 'file'"),
    ({"maps": [{"file": "nowhere.yaml", "problems": 2}]}, "no such file"),
    ({"maps": [{"file": LOT, "problems": 2, "cell_size": 0.5}]}, "cell_size"),
    ({"maps": [{"file": LOT}]}, "needs exactly one of 'problems'"),
    ({"maps": [{"file": LOT, "problems": [[[1, 2], [3, 4, 5]]]}]}, "problems[0][0]: must be a pose"),
    ({"maps": [{"file": LOT, "problems": 0}]}, "problems: must be an integer from 1"),
    ({"robots": [{"name": "t", "model": "tank"}]}, "robot model must be one of"),
    ({"robots": [{"name": "c", "model": "reeds-shepp", "turning_radius": -1}]}, "turning_radius"),
    ({"robots": [{"name": "c", "model": "dubins"}, {"name": "c", "model": "dubins"}]}, "names two robots"),
    ({"robots": [{"name": "c", "model": "dubins", "footprint": {"type": "box", "length": 1}}]}, "needs 'width'"),
    ({"planners": ["warp-drive"]}, "planners[0].planner: must be one of"),
    ({"planners": [{"planner": "lattice", "heuristic_weight": "big"}]}, "heuristic_weight: must be a number"),
    ({"planners": [{"planner": "lattice", "speed": 2}]}, "unknown key 'speed'"),
    ({"planners": [{"planner": "lattice", "heuristic_weight": 0.5}]}, "heuristic_weight"),
    ({"execution": {"runs": 0}}, "execution.runs: must be an integer from 1 to 100"),
    ({"execution": {"noise": {"wheel": 2}}}, "execution.noise.wheel: must be a number from 0 to 1"),
    ({"execution": {"noise": {"grip": 0.1}}}, "unknown key 'grip'"),
    ({"execution": 5}, "execution: must be a mapping"),
]


@pytest.mark.parametrize("change,needle", BAD, ids=[n for _, n in BAD])
def test_every_bad_experiment_key_gets_its_error(tmp_path, change, needle):
    path = write(tmp_path, experiment(**change))
    with pytest.raises(ExperimentError) as e:
        load_experiment(path)
    assert needle in str(e.value) and str(e.value).startswith(path)
    if change not in (BAD[0][0], BAD[7][0], BAD[15][0]):
        return  # the command line is checked on three of them: one line, exit 2, no traceback
    r = subprocess.run([os.path.join(BIN, "wheelplan"), "bench", path, "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_the_same_experiment_gives_the_same_problems_and_tasks(tmp_path):
    a, b = load_experiment(experiment()), load_experiment(write(tmp_path, experiment()))
    assert [m.problems for m in a.maps] == [m.problems for m in b.maps]
    assert [t["key"] for t in a.tasks()] == [t["key"] for t in b.tasks()]
    other = load_experiment(experiment(name="another"))
    assert other.maps[0].problems != a.maps[0].problems  # seeded by the experiment's name
    assert len(a.tasks()) == (2 + 1) * 1 * 2 * 2


def test_a_local_run_writes_ompl_s_database_and_logs_that_ompl_reads_back(tmp_path):
    out = tmp_path / "out"
    frame = run_experiment(experiment(), str(out), "local", workers=2)
    exp = load_experiment(experiment())
    assert len(frame) == len(exp.tasks()) == 12 and frame["solved"].all()
    # results.db has OMPL's schema, read by SQL
    c = sqlite3.connect(out / "results.db")
    tables = {r[0] for r in c.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    assert {"experiments", "plannerConfigs", "enums", "runs", "progress"} <= tables
    cols = {r[1] for r in c.execute("PRAGMA table_info(runs)")}
    assert {"time", "solved", "approximate_solution", "status", "solution_length", "solution_clearance",
            "solution_smoothness", "cost", "cusps", "map", "problem", "seed"} <= cols
    assert c.execute("SELECT name FROM experiments").fetchall() == [("lot-small-car",)]
    assert c.execute("SELECT description FROM enums WHERE name='status' AND value=0").fetchone() == ("exact",)
    # the anytime planner's plans on the way are progress rows, its best last
    prog = c.execute("SELECT runid, time, best_cost FROM progress ORDER BY runid, time").fetchall()
    assert prog and all(r[2] > 0 for r in prog)
    c.close()
    # the runs agree with runs.jsonl
    rows = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert len(rows) == 12 and len({r["key"] for r in rows}) == 12
    db_runs = runs_of(str(out / "results.db"))
    assert sorted((r["planner"], r["map"], r["problem"], r["seed"], int(r["solved"]), round(r["cost"], 9))
                  for r in rows) == sorted(x[:6] for x in db_runs)
    # OMPL's own console tool turns the log into a database with the same runs
    again = tmp_path / "again.db"
    r = subprocess.run([os.path.join(BIN, "ompl_benchmark_statistics"), str(out / "lot-small-car.log"), "-d",
                        str(again)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert runs_of(str(again)) == db_runs
    plots = os.listdir(out / "plots")
    assert "parking_lot_yaml-planners.png" in plots and "parking_lot_yaml-planners.svg" in plots
    assert "parking_lot_yaml-anytime.png" in plots


def test_a_crashing_run_is_recorded_as_a_crash_and_the_rest_complete(tmp_path):
    frame = run_experiment(experiment(runs=1), str(tmp_path / "out"), "local", workers=2, _fault="segfault:RRTConnect")
    crashed = frame[frame["planner"] == "RRTConnect"]
    assert (crashed["outcome"] == "crashed").all() and (crashed["attempts"] == 2).all()
    rest = frame[frame["planner"] != "RRTConnect"]
    assert len(rest) == 3 and rest["solved"].all()


def test_a_run_killed_halfway_resumes_to_the_full_count_with_no_duplicates(tmp_path):
    path = write(tmp_path, experiment(runs=3, time_limit=0.5))
    out = tmp_path / "out"
    proc = subprocess.Popen([os.path.join(BIN, "wheelplan"), "bench", path, "--out", str(out), "--workers", "1"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    journal = out / "runs.jsonl"
    for _ in range(2400):  # until four runs are in the journal (a budget of polls, not a clock)
        if journal.exists() and len(journal.read_text().splitlines()) >= 4:
            break
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(30)
    before = journal.read_text().splitlines()
    total = len(load_experiment(path).tasks())
    assert 4 <= len(before) < total
    r = subprocess.run([os.path.join(BIN, "wheelplan"), "bench", path, "--out", str(out), "--workers", "2"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    after = journal.read_text().splitlines()
    keys = [json.loads(line)["key"] for line in after]
    assert len(keys) == total == len(set(keys))
    assert after[:len(before) - 1] == before[:len(before) - 1]  # what was done stays (the last line may be cut)
    assert len(runs_of(str(out / "results.db"))) == total
    assert f"{total} runs" in r.stdout


def test_the_same_experiment_on_a_dask_cluster(tmp_path, dask_cluster):
    run_experiment(experiment(runs=1), str(tmp_path / "local"), "local")
    frame = run_experiment(experiment(runs=1), str(tmp_path / "out"), dask_cluster)
    assert len(frame) == 6 and frame["solved"].all(), frame[["key", "outcome", "reason"]].to_string()
    # the same runs everywhere: keys, problems and seeds
    def tasks(folder):
        rows = [json.loads(line) for line in (tmp_path / folder / "runs.jsonl").read_text().splitlines()]
        return sorted((r["key"], tuple(r["start"]), tuple(r["goal"]), r["seed"]) for r in rows)
    assert tasks("out") == tasks("local")
    assert len(runs_of(str(tmp_path / "out" / "results.db"))) == 6
    # a run that crashes: tried once more, then recorded as a crash, on a scheduler with Dask's defaults (which
    # would retry a run that killed its Dask worker three more times); the others complete, no worker lost
    crash = run_experiment(experiment(runs=1), str(tmp_path / "crash"), dask_cluster, _fault="segfault:RRTConnect")
    bad = crash[crash["planner"] == "RRTConnect"]
    assert (bad["outcome"] == "crashed").all() and (bad["attempts"] == 2).all()
    assert bad["reason"].str.contains("SIGSEGV").all()
    from distributed import Client

    with Client(dask_cluster, timeout=30) as c:
        assert len(c.scheduler_info()["workers"]) == 2
    assert crash[crash["planner"] != "RRTConnect"]["solved"].all(), crash[["planner", "outcome", "reason"]].to_string()


def test_the_shipped_example_experiment_reads():
    exp = load_experiment(os.path.join(ROOT, "examples", "experiment.yaml"))
    assert len(exp.tasks()) == 36 and set(exp.robots) == {"car", "dd"}
    assert exp.maps[1].problems == [((1.8, 8.0, 0.0), (15.85, 1.5, 1.5708))]


def test_each_solved_run_can_be_followed_in_the_simulation_and_the_summary_says_how_often_it_touched_nothing(
        tmp_path, capsys):
    from wheelplan.batch.outputs import print_summary, summary
    from wheelplan.execution import Noise, check_execution
    from wheelplan.maps.collision import CollisionWorld

    doc = experiment(runs=1, maps=[{"file": LOT, "problems": [[[1.8, 8.0, 0.0], [15.85, 1.5, 1.5708]]]}],
                     planners=[{"name": "lattice", "planner": "lattice", "max_iterations": 20000}],
                     execution={"runs": 3, "noise": {"wheel": 0.02, "slip": 0.01}})
    exp = load_experiment(write(tmp_path, doc))
    assert exp.execution.runs == 3 and exp.execution.noise == Noise(0.02, 0.01)
    frame = run_experiment(exp, str(tmp_path / "out"), keep_paths=True)
    (row,) = frame.to_dict("records")
    assert row["solved"] and row["execution_runs"] == 3 and 0 <= row["execution_free"] <= 3
    # the same check, made here on the run's own plan
    from wheelplan.api.documents import path_of

    robot = exp.robots["car"]
    again = check_execution(path_of(row["plan"]), robot.steering, CollisionWorld(exp.maps[0].map, robot.footprint), 3,
                            Noise(0.02, 0.01), seed=0)
    assert again.collision_free == row["execution_free"] and again.worst_clearance == row["execution_clearance"]
    (s,) = summary([row])
    assert s["execution_share"] == row["execution_free"] / 3
    from rich.console import Console

    print_summary([row], Console(width=250))
    assert "executed free" in capsys.readouterr().out
    assert (tmp_path / "out" / "plots" / "parking_lot_yaml-planners.png").exists()
