"""ROS 2's discovery environment turned into Cyclone DDS settings as rcl and rmw_cyclonedds do,
and the command writer's matched-subscriber check before ARM."""

from __future__ import annotations

import logging
import os

import pytest

from losavoid.robot import ros2_msgs as msgs
from losavoid.robot.ros2 import (
    LOOPBACK_CONFIG,
    Ros2CommandSink,
    Ros2Node,
    discovery_config,
    discovery_settings,
)
from losavoid.robot.ros2_robot import NoSubscriberError, Ros2CommandLink

LOCAL = (
    "<CycloneDDS><Domain><General><AllowMulticast>false</AllowMulticast></General>"
    "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>"
    '<Peers><Peer address="localhost"/></Peers></Discovery></Domain></CycloneDDS>'
)


@pytest.mark.parametrize(
    ("env", "want"),
    [
        ({}, ""),  # SUBNET, ROS 2's default: Cyclone's own defaults, nothing added
        ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, ""),
        ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT"}, ""),
        ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}, LOCAL),
        ({"ROS_LOCALHOST_ONLY": "1", "ROS_STATIC_PEERS": "10.0.0.9"}, LOCAL),  # peers ignored
        ({"ROS_LOCALHOST_ONLY": "0"}, ""),
        ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "nearby"}, LOCAL),  # rcl: invalid -> localhost
        (
            {"ROS_STATIC_PEERS": "192.0.2.7;;robot.local"},
            "<CycloneDDS><Domain><Discovery><ParticipantIndex>auto</ParticipantIndex>"
            "<MaxAutoParticipantIndex>32</MaxAutoParticipantIndex><Peers>"
            '<Peer address="192.0.2.7"/><Peer address="robot.local"/></Peers>'
            "</Discovery></Domain></CycloneDDS>",
        ),
    ],
)
def test_discovery_config_is_what_rmw_cyclonedds_builds(env, want):
    assert discovery_config(env) == want


def test_off_range_has_a_private_tag_and_no_multicast():
    cfg = discovery_config({"ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF", "ROS_STATIC_PEERS": "x"})
    assert "<AllowMulticast>false</AllowMulticast>" in cfg
    assert f"<Tag>ros_discovery_off_{os.getpid()}</Tag>" in cfg and "Peer" not in cfg


def test_cyclonedds_uri_is_appended_and_localhost_comes_last():
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "CYCLONEDDS_URI": "file:///x.xml"}
    assert discovery_config(env) == LOCAL + ",file:///x.xml"
    assert discovery_config({}, localhost=True) == LOOPBACK_CONFIG
    assert discovery_config({"LOSAVOID_ROS2_LOCALHOST": "1"}).endswith(LOOPBACK_CONFIG)
    assert "127.0.0.1" in LOOPBACK_CONFIG and "<AllowMulticast>false" in LOOPBACK_CONFIG


def test_invalid_range_warns_as_rcl_does(caplog):
    with caplog.at_level(logging.WARNING, "losavoid.ros2"):
        assert discovery_settings({"ROS_AUTOMATIC_DISCOVERY_RANGE": "lan"}) == ("LOCALHOST", [])
    assert "assuming localhost only" in caplog.text


def test_arm_waits_for_a_subscriber_of_the_same_type():
    domain = 170 + os.getpid() % 50
    pc, robot = Ros2Node(domain), Ros2Node(domain)
    try:
        robot.subscription("/cmd_vel", msgs.Twist)  # a robot that takes Twist only
        stamped = Ros2CommandLink(Ros2CommandSink(pc, "/cmd_vel", stamped=True), match_timeout=1)
        with pytest.raises(NoSubscriberError, match=r"TwistStamped\).*drop --stamped"):
            stamped.arm()
        assert not stamped.armed
        other = Ros2Node(domain)
        plain = Ros2CommandLink(Ros2CommandSink(other, "/cmd_vel"), match_timeout=3)
        plain.arm()
        assert plain.armed
        other.close()
    finally:
        pc.close()
        robot.close()
