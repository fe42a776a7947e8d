"""ROS 2 topics over Cyclone DDS on loopback: poses in, commands out, bad samples caught."""

from __future__ import annotations

import logging
import math
import os
import time

import pytest
from cyclonedds.core import Policy
from hypothesis import given
from hypothesis import strategies as st

from losavoid.robot import ros2_msgs as msgs
from losavoid.robot.mocap import BodyPose
from losavoid.robot.ros2 import (
    LOCALHOST_ENV,
    Ros2CommandSink,
    Ros2Error,
    Ros2Node,
    Ros2PoseSource,
    check_pose,
    domain_id_from_env,
    pose_topics,
)


@pytest.fixture(autouse=True)
def _loopback_dds(monkeypatch):
    """Cyclone DDS on loopback only (unicast to localhost, no multicast) for every test here."""
    monkeypatch.setenv(LOCALHOST_ENV, "1")


@pytest.fixture(scope="module")
def domain():
    """A domain id of this test process's own (runs in parallel do not hear each other)."""
    return 150 + os.getpid() % 80


@pytest.fixture(scope="module")
def nodes(domain):
    a, b = Ros2Node(domain, localhost=True), Ros2Node(domain, localhost=True)
    yield a, b
    a.close()
    b.close()


def wait_for(pred, timeout=5.0, every=None):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if every is not None:
            every()
        if pred():
            return True
        time.sleep(0.02)
    return False


def test_poses_and_odometry_arrive_with_their_yaw(nodes):
    pub_node, sub_node = nodes
    topics = {"robot": "/t1/robot/pose", "obstacle_0": "/t1/odom"}
    src = Ros2PoseSource(sub_node, topics, kind={"robot": "pose", "obstacle_0": "odom"})
    w_pose = pub_node.publisher("/t1/robot/pose", msgs.PoseStamped, msgs.sensor_qos())
    w_odom = pub_node.publisher("/t1/odom", msgs.Odometry, msgs.sensor_qos())

    def publish():
        w_pose.write(msgs.pose_stamped(1.0, 2.0, 0.5, 100.25, "world"))
        odom = msgs.Odometry(header=msgs.Header(stamp=msgs.stamp(7.0), frame_id="world"))
        odom.pose.pose = msgs.pose_stamped(5.0, 5.0, -1.0, 0.0, "world").pose
        w_odom.write(odom)

    assert wait_for(lambda: len(src.names()) == 2, every=publish), src.last_error
    r, o = src.latest("robot"), src.latest("obstacle_0")
    assert (r.x, r.y, r.valid) == (1.0, 2.0, True)
    assert r.yaw == pytest.approx(0.5) and r.capture_time == pytest.approx(100.25)
    assert (o.x, o.y, o.valid) == (5.0, 5.0, True) and o.yaw == pytest.approx(-1.0)
    assert abs(r.receive_time - time.monotonic()) < 5.0


@pytest.mark.parametrize(
    ("bad", "cause"),
    [
        (msgs.pose_stamped(math.nan, 0.0, 0.0, 1.0, "world"), "position.x is nan"),
        (msgs.pose_stamped(0.1, 0.0, 0.0, 1.0, "map"), "frame_id 'map', expected 'world'"),
        (msgs.pose_stamped(10.1, 0.0, 0.0, 1.0, "world"), "jumped 10.10 m"),
        (
            msgs.PoseStamped(
                header=msgs.Header(frame_id="world"),
                pose=msgs.Pose(orientation=msgs.Quaternion(w=0.0)),
            ),
            "not a rotation",
        ),
    ],
)
def test_malformed_poses_are_invalid_and_logged(nodes, bad, cause, caplog):
    pub_node, sub_node = nodes
    topic = "/t2/" + "".join(ch for ch in cause if ch.isalpha())[:12] + "/pose"
    src = Ros2PoseSource(sub_node, {"robot": topic}, max_jump=1.0)
    w = pub_node.publisher(topic, msgs.PoseStamped, msgs.default_qos())
    good = msgs.pose_stamped(0.0, 0.0, 0.0, 0.5, "world")
    assert wait_for(lambda: src.latest("robot") is not None, every=lambda: w.write(good))
    assert src.latest("robot").valid
    with caplog.at_level(logging.WARNING, logger="losavoid.ros2"):
        assert wait_for(lambda: not src.latest("robot").valid, every=lambda: w.write(bad)), (
            "the bad sample never arrived"
        )
        time.sleep(0.1)  # more copies of the same bad sample: still one log line
    lines = [r.getMessage() for r in caplog.records if r.name == "losavoid.ros2"]
    assert len(lines) == 1 and cause in lines[0] and topic in lines[0], lines
    assert cause in src.last_error
    # a good pose again, newer than the last good one, is usable again (the runtime has
    # stopped already; the source recovers); the same old stamp is not fresh
    newer = msgs.pose_stamped(0.0, 0.0, 0.0, 5.0, "world")
    assert wait_for(lambda: src.latest("robot").valid, every=lambda: w.write(newer))


def test_command_sink_twist_then_stop_then_silence(nodes):
    pub_node, sub_node = nodes
    got = []
    reader = sub_node.subscription("/t3/cmd_vel", msgs.Twist, msgs.default_qos())
    sink = Ros2CommandSink(pub_node, "/t3/cmd_vel")

    def drain():
        got.extend(reader.take(32))

    assert wait_for(
        lambda: any(g.linear.x == 0.4 for g in got), every=lambda: (sink.send(0.4, -0.3), drain())
    )
    assert got[-1].angular.z == pytest.approx(-0.3)
    assert not sink.send(math.nan, 0.0)
    sink.stop()
    assert not sink.send(0.5, 0.0)
    assert wait_for(lambda: (drain(), got[-1].linear.x == 0.0)[1])
    time.sleep(0.2)
    drain()
    tail = [(g.linear.x, g.angular.z) for g in got[-3:]]
    assert tail == [(0.0, 0.0)] * 3, "after stop: zero commands, then silence"
    assert sink.dropped == 2


def test_stamped_commands_carry_a_header(nodes):
    pub_node, sub_node = nodes
    reader = sub_node.subscription("/t4/cmd_vel", msgs.TwistStamped, msgs.default_qos())
    sink = Ros2CommandSink(pub_node, "/t4/cmd_vel", stamped=True, clock=lambda: 12.5)
    got = []
    assert wait_for(lambda: got, every=lambda: (sink.send(0.2, 0.1), got.extend(reader.take(8))))
    assert got[0].header.frame_id == "base_link"
    assert msgs.seconds(got[0].header.stamp) == 12.5 and got[0].twist.linear.x == 0.2


def test_settings_are_checked(monkeypatch, domain):
    monkeypatch.setenv("ROS_DOMAIN_ID", "7")
    assert domain_id_from_env() == 7
    monkeypatch.setenv("ROS_DOMAIN_ID", "x")
    with pytest.raises(Ros2Error, match="ROS_DOMAIN_ID"):
        domain_id_from_env()
    with pytest.raises(Ros2Error, match="domain_id: 300"):
        domain_id_from_env(300)
    with pytest.raises(Ros2Error, match="namespace"):
        Ros2Node(domain, namespace="robot1", localhost=True)
    assert pose_topics(2) == {
        "robot": "/robot/pose",
        "obstacle_0": "/obstacle_0/pose",
        "obstacle_1": "/obstacle_1/pose",
    }
    with pytest.raises(Ros2Error, match="obstacles: 1 topics given, the scenario has 2"):
        pose_topics(2, obstacle_topics=["/a"])


def test_a_closed_node_is_gone_from_the_domain(domain):
    a, b = Ros2Node(domain, localhost=True), Ros2Node(domain, localhost=True)
    reader = b.subscription("/t5/cmd_vel", msgs.Twist, msgs.default_qos())
    writer = a.publisher("/t5/cmd_vel", msgs.Twist, msgs.default_qos())
    assert wait_for(lambda: writer.get_matched_subscriptions(), timeout=5)
    b.close()
    assert wait_for(lambda: not writer.get_matched_subscriptions(), timeout=5)
    b.close()  # twice is fine
    a.close()
    del reader


FINITE = st.floats(-1e3, 1e3)
BAD = st.sampled_from([math.nan, math.inf, -math.inf])


@given(x=FINITE, y=FINITE, yaw=st.floats(-3.1, 3.1), step=st.floats(0, 0.99))
def test_check_pose_accepts_finite_poses_in_frame_within_the_jump(x, y, yaw, step):
    last = check_pose(msgs.pose_stamped(x, y, yaw, 1.0, "world"), "pose", "world", None, 1.0)
    assert last[-1] == ""
    prev = BodyPose("robot", x, y, 0.0, yaw, True, 1.0, 0.0)
    got = check_pose(msgs.pose_stamped(x + step, y, yaw, 2.0, "world"), "pose", "world", prev, 1.0)
    assert got[-1] == "" and got[3] == pytest.approx(yaw, abs=1e-9)


@given(field=st.sampled_from(["x", "y", "z", "qx", "qw"]), bad=BAD, odom=st.booleans())
def test_check_pose_names_the_non_finite_field(field, bad, odom):
    p = msgs.pose_stamped(1.0, 2.0, 0.3, 1.0, "world")
    if field.startswith("q"):
        setattr(p.pose.orientation, field[1], bad)
    else:
        setattr(p.pose.position, field, bad)
    sample = p
    if odom:
        sample = msgs.Odometry(header=p.header)
        sample.pose.pose = p.pose
    problem = check_pose(sample, "odom" if odom else "pose", "world", None, 1.0)[-1]
    where = f"orientation.{field[1]}" if field.startswith("q") else f"position.{field}"
    assert problem.startswith(where)


def _reliability(policy) -> str:
    """'Reliable' or 'BestEffort' (the best-effort policy is a singleton, reliable a class)."""
    return "BestEffort" if policy == Policy.Reliability.BestEffort else "Reliable"


def test_discovery_shows_ros2_names_types_and_qos(domain):
    """What another DDS participant (a ROS 2 node) discovers of sim-ros2 and robot --ros2."""
    from cyclonedds.builtin import (
        BuiltinDataReader,
        BuiltinTopicDcpsPublication,
        BuiltinTopicDcpsSubscription,
    )

    from losavoid.rig.sim_ros2 import SimRos2
    from losavoid.robot.ros2_robot import Ros2Settings, build_runtime
    from losavoid.robot.runtime import RuntimeConfig
    from losavoid.scenario import load_scenario

    spy = Ros2Node(domain, localhost=True)
    pubs = BuiltinDataReader(spy.participant, BuiltinTopicDcpsPublication)
    subs = BuiltinDataReader(spy.participant, BuiltinTopicDcpsSubscription)
    sc = load_scenario("thesis-2")
    sim_node = Ros2Node(domain, "/disc", localhost=True)
    sim = SimRos2(sc, sim_node, cmd_topic="cmd_vel", pose_topic="robot/pose", odom_topic="odom")
    settings = Ros2Settings(
        domain_id=domain,
        namespace="/disc",
        cmd_topic="cmd_vel",
        pose_topic="robot/pose",
        obstacle_topics=("/obstacle_0/pose",),
        localhost=True,
    )
    _runtime, robot_node, _poses = build_runtime(sc, RuntimeConfig(), settings)
    seen: dict[tuple[str, str], set] = {}

    def collect():
        for kind, reader in (("pub", pubs), ("sub", subs)):
            for e in reader.take(64):
                if e.topic_name.startswith("rt/"):
                    seen.setdefault((kind, e.topic_name), set()).add(
                        (
                            e.type_name,
                            _reliability(e.qos[Policy.Reliability]),
                            e.qos[Policy.Durability],
                            e.qos[Policy.DataRepresentation],
                        )
                    )

    twist, stamped = "geometry_msgs::msg::dds_::Twist_", "geometry_msgs::msg::dds_::TwistStamped_"
    want = {
        ("pub", "rt/disc/cmd_vel"): (twist, "Reliable"),
        ("sub", "rt/disc/cmd_vel"): ({twist, stamped}, "Reliable"),  # sim-ros2 takes both
        ("pub", "rt/tf"): ("tf2_msgs::msg::dds_::TFMessage_", "Reliable"),
        ("pub", "rt/disc/robot/pose"): ("geometry_msgs::msg::dds_::PoseStamped_", "BestEffort"),
        ("sub", "rt/disc/robot/pose"): ("geometry_msgs::msg::dds_::PoseStamped_", "BestEffort"),
        ("sub", "rt/obstacle_0/pose"): ("geometry_msgs::msg::dds_::PoseStamped_", "BestEffort"),
        ("pub", "rt/disc/odom"): ("nav_msgs::msg::dds_::Odometry_", "BestEffort"),
        ("pub", "rt/losavoid/avoidance_active"): ("std_msgs::msg::dds_::Bool_", "Reliable"),
    }
    assert wait_for(lambda: set(want) <= set(seen), every=collect), set(want) - set(seen)
    xcdr1 = Policy.DataRepresentation(use_cdrv0_representation=True)
    for key, (type_name, reliability) in want.items():
        types = type_name if isinstance(type_name, set) else {type_name}
        assert {(t, r) for t, r, _, _ in seen[key]} == {(t, reliability) for t in types}, key
        assert all(d == Policy.Durability.Volatile and rep == xcdr1 for _, _, d, rep in seen[key])
    sim.close()
    for n in (robot_node, sim_node, spy):
        n.close()
