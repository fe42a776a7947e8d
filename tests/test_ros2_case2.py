"""Two DDS participants on loopback: `losavoid sim-ros2` is the robot, `losavoid robot --ros2`
drives it through thesis case 2 over ROS 2 topics, the robot's pose from nav_msgs/Odometry in
frame `odom` (diff_drive_controller's default) brought into `world` by sim-ros2's /tf; the
separation matches the simulator's."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from losavoid.runs import run_scenario
from losavoid.scenario import load_scenario

DURATION = 16.0  # s: the robot is past the obstacle (closest at t = 13.6 s)


@pytest.fixture
def case2(tmp_path):
    data = load_scenario("thesis-2").model_dump(mode="json")
    data["duration"] = DURATION
    path = tmp_path / "case2.yaml"
    path.write_text(json.dumps(data))  # JSON is YAML
    return path


def test_case2_over_ros2_matches_the_simulator(case2, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "CYCLONEDDS_URI"} | {
        "LOSAVOID_ROS2_LOCALHOST": "1",  # --localhost for both: nothing leaves the host
        "ROS_DOMAIN_ID": str(100 + os.getpid() % 100),
        "MPLBACKEND": "Agg",
    }
    cli = [sys.executable, "-m", "losavoid.cli.app"]
    sim = subprocess.Popen(
        [*cli, "sim-ros2", "--scenario", str(case2), "--out", str(tmp_path / "sim")],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        # the robot gives up after 10 s without a pose: start it once the sim publishes (on a
        # loaded machine the sim's start-up alone can take longer than that)
        started = []
        while not any("waiting for" in line for line in started):
            line = sim.stdout.readline()
            assert line, "sim-ros2 ended before it published:\n" + "".join(started)
            started.append(line)
        robot = subprocess.run(
            [
                *cli,
                *("robot", "--scenario", str(case2), "--start-delay", "1"),
                *("--ros2", "ros2://localhost?kind=odom&pose=/odom"),
                *("--stats", str(tmp_path / "stats.json"), "--log", str(tmp_path / "log.mcap")),
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        # a robot that failed leaves the sim waiting for commands: say why the robot failed
        assert robot.returncode == 0, robot.stdout + robot.stderr
        sim_out, _ = sim.communicate(timeout=90)  # past the sim's own 60 s wait for commands
        sim_out = "".join(started) + sim_out
    finally:
        sim.kill()
    assert sim.returncode == 0, sim_out
    stats = json.loads((tmp_path / "stats.json").read_text())
    assert stats["status"] == "completed"
    summary = json.loads((tmp_path / "sim" / "summary.json").read_text())
    reference = run_scenario(load_scenario(str(case2))).summary
    assert set(reference) <= set(summary)
    print(
        f"min separation: ROS 2 {summary['min_distance']:.3f} m, engine "
        f"{reference['min_distance']:.3f} m"
    )
    assert summary["min_distance"] == pytest.approx(reference["min_distance"], rel=0.10)
    assert summary["safety_violation"] is False and summary["contact"] is False
    assert summary["avoidance_time"] == pytest.approx(reference["avoidance_time"], rel=0.2)
    assert summary["commands_received"] > 0.8 * DURATION * 50  # 50 Hz control
    assert (tmp_path / "log.mcap").stat().st_size > 0
