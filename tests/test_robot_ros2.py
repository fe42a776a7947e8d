"""`robot --ros2`: the runtime over ROS 2 topics. Stale or malformed poses stop the robot
(zero Twist, then silence) with one clear log line, never a crash."""

from __future__ import annotations

import logging
import math
import os
import threading
import time

import pytest

from losavoid.robot import ros2_msgs as msgs
from losavoid.robot.ros2 import Ros2Node
from losavoid.robot.ros2_robot import Ros2Settings, build_runtime
from losavoid.robot.runtime import RuntimeConfig
from losavoid.scenario import load_scenario

DOMAIN = 150 + (os.getpid() + 23) % 80
CONFIG = RuntimeConfig(rate=50.0, start_delay=0.2, wait_timeout=5.0, duration=30.0)
FAULT_AT = 1.0  # s after the publisher starts


def _robot_pose(t):
    return msgs.pose_stamped(0.01 * t, 0.01 * t, 0.785, time.time(), "world")


FAULTS = {
    "stale": (None, "pose"),  # the robot topic goes quiet
    "nan": (msgs.pose_stamped(math.nan, 0.0, 0.0, 1.0, "world"), "position.x is nan"),
    "frame": (msgs.pose_stamped(0.0, 0.0, 0.785, 1.0, "map"), "frame_id 'map'"),
    "jump": (msgs.pose_stamped(10.0, 0.0, 0.785, 1.0, "world"), "jumped 9.9"),
    # a publisher repeating one PoseStamped, and one whose stamps go backwards: valid poses
    # whose capture stamp does not advance, refused by the freshness check, so they age out
    "repeated": ("repeat", "repeated"),
    "backwards": ("backwards", "reordered"),
}


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_bad_pose_topic_stops_the_robot(fault, caplog):
    bad, cause = FAULTS[fault]
    sc = load_scenario("thesis-2")
    ns = f"/{fault}"  # a namespace per case: relative topics do not mix
    settings = Ros2Settings(
        domain_id=DOMAIN,
        namespace=ns,
        cmd_topic="cmd_vel",
        pose_topic="robot/pose",
        obstacle_topics=("obstacle_0/pose",),
    )
    runtime, node, poses = build_runtime(sc, CONFIG, settings)
    peer = Ros2Node(DOMAIN, ns)
    w_robot = peer.publisher("robot/pose", msgs.PoseStamped, msgs.sensor_qos())
    w_obs = peer.publisher("obstacle_0/pose", msgs.PoseStamped, msgs.sensor_qos())
    cmds = peer.subscription("cmd_vel", msgs.Twist, msgs.default_qos())
    got: list[tuple[float, float, float]] = []
    stop = threading.Event()

    def drain():
        got.extend((time.monotonic(), s.linear.x, s.angular.z) for s in cmds.take(64))

    def publish():
        t0 = time.monotonic()
        frozen = None
        while not stop.is_set():
            t = time.monotonic() - t0
            w_obs.write(msgs.pose_stamped(5.0, 5.0, 0.0, time.time(), "world"))
            if t < FAULT_AT:
                w_robot.write(_robot_pose(t))
            elif bad == "repeat":
                frozen = frozen or _robot_pose(t)
                w_robot.write(frozen)
            elif bad == "backwards":
                stamp = time.time() - 2.0 * (t - FAULT_AT) - 0.05
                w_robot.write(msgs.pose_stamped(0.01 * t, 0.01 * t, 0.785, stamp, "world"))
            elif bad is not None:
                w_robot.write(bad)
            drain()
            time.sleep(0.02)

    publisher = threading.Thread(target=publish)
    publisher.start()
    with caplog.at_level(logging.WARNING, logger="losavoid.ros2"):
        stats = runtime.run()  # never raises
    t_end = time.monotonic()
    time.sleep(0.4)
    stop.set()
    publisher.join()
    drain()
    poses.close()
    node.close()
    peer.close()

    assert stats.status == "estop", stats
    if fault == "stale":
        assert "robot pose" in stats.reason and "old" in stats.reason
    elif fault in ("repeated", "backwards"):
        assert "robot pose" in stats.reason and "old" in stats.reason
        assert cause in stats.reason, stats.reason  # one line naming the cause
    else:
        assert stats.reason == "robot pose invalid"
        lines = [r.getMessage() for r in caplog.records if r.name == "losavoid.ros2"]
        assert len(lines) == 1 and cause in lines[0], lines
        assert f"{ns}/robot/pose" in lines[0]  # the full topic name
    moving = [g for g in got if g[1] != 0.0]
    assert moving, "the robot was driven before the fault"
    assert got[-3:] and all(g[1:] == (0.0, 0.0) for g in got[-3:]), got[-5:]
    assert all(g[0] <= t_end + 0.1 for g in got), "nothing is sent after the stop"
    assert runtime.link.sink.dropped == 0 or runtime.link.sink.stopped
