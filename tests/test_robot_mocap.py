"""Pose sources: LSMC over real loopback UDP, replay from a log, NatNet and motioncapture edges."""

from __future__ import annotations

import math
import socket
import struct
import time

import pytest
from hypothesis import given
from hypothesis import strategies as st

from losavoid.robot import mocap_udp
from losavoid.robot.mocap import (
    PoseSourceError,
    UdpPoseSource,
    natnet_body_poses,
    open_pose_source,
    yaw_from_quaternion,
)


def _wait(pred, timeout=2.0):
    end = time.monotonic() + timeout
    while not pred() and time.monotonic() < end:
        time.sleep(0.01)
    return pred()


def test_udp_source_keeps_the_latest_pose_per_body():
    src = open_pose_source("udp://127.0.0.1:0")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        assert isinstance(src, UdpPoseSource)
        for k in range(3):
            bodies = (
                mocap_udp.Body("robot", True, 1.0 + k, 2.0, 0.0, 0.5),
                mocap_udp.Body("obstacle_0", k != 2, 5.0, 5.0),
            )
            tx.sendto(
                mocap_udp.encode(mocap_udp.MocapFrame(k, 10.0 + 0.01 * k, bodies)),
                src.sock.getsockname(),
            )
        assert _wait(lambda: src.frames == 3)
        robot = src.latest("robot")
        assert (robot.x, robot.yaw, robot.capture_time) == (3.0, 0.5, 10.02)
        assert robot.receive_time <= time.monotonic()
        assert src.latest("obstacle_0").valid is False  # the last frame marked it untracked
        assert src.latest("nobody") is None
        tx.sendto(b"LSMC junk", src.sock.getsockname())
        assert _wait(lambda: src.errors == 1)
        assert "length" in src.last_error
        assert src.latest("robot").x == 3.0  # a bad datagram changes nothing
    finally:
        tx.close()
        src.close()


def test_replay_source_plays_a_log_on_the_clock(tmp_path):
    from losavoid.robot.log import LogWriter
    from losavoid.robot.mocap import BodyPose
    from losavoid.scenario import load_scenario

    w = LogWriter(tmp_path / "log.mcap", load_scenario("thesis-2"))
    for k in range(5):
        w.pose(0.05 * k, [BodyPose("robot", 0.1 * k, 0.0, 0.0, 0.0, True, 0.05 * k, 0.0)])
    w.close()
    src = open_pose_source(f"replay://{tmp_path / 'log.mcap'}?speed=2")
    try:
        assert _wait(lambda: src.frames == 5)
        assert src.latest("robot").x == pytest.approx(0.4)
    finally:
        src.close()


@pytest.mark.parametrize(
    ("url", "message"),
    [
        ("ftp://x", "unknown scheme ftp"),
        ("udp://127.0.0.1:99999", "udp: bad port"),
        ("udp://127.0.0.1", "udp: bad port"),
        ("natnet://", "natnet: missing host"),
        ("natnet://127.0.0.1?multicast=2", "natnet: bad multicast"),
        ("natnet://127.0.0.1?colour=red", "natnet: unknown option 'colour'"),
        ("vicon://", "vicon: missing host"),
        ("vicon://10.0.0.1?timeout=-1", "vicon: bad timeout"),
        ("replay://", "replay: missing path"),
        ("replay:///no/such.mcap", "replay: cannot read /no/such.mcap"),
    ],
)
def test_bad_pose_urls(url, message):
    with pytest.raises(PoseSourceError) as err:
        open_pose_source(url)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_natnet_without_a_server_times_out_in_one_line():
    t0 = time.monotonic()
    with pytest.raises(PoseSourceError, match=r"no server answered within 0\.3 s"):
        open_pose_source("natnet://127.0.0.1?local=127.0.0.1&multicast=0&timeout=0.3")
    assert time.monotonic() - t0 < 5.0


def test_natnet_rigid_bodies_become_poses():
    """Raw NatNet 4.x rigid-body bytes through natnet's own parser, then into BodyPoses."""
    from natnet.data_frame import RigidBody
    from natnet.packet_buffer import PacketBuffer
    from natnet.version import Version

    yaw = 0.7
    q = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))  # NatNet order: x, y, z, w
    raw = struct.pack("<I3f4ffH", 3, 1.0, 2.0, 0.1, *q, 0.001, 0x01)
    rb = RigidBody.read_from_buffer(PacketBuffer(raw), Version(4, 1))

    class Frame:
        rigid_bodies = (rb,)
        suffix = None

    (pose,) = natnet_body_poses(Frame, {3: "robot"}, now=5.0)
    assert pose.name == "robot" and pose.valid
    assert (pose.x, pose.y) == pytest.approx((1.0, 2.0))
    assert pose.yaw == pytest.approx(yaw, abs=1e-6)
    untracked = struct.pack("<I3f4ffH", 4, 0, 0, 0, *q, 0.0, 0x00)
    Frame.rigid_bodies = (RigidBody.read_from_buffer(PacketBuffer(untracked), Version(4, 1)),)
    (p2,) = natnet_body_poses(Frame, {}, now=5.0)
    assert p2.name == "4" and not p2.valid


def test_motioncapture_connects_in_a_worker():
    """libmotioncapture's mock system: frames arrive through the worker thread."""
    src = open_pose_source("mock://?timeout=5")
    try:
        assert _wait(lambda: src.frames > 3)
        assert src.latest("robot") is None  # the mock has no bodies: the runtime would stop
    finally:
        src.close()


@given(st.floats(-math.pi + 1e-6, math.pi - 1e-6))
def test_yaw_from_quaternion_inverts_a_z_rotation(yaw):
    q = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    assert yaw_from_quaternion(*q) == pytest.approx(yaw, abs=1e-9)
