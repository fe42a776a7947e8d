"""sim-ros2 as a ROS 2 robot: a Twist publisher drives it, poses and odometry come back."""

from __future__ import annotations

import math
import os
import threading
import time

import pytest

from losavoid.foxglove.scene import TOPIC_STATE, SceneLog
from losavoid.rig.sim_ros2 import SimRos2
from losavoid.robot import ros2_msgs as msgs
from losavoid.robot.ros2 import ACTIVE_TOPIC, LOCALHOST_ENV, Ros2Node
from losavoid.scenario import load_scenario


@pytest.fixture(autouse=True)
def _loopback_dds(monkeypatch):
    """Cyclone DDS on loopback only (unicast to localhost, no multicast) for every test here."""
    monkeypatch.setenv(LOCALHOST_ENV, "1")


def test_sim_ros2_drives_on_twist_and_publishes_poses(tmp_path):
    domain = 150 + (os.getpid() + 7) % 80
    sc = load_scenario("thesis-2").model_copy(update={"duration": 1.5})
    sim_node, ctl = Ros2Node(domain, localhost=True), Ros2Node(domain, localhost=True)
    sim = SimRos2(sc, sim_node, rate=50.0)
    scene = SceneLog(sc, tmp_path / "sim.mcap")
    poses = ctl.subscription("/robot/pose", msgs.PoseStamped, msgs.sensor_qos())
    obstacle = ctl.subscription("/obstacle_0/pose", msgs.PoseStamped, msgs.sensor_qos())
    odom = ctl.subscription("/odom", msgs.Odometry, msgs.sensor_qos())
    cmd = ctl.publisher("/cmd_vel", msgs.Twist)
    active = ctl.publisher(ACTIVE_TOPIC, msgs.Bool)
    result = {}
    runner = threading.Thread(target=lambda: result.update(sim.run(wait_timeout=10, scene=scene)))
    runner.start()
    got_pose, got_obstacle, got_odom = [], [], []
    start = time.monotonic()
    while runner.is_alive() and time.monotonic() - start < 20:
        cmd.write(msgs.twist(0.4, 0.0))  # straight on at 0.4 m/s along the start heading
        active.write(msgs.Bool(data=True))
        got_pose += poses.take(64)
        got_obstacle += obstacle.take(64)
        got_odom += odom.take(64)
        time.sleep(0.02)
    runner.join(timeout=5)
    got_pose += poses.take(64)
    got_odom += odom.take(64)
    sim_node.close()
    ctl.close()
    scene.close()
    assert result, "the simulation did not finish"
    # the world at every publish tick (50 Hz over 1.5 s), in Foxglove's channels
    assert 60 <= scene.counts[TOPIC_STATE] <= 80
    assert scene.counts[TOPIC_STATE] == scene.counts["/scene/robot"] == scene.counts["/tf"]
    assert (tmp_path / "sim.mcap").exists()
    assert result["commands_received"] > 10
    # 1.5 s at 0.4 m/s from (0, 0) along 45 degrees
    last = got_pose[-1]
    assert last.header.frame_id == "world"
    assert last.pose.position.x == pytest.approx(0.6 / math.sqrt(2), abs=0.03)
    assert msgs.quaternion_yaw(last.pose.orientation) == pytest.approx(0.785398, abs=1e-6)
    assert got_obstacle and got_obstacle[-1].pose.position.x == 5.0
    assert got_odom[-1].child_frame_id == "base_link"
    assert got_odom[-1].twist.twist.linear.x == pytest.approx(0.4)
    # summary: the keys of `losavoid run`; separation from (5, 5) after ~0.6 m
    assert result["min_distance"] == pytest.approx(math.hypot(5, 5) - 0.6, abs=0.03)
    assert result["avoidance_time"] == pytest.approx(1.5, abs=0.1)  # Bool said active
    assert result["safety_violation"] is False and result["contact"] is False
    partial = sim.partial_summary()  # what Ctrl-C writes: the same metrics, and when it stopped
    assert partial["interrupted_at"] == pytest.approx(1.5)
    assert partial["min_distance"] == result["min_distance"]
