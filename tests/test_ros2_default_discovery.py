"""ROS 2 discovery with no configuration, as a stock node has it, in private network namespaces.

Cyclone DDS's defaults multicast on the machine's interfaces, so this runs only inside
namespaces the test makes (``unshare --net``: loopback plus a veth pair with a multicast
route, its far end in a second namespace standing for another host on the subnet), never on
the machine's own interfaces. ``tests/ros2_netns_probe.py`` does the work and reports.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from losavoid.scenario import load_scenario

PROBE = Path(__file__).with_name("ros2_netns_probe.py")


def _can_unshare() -> bool:
    if os.geteuid() != 0 or not shutil.which("unshare") or not shutil.which("ip"):
        return False
    return subprocess.run(["unshare", "--net", "true"], capture_output=True).returncode == 0


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    if not _can_unshare():
        pytest.skip("needs root, unshare and ip (iproute2) for a private network namespace")
    out = tmp_path_factory.mktemp("netns")
    data = load_scenario("thesis-2").model_dump(mode="json")
    data["duration"] = 4.0
    (out / "short.yaml").write_text(json.dumps(data))
    env = {k: v for k, v in os.environ.items() if k != "LOSAVOID_ROS2_LOCALHOST"}
    res = subprocess.run(
        ["unshare", "--net", sys.executable, str(PROBE), "host", str(out)],
        capture_output=True,
        text=True,
        timeout=280,  # inside pytest-timeout's 300 s; the probe's own steps allow 120 s each
        env=env,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    return json.loads((out / "result.json").read_text())


TWIST = "geometry_msgs::msg::dds_::Twist_"
STAMPED = "geometry_msgs::msg::dds_::TwistStamped_"


def test_a_default_participant_discovers_sim_ros2_and_drives_it_with_both_twists(probe):
    r = probe["phase0"]
    assert r["sim_rc"] == 0, r["sim_out"]
    seen = r["seen"]
    assert {"pub rt/robot/pose", "pub rt/odom", "pub rt/tf", "pub rt/obstacle_0/pose"} <= set(seen)
    assert set(seen["sub rt/cmd_vel"]) >= {TWIST, STAMPED}
    # 1.5 s at 0.4 m/s each (less the start: the scenario clock starts with the first command)
    assert 0.4 < r["moved_twist"] < 0.65, r
    assert 0.45 < r["moved_stamped"] < 0.65, r
    assert r["summary"]["commands_stamped"] > 30
    assert r["summary"]["commands_received"] > r["summary"]["commands_stamped"] + 30


def test_the_subnet_default_exposes_the_topics_to_another_host(probe):
    # what docs/ros2.md warns about: another host on the subnet sees (and could drive) /cmd_vel
    assert "pub rt/robot/pose" in probe["phase0"]["remote"]
    assert "sub rt/cmd_vel" in probe["phase0"]["remote"]


SIM_ENDPOINTS = {
    "pub rt/robot/pose",
    "pub rt/obstacle_0/pose",
    "pub rt/odom",
    "pub rt/tf",
    "sub rt/losavoid/avoidance_active",
}


def test_localhost_keeps_it_off_the_other_interface_but_not_off_this_machine(probe):
    r = probe["phase1"]
    assert r["sim_rc"] == 0, r["sim_out"]
    # a ROS 2 node on this machine with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST finds it
    assert set(r["seen"]) >= SIM_ENDPOINTS and r["moved_twist"] > 0.4
    assert r["summary"]["commands_stamped"] > 30
    # the other host, told this one's address as a static peer, sees none of sim-ros2's
    # endpoints (it does see that local node's own: ROS 2's LOCALHOST range only turns
    # multicast off, its sockets stay reachable; --localhost binds the loopback interface)
    assert not SIM_ENDPOINTS & set(r["remote"]), r["remote"]
    assert "sub rt/robot/pose" in r["remote"]  # the local node: the remote host did listen
