"""Keepout zones (maps.zones): a mask's keepout cells become obstacles, so the whole footprint keeps out of them,
from the library, the command line, HTTP and the batch experiment."""

from __future__ import annotations

import json
import os
import subprocess

import numpy as np
import pytest
import shapely
from PIL import Image
from test_cli import _command
from test_planner import LOT, SHARED, needs_shared
from test_service import upload_lot
from test_uploads import server  # noqa: F401  (the fixture: a real service with one worker)

from wheelplan import maps
from wheelplan.maps import Map
from wheelplan.maps.zones import with_keepout
from wheelplan.planner import Problem, Robot
from wheelplan.planner.pipeline import plan
from wheelplan.maps.footprint import Footprint

#: across the lot's lower aisle, which the diff drive's shortest plan from (2, 8) to (21, 6.5) takes
ZONE = (9.0, 4.8, 10.0, 7.6)
DD = Robot("diff-drive", {}, Footprint.circle(0.25))
START, GOAL = (2.0, 8.0, 0.0), (21.0, 6.5, 0.0)


def write_mask(folder, zone=ZONE, res=0.05, origin=(0.0, 0.0), size=(24.0, 16.0), name="keep", grey=0,
               header="occupied_thresh: 0.65\nfree_thresh: 0.25\n") -> str:
    """A map_server mask covering ``size`` m from ``origin``: ``grey`` over ``zone``, 254 elsewhere; by default a
    keepout mask (trinary: 0 kept out, 254 allowed)."""
    h, w = round(size[1] / res), round(size[0] / res)
    img = np.full((h, w), 254, np.uint8)
    x0, y0, x1, y1 = zone
    c0, c1 = round((x0 - origin[0]) / res), round((x1 - origin[0]) / res)
    r0, r1 = round((y0 - origin[1]) / res), round((y1 - origin[1]) / res)
    img[h - r1:h - r0, c0:c1] = grey  # the image's first row is the top
    Image.fromarray(img).save(os.path.join(folder, f"{name}.pgm"))
    path = os.path.join(folder, f"{name}.yaml")
    with open(path, "w") as f:
        f.write(f"image: {name}.pgm\nresolution: {res}\norigin: [{origin[0]}, {origin[1]}, 0]\nnegate: 0\n{header}")
    return path


def poses_clear_of(poses, zone, radius) -> bool:
    """Every disc of ``radius`` about the poses' positions keeps out of the rectangle ``zone`` (shapely)."""
    box = shapely.box(*zone)
    return bool((shapely.distance(box, shapely.points(np.asarray(poses)[:, :2])) >= radius - 1e-9).all())


def test_a_cell_becomes_an_obstacle_exactly_where_a_keepout_cell_overlaps_it(tmp_path):
    """A mask finer than the map and offset from it: brute force over the map's cells with shapely."""
    grid = Map.from_grid(np.zeros((30, 40), bool), 0.1, (1.0, 2.0))
    mask = maps.load(write_mask(str(tmp_path), zone=(1.73, 2.31, 2.58, 3.04), res=0.03, origin=(0.99, 1.98),
                                size=(4.2, 3.3)))
    got = with_keepout(grid, mask).occupied
    kept = shapely.union_all(shapely.box(*maps.rectangles(mask).T))
    want = np.zeros_like(got)
    for i in range(30):
        for j in range(40):
            cell = shapely.box(1.0 + 0.1 * j, 2.0 + 0.1 * i, 1.1 + 0.1 * j, 2.1 + 0.1 * i)
            want[i, j] = cell.intersection(kept).area > 1e-12
    assert want.any() and (got == want).all()
    poly = with_keepout(Map((1.0, 2.0, 5.0, 5.0), polygons=(shapely.box(4, 4, 4.5, 4.5),)), mask)
    assert shapely.union_all(list(poly.polygons)).difference(kept).area == pytest.approx(0.25)
    assert kept.difference(shapely.union_all(list(poly.polygons))).area < 1e-12
    with pytest.raises(maps.MapFormatError, match="a keepout mask is a grid"):
        with_keepout(grid, poly)


def test_the_plan_goes_round_a_zone_across_its_shortest_path_with_its_whole_footprint(tmp_path):
    free = plan(Problem(maps.load(LOT), DD, START, GOAL, time_limit=5, max_iterations=20000))
    assert free.status == "exact" and not poses_clear_of(free.path.sample(0.005), ZONE, 0.25)
    m = maps.load(LOT, keepout=write_mask(str(tmp_path)))
    kept = plan(Problem(m, DD, START, GOAL, time_limit=5, max_iterations=20000))
    assert kept.status == "exact" and poses_clear_of(kept.path.sample(0.005), ZONE, 0.25)
    assert kept.path.cost > free.path.cost


def test_solve_takes_a_keepout_mask(tmp_path):
    out = tmp_path / "plan.json"
    r = subprocess.run(_command() + ["solve", LOT, "--keepout", write_mask(str(tmp_path)), "--robot", "diff-drive",
                                     "--footprint", "circle:0.25", "--start", "2,8,0", "--goal", "21,6.5,0",
                                     "--time-limit", "5", "--max-iterations", "20000", "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert poses_clear_of(json.loads(out.read_text())["poses"], ZONE, 0.25 - 0.005)  # poses every 5 cm
    bad = subprocess.run(_command() + ["solve", LOT, "--keepout", str(tmp_path / "none.yaml"), "--robot",
                                       "diff-drive", "--start", "2,8,0", "--goal", "21,6.5,0"],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "none.yaml" in bad.stderr and "Traceback" not in bad.stderr


def test_an_upload_takes_its_keepout_mask_and_reads_no_other_file(server, tmp_path):  # noqa: F811
    path = write_mask(str(tmp_path))
    with server.client() as c:
        plain = upload_lot(c).json()
        files = [("file", ("parking_lot.yaml", open(LOT, "rb"))),
                 ("file", ("parking_lot.pgm", open(LOT.replace(".yaml", ".pgm"), "rb"))),
                 ("keepout", ("keep.yaml", open(path, "rb"))), ("keepout", ("keep.pgm", open(path[:-4] + "pgm", "rb")))]
        r = c.post("/v1/maps", files=files)
        assert r.status_code == 201, r.text
        added = r.json()["occupied_cells"] - plain["occupied_cells"]
        assert added == 10 * 28 - int(maps.load(LOT).occupied[48:76, 90:100].sum())  # the zone's free cells
        req = {"map_id": r.json()["id"], "robot": {"model": "diff-drive", "footprint": {"type": "circle", "radius": 0.25}},
               "start": list(START), "goal": list(GOAL), "time_limit": 5, "max_iterations": 20000, "step": 0.005}
        doc = c.post("/v1/plans", json=req).json()
        assert doc["status"] == "exact" and poses_clear_of(doc["poses"], ZONE, 0.25)
        # a mask naming an image that did not come with it is refused, as a map is
        r = c.post("/v1/maps", files=files[:2] + [("keepout", ("keep.yaml", open(path, "rb")))])
        assert r.status_code == 422 and "keep.pgm" in r.json()["detail"] and r.json()["field"] == "file"


def test_a_batch_map_entry_takes_keepout_and_speed_masks_beside_the_experiment(tmp_path):
    from wheelplan.batch import ExperimentError, load_experiment

    write_mask(str(tmp_path))
    exp = load_experiment({"name": "keep", "maps": [{"file": LOT, "keepout": str(tmp_path / "keep.yaml"),
                                                     "problems": [[list(START), list(GOAL)]]}],
                           "robots": [{"name": "dd", "model": "diff-drive",
                                       "footprint": {"type": "circle", "radius": 0.25}}], "planners": ["lattice"]})
    assert exp.maps[0].map.occupied[48:76, 90:100].all() and exp.maps[0].speed_zones is None
    write_speed_mask(str(tmp_path))
    doc = {"name": "slow", "maps": [{"file": LOT, "speed_zones": "speed.yaml", "problems": [[list(START), list(GOAL)]]}],
           "robots": [{"name": "dd", "model": "diff-drive", "footprint": {"type": "circle", "radius": 0.25}}],
           "planners": [{"planner": "lattice", "max_iterations": 20000}], "execution": {"runs": 1}}
    (tmp_path / "slow.yaml").write_text(json.dumps(doc))  # JSON is YAML
    exp = load_experiment(tmp_path / "slow.yaml")
    assert exp.maps[0].speed_zones.levels == [0.4]
    from wheelplan.batch import run_experiment

    (row,) = run_experiment(exp).to_dict("records")
    assert row["solved"] and row["execution_runs"] == 1  # followed (that the zones slow it: the time scaling's test)
    with pytest.raises(ExperimentError, match="speed_zones: .*mode scale or raw"):
        load_experiment({**doc, "maps": [{**doc["maps"][0], "speed_zones": LOT}]})


@needs_shared
def test_nav2_s_depot_keepout_mask_is_kept_out_of():
    depot = os.path.join(SHARED, "ros", "depot.yaml")
    mask = maps.load(os.path.join(SHARED, "ros", "depot_keepout.yaml"))
    m = maps.load(depot, keepout=os.path.join(SHARED, "ros", "depot_keepout.yaml"))
    base = maps.load(depot)
    assert mask.shape == base.shape and mask.occupied.any()
    assert (m.occupied == (base.occupied | mask.occupied)).all()  # the same grid: the union of the cells


def write_speed_mask(folder) -> str:
    """A map_server speed mask in mode scale (free 0, occupied 1): grey 153 over x 9 - 12 m, 254 (no limit)
    elsewhere; 153 reads as 99 * (255 - 153) / 255 = 39.6, so 40 %."""
    return write_mask(folder, zone=(9.0, 0.0, 12.0, 16.0), name="speed", grey=153,
                      header="mode: scale\noccupied_thresh: 1.0\nfree_thresh: 0.0\n")


@pytest.mark.parametrize("footprint", [Footprint.circle(0.25), Footprint.box(0.6, 0.4)], ids=["disc", "box"])
@pytest.mark.parametrize("scaling", [{}, {"accel": 0.5}], ids=["no ramps", "ramps"])
def test_no_trajectory_sample_is_faster_than_a_zone_allows_while_the_footprint_touches_it(tmp_path, footprint,
                                                                                           scaling):
    from wheelplan.execution import TimeScaling, time_scale
    from wheelplan.maps.zones import load_speed_mask

    zones = load_speed_mask(write_speed_mask(str(tmp_path)))
    assert zones.levels == [0.4]
    robot = Robot("diff-drive", {}, footprint)
    path = plan(Problem(maps.load(LOT), robot, START, GOAL, time_limit=5, max_iterations=20000)).path
    free = time_scale(path, robot.steering, TimeScaling(**scaling))
    kept = time_scale(path, robot.steering, TimeScaling(**scaling), zones, footprint)
    s = kept.sample(200.0)
    speed = np.hypot(s["twists"][:, 0], s["twists"][:, 1])
    # the footprint at each sample, exactly (shapely), against the zone's rectangle
    shape = np.asarray(footprint.shape.exterior.coords)
    c, sn = np.cos(s["poses"][:, 2])[:, None], np.sin(s["poses"][:, 2])[:, None]
    xs = s["poses"][:, 0:1] + c * shape[:, 0] - sn * shape[:, 1]
    ys = s["poses"][:, 1:2] + sn * shape[:, 0] + c * shape[:, 1]
    touching = shapely.intersects(shapely.box(9.0, 0.0, 12.0, 16.0), shapely.polygons(np.stack([xs, ys], -1)))
    assert touching.any() and (~touching).any()
    assert speed[touching].max() <= 0.4 * 0.5 + 1e-9  # 40 % of v_max 0.5 m/s
    assert speed[~touching].max() > 0.4 * 0.5  # the zone slows only where it is
    assert kept.duration > free.duration and kept.pose_at(kept.duration) == pytest.approx(free.pose_at(free.duration))


def test_solve_and_simulate_take_a_speed_mask(tmp_path):
    mask = write_speed_mask(str(tmp_path))
    out = tmp_path / "plan.json"
    r = subprocess.run(_command() + ["solve", LOT, "--robot", "diff-drive", "--footprint", "circle:0.25", "--start",
                                     "2,8,0", "--goal", "21,6.5,0", "--time-limit", "5", "--max-iterations", "20000",
                                     "--trajectory-rate", "50", "--speed-zones", mask, "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    tr = json.loads(out.read_text())["trajectory"]
    poses, speed = np.array(tr["poses"]), np.hypot(*np.array(tr["controls"])[:, :2].T)
    near = shapely.distance(shapely.box(9.0, 0.0, 12.0, 16.0), shapely.points(poses[:, :2])) <= 0.25
    assert near.any() and speed[near].max() <= 0.2 + 1e-9
    sim = subprocess.run(_command() + ["simulate", str(out), "--map", LOT, "--speed-zones", mask, "--out",
                                       str(tmp_path / "sim.json")], capture_output=True, text=True, timeout=300)
    assert sim.returncode in (0, 1), sim.stderr
    doc = json.loads((tmp_path / "sim.json").read_text())
    assert doc["trajectory_duration"] == pytest.approx(tr["duration"])
    bad = subprocess.run(_command() + ["solve", LOT, "--robot", "diff-drive", "--start", "2,8,0", "--goal",
                                       "21,6.5,0", "--speed-zones", LOT], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "mode scale or raw" in bad.stderr and "Traceback" not in bad.stderr


@needs_shared
def test_nav2_s_depot_speed_mask_reads_as_map_server_gives_its_values():
    from wheelplan.maps.zones import load_speed_mask

    zones = load_speed_mask(os.path.join(SHARED, "ros", "depot_speed.yaml"))
    grey = np.asarray(Image.open(os.path.join(SHARED, "ros", "depot_speed.pgm"))).astype(float)
    p = (255.0 - grey) / 255.0  # negate 0; the YAML's thresholds are occupied 1.0, free 0.0
    want = np.where(p > 1.0, 100, np.where(p < 0.0, 0, np.rint(99.0 * p)))
    assert (zones.percent == np.flipud(want)).all()
    assert zones.levels == sorted({v / 100.0 for v in np.unique(want) if 0 < v < 100})


def test_an_upload_takes_its_speed_mask_and_its_plans_and_simulations_keep_to_it(server, tmp_path):  # noqa: F811
    mask = write_speed_mask(str(tmp_path))
    lot = [("file", ("parking_lot.yaml", open(LOT, "rb"))),
           ("file", ("parking_lot.pgm", open(LOT.replace(".yaml", ".pgm"), "rb")))]
    with server.client() as c:
        r = c.post("/v1/maps", files=lot + [("speed_zones", ("speed.yaml", open(mask, "rb"))),
                                            ("speed_zones", ("speed.pgm", open(mask[:-4] + "pgm", "rb")))])
        assert r.status_code == 201 and r.json()["speed_zones"] == [0.4], r.text
        req = {"map_id": r.json()["id"], "robot": {"model": "diff-drive", "footprint": {"type": "circle", "radius": 0.25}},
               "start": list(START), "goal": list(GOAL), "time_limit": 5, "max_iterations": 20000,
               "trajectory": {"rate": 50}, "check_execution": {"runs": 1}}
        doc = c.post("/v1/plans", json=req).json()
        assert doc["status"] == "exact" and doc["stats"]["execution"]["runs"] == 1
        tr = doc["trajectory"]
        poses, speed = np.array(tr["poses"]), np.hypot(*np.array(tr["controls"])[:, :2].T)
        near = shapely.distance(shapely.box(9.0, 0.0, 12.0, 16.0), shapely.points(poses[:, :2])) <= 0.25
        assert near.any() and speed[near].max() <= 0.2 + 1e-9 and speed[~near].max() > 0.2
        sim = c.post(f"/v1/plans/{doc['id']}/simulate", json={}).json()
        assert sim["trajectory_duration"] == pytest.approx(tr["duration"])  # the same zoned trajectory
        # a mask naming an image that did not come with it is refused, as a map is
        r = c.post("/v1/maps", files=lot + [("speed_zones", ("speed.yaml", open(mask, "rb")))])
        assert r.status_code == 422 and "speed.pgm" in r.json()["detail"], r.text
        r = c.post("/v1/maps", files=lot + [("speed_zones", ("parking_lot.yaml", open(LOT, "rb")))])
        assert r.status_code == 422 and r.json()["field"] == "speed_zones"  # two parts of one name
