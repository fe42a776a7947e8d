"""Vision in the loop: `losavoid run --camera` renders, detects, filters and avoids, no range."""

from __future__ import annotations

import json
import math

import pandas as pd
import pytest
from typer.testing import CliRunner

from losavoid.cli.app import app
from losavoid.laws import supervisor as sup_mod
from losavoid.perception.config import CameraConfig
from losavoid.perception.loop import resize_obstacles, run_camera, size_law
from losavoid.scenario import scenario_from_dict

runner = CliRunner()

SCENARIO = {
    "name": "camera-line",
    "duration": 14.0,
    "dt": 0.02,
    "robot": {"start": {"x": 0.0, "y": 0.0, "heading": 0.0}, "speed": 0.5},
    "path": {"kind": "line", "start": {"x": 0.0, "y": 0.0}, "heading": 0.0},
    "avoidance": {"gain": 1.5, "detection_radius": 1.5},
    "safety_distance": 0.3,
    "obstacles": [{"start": {"x": 3.5, "y": 0.05}}],
}
SMALL = {"camera": {"width": 160, "height": 120, "fps": 15.0}, "faults": {"noise": 2.0}}


def _camera_scenario():
    sc, notes = resize_obstacles(scenario_from_dict(SCENARIO), 0.2)
    sc, more = size_law(sc)
    return sc, notes + more


def test_the_scenario_is_made_camera_ready_with_a_line_each():
    sc, notes = _camera_scenario()
    assert sc.obstacles[0].radius == 0.2
    assert sc.avoidance.method == "los-size" and sc.avoidance.diameter == pytest.approx(0.4)
    assert len(notes) == 2 and "radius" in notes[0] and "los-size" in notes[1]


def test_the_supervisor_never_reads_a_range_and_the_robot_keeps_clear(monkeypatch):
    ranges = []
    step = sup_mod.Supervisor.step

    def spy(self, pose, measurement, t, state):
        ranges.append(measurement.range)
        return step(self, pose, measurement, t, state)

    monkeypatch.setattr(sup_mod.Supervisor, "step", spy)
    sc, _ = _camera_scenario()
    run, _ = run_camera(sc, CameraConfig.model_validate(SMALL), seed=1)
    assert ranges and all(r == math.inf for r in ranges)
    s = run.summary
    assert s["camera_detections"] > 20
    assert run.trajectory["active"].any()  # the size trigger fired on what the camera saw
    assert s["min_distance"] > sc.safety_distance
    # where the estimator held a bearing, it was close to the truth
    traj = run.trajectory
    held = traj["camera_bearing"].notna()
    truth = (traj["lambda"] - traj["heading"] + math.pi) % (2 * math.pi) - math.pi
    err = (traj["camera_bearing"][held] - truth[held]).abs()
    assert err.median() < math.radians(1.0)


def test_without_detections_the_robot_runs_into_the_obstacle():
    # a detector looking for red cannot see the blue ball: nothing triggers, contact
    sc, _ = _camera_scenario()
    blind = CameraConfig.model_validate(
        {**SMALL, "detector": {"hsv_low": [0, 120, 60], "hsv_high": [10, 255, 255]}}
    )
    run, _ = run_camera(sc, blind, seed=1)
    assert run.summary["camera_detections"] == 0
    assert not run.trajectory["active"].any()
    assert run.summary["min_distance"] < 0.0


def test_run_camera_on_the_command_line(tmp_path):
    (tmp_path / "sc.yaml").write_text(json.dumps(SCENARIO))
    (tmp_path / "cam.yaml").write_text(json.dumps(SMALL))
    out = tmp_path / "out"
    res = runner.invoke(
        app,
        ["run", str(tmp_path / "sc.yaml"), "--camera", str(tmp_path / "cam.yaml"),
         "--out", str(out), "--mcap", str(tmp_path / "run.mcap")],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "los-size" in res.output and "safety distance kept" in res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["camera_frames"] > 100
    assert (out / "camera.png").stat().st_size > 10_000
    traj = pd.read_parquet(out / "trajectory.parquet")
    assert {"camera_seen", "camera_bearing", "camera_size", "pan"} <= set(traj.columns)
    from mcap.reader import make_reader

    with open(tmp_path / "run.mcap", "rb") as fh:
        topics = {c.topic for c in make_reader(fh).get_summary().channels.values()}
    assert {"/camera/image", "/camera/detection"} <= topics


def test_a_bad_camera_file_is_one_line_and_exit_2(tmp_path):
    (tmp_path / "cam.yaml").write_text("camera: {hfov_deg: 500}\n")
    res = runner.invoke(app, ["run", "thesis-2", "--camera", str(tmp_path / "cam.yaml"),
                              "--out", str(tmp_path / "o")])  # fmt: skip
    assert res.exit_code == 2
    assert "camera.hfov_deg" in res.output and "500" in res.output
    assert not (tmp_path / "o").exists()


def test_the_estimate_is_held_for_the_hold_time_then_dropped_and_follows_the_gyro():
    from losavoid.perception.estimator import ObstacleEstimator
    from losavoid.perception.imu import GyroModel

    est = ObstacleEstimator(GyroModel(noise_density=0.0), math.radians(0.2), hold=0.5)
    for _ in range(10):  # a static obstacle 0.3 rad left, seen at 10 Hz, robot still
        est.gyro(0.0, 0.1)
        est.detection(0.3, 0.2, t_capture=est.t)
    assert est.measurement().bearing == pytest.approx(0.3, abs=1e-3)
    for _ in range(4):  # lost while the robot turns left at 0.5 rad/s: the bearing falls
        est.gyro(0.5, 0.1)
    m = est.measurement()
    assert m.bearing == pytest.approx(0.3 - 0.2, abs=0.01) and m.size == 0.2
    est.gyro(0.5, 0.2)  # 0.6 s since seen > hold: nothing
    m = est.measurement()
    assert math.isnan(m.size) and m.range == math.inf


def test_the_camera_runs_world_replays_the_engine_bit_for_bit():
    from losavoid.perception.loop import make_world
    from losavoid.runs import run_scenario
    from losavoid.scenario import load_scenario

    data = load_scenario("thesis-3").model_dump(mode="json")
    data["duration"] = 10.0
    data["robot"]["tracking_error"] = {"speed": 0.05, "turn_rate": 0.1, "kind": "random"}
    data["obstacles"].append(
        {"start": {"x": 8.0, "y": 1.0}, "kind": "pursuit", "speed": 0.2, "radius": 0.2}
    )
    sc = scenario_from_dict(data)
    traj = run_scenario(sc, seed=3).trajectory
    world = make_world(sc, 3)
    for k in range(len(traj) - 1):
        world.step(traj["speed"][k], traj["turn_rate"][k], bool(traj["active"][k]))
    last = traj.iloc[-1]
    assert (world.x, world.y) == (last["x"], last["y"])
    assert (world.ox[1], world.oy[1]) == (last["obstacle1_x"], last["obstacle1_y"])
