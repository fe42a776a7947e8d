"""The runtime loop against a fake robot over a real pty and loopback UDP."""

from __future__ import annotations

import math

import pytest

from losavoid.robot import protocol
from losavoid.robot.links import open_link
from losavoid.robot.log import LogWriter, read_log
from losavoid.robot.mocap import UdpPoseSource
from losavoid.robot.runtime import CommandLink, RefusedError, Runtime, RuntimeConfig, measure
from losavoid.scenario import load_scenario
from robot_fakes import FakeRobot

KEY = bytes(range(32))


def _rig(tmp_path, config, key=KEY, log=True, **robot):
    sc = load_scenario("thesis-2")
    poses = UdpPoseSource("127.0.0.1", 0)
    fake = FakeRobot(poses.port, start=(0.0, 0.0, math.pi / 4), key=key, **robot)
    link = CommandLink(open_link(f"serial://{fake.device}"), key)
    writer = LogWriter(tmp_path / "log.mcap", sc) if log else None
    rt = Runtime(sc, poses, link, config, log=writer)
    return rt, fake, poses, link, writer


def _close(fake, poses, link, writer):
    link.link.close()
    poses.close()
    fake.close()
    if writer is not None:
        writer.close()


def test_runtime_arms_after_the_delay_then_drives_and_logs(tmp_path):
    cfg = RuntimeConfig(rate=50, start_delay=0.3, duration=1.0)
    rt, fake, *rest = _rig(tmp_path, cfg)
    try:
        stats = rt.run()
    finally:
        _close(fake, *rest)
    assert stats.status == "completed", stats.reason
    kinds = [type(f.message).__name__ for f in fake.frames]
    first_cmd = kinds.index("CmdVel")
    assert "Arm" in kinds[:first_cmd]  # no motion before ARM
    assert kinds[-1] == "Estop"  # the run ends latched
    assert kinds.count("CmdVel") >= 40  # ~50 Hz for 1 s
    assert 0.3 < math.hypot(fake.x, fake.y) < 0.8  # about 0.5 m/s for 1 s
    assert fake.receiver.counts["tag"] == 0
    log = read_log(tmp_path / "log.mcap")
    assert not log.truncated
    assert log.scenario().name == "thesis-2"
    assert len(log.commands) == kinds.count("CmdVel") - 1  # the final zero command is not logged
    assert log.telem and log.poses and log.measurements
    assert [e["kind"] for e in log.events][:4] == ["start", "ready", "arm", "armed"]
    figs = stats.figures(50)
    assert figs["latency_p50"] < 0.1 and figs["jitter_p50"] < 0.01


def test_stale_poses_stop_the_robot(tmp_path):
    cfg = RuntimeConfig(rate=50, start_delay=0.2, duration=5.0, max_pose_age=0.1)
    rt, fake, *rest = _rig(tmp_path, cfg, log=False)
    import threading

    threading.Timer(0.8, lambda: setattr(fake, "mocap", False)).start()
    try:
        stats = rt.run()
    finally:
        _close(fake, *rest)
    assert stats.status == "estop"
    assert "robot pose" in stats.reason and "old" in stats.reason
    assert stats.t_end < 2.0
    assert type(fake.frames[-1].message).__name__ == "Estop"


def test_lost_telemetry_is_a_fault(tmp_path):
    cfg = RuntimeConfig(rate=50, start_delay=0.2, duration=5.0, telem_timeout=0.2)
    rt, fake, *rest = _rig(tmp_path, cfg, log=False)
    import threading

    threading.Timer(0.8, lambda: setattr(fake, "telem", False)).start()
    try:
        stats = rt.run()
    finally:
        _close(fake, *rest)
    assert stats.status == "estop" and "no telemetry" in stats.reason


def test_wrong_key_never_arms(tmp_path):
    """The firmware rejects every frame signed with another key: the runtime gives up, e-stopped."""
    cfg = RuntimeConfig(rate=50, start_delay=0.1, duration=5.0, arm_timeout=0.3, wait_timeout=1.0)
    rt, fake, poses, link, writer = _rig(tmp_path, cfg, log=False)
    link.sender.key = bytes(32)
    link.receiver.key = bytes(32)
    try:
        stats = rt.run()
    finally:
        _close(fake, poses, link, writer)
    assert stats.status == "estop"
    assert stats.reason == "no telemetry from the firmware"  # its TELEM fails our tag check too
    assert fake.frames == []
    assert link.receiver.counts["tag"] > 5  # the robot's TELEM, under another key
    assert link.sent["no session"] > 5  # nothing sent without the firmware's session


def test_motion_before_arm_is_refused():
    sent: list[bytes] = []

    class Sink:
        def send(self, data):
            sent.append(data)

    link = CommandLink(Sink(), None)
    link.receiver.session = 99  # as after the firmware's first TELEM
    with pytest.raises(RefusedError):
        link.cmd_vel(0.5, 0.0, 0.2)
    assert sent == [] and link.sent["refused"] == 1
    link.arm()
    link.cmd_vel(0.5, 0.0, 0.2)
    link.estop()
    with pytest.raises(RefusedError):
        link.cmd_vel(0.5, 0.0, 0.2)
    rx = protocol.Receiver(direction=protocol.Direction.TO_ROBOT, session=99)
    kinds = [type(f.message).__name__ for f in rx.feed(b"".join(sent))]
    assert kinds == ["Arm", "CmdVel", "Estop", "Estop", "Estop"]


def test_measure_bearing_convention():
    """An obstacle dead ahead has bearing 0; one on the left (CCW) a positive bearing."""
    from losavoid.robot.mocap import BodyPose

    robot = BodyPose("robot", 0.0, 0.0, 0.0, math.pi / 2, True, 0.0, 0.0)
    ahead = BodyPose("obstacle_0", 0.0, 2.0, 0.0, 0.0, True, 0.0, 0.0)
    left = BodyPose("obstacle_0", -2.0, 0.0, 0.0, 0.0, True, 0.0, 0.0)
    m = measure(robot, [(ahead, 0.5)])
    assert m["bearing"] == pytest.approx(0.0) and m["range"] == pytest.approx(1.5)
    assert measure(robot, [(left, 0.0)])["bearing"] == pytest.approx(math.pi / 2)
    assert measure(robot, [])["range"] == math.inf


def test_replay_reproduces_every_logged_command_and_draws(tmp_path):
    from typer.testing import CliRunner

    from losavoid.cli.app import app

    cfg = RuntimeConfig(rate=50, start_delay=0.2, duration=1.0)
    rt, fake, *rest = _rig(tmp_path, cfg)
    try:
        assert rt.run().status == "completed"
    finally:
        _close(fake, *rest)
    res = CliRunner().invoke(app, ["replay", str(tmp_path / "log.mcap"), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    n = len(read_log(tmp_path / "log.mcap").commands)
    assert f"{n}/{n} commands reproduced" in res.output
    assert (tmp_path / "run.png").stat().st_size > 10_000
    assert (tmp_path / "speeds.png").stat().st_size > 10_000


def test_a_restarted_runtime_continues_after_the_firmwares_last_seq(tmp_path):
    """Two runs against one robot: the second numbers its frames after the first's."""
    cfg = RuntimeConfig(rate=50, start_delay=0.1, duration=0.3)
    sc = load_scenario("thesis-2")
    poses = UdpPoseSource("127.0.0.1", 0)
    fake = FakeRobot(poses.port, start=(0.0, 0.0, math.pi / 4), key=KEY)
    try:
        for _ in range(2):
            link = CommandLink(open_link(f"serial://{fake.device}"), KEY)
            assert Runtime(sc, poses, link, cfg).run().status == "completed"
            link.link.close()
        assert fake.receiver.counts["seq"] <= 3  # at most the frames sent before the first TELEM
        kinds = [type(f.message).__name__ for f in fake.frames]
        assert kinds.count("Arm") == 2 and kinds.count("Estop") == 6
    finally:
        poses.close()
        fake.close()


def test_a_link_flooded_with_zero_bytes_cannot_hold_the_loop():
    """A pty flooded with zero bytes once kept CommandLink.poll reading forever (no e-stop):
    each poll now takes a bounded number of bytes and returns."""

    class Flood:
        state = "open"

        def __init__(self):
            self.read = 0

        def receive(self, timeout):
            self.read += 4096
            return bytes(4096)

        def send(self, data):
            pass

    flood = Flood()
    link = CommandLink(flood, None)
    assert link.poll() == []
    from losavoid.robot.runtime import POLL_BUDGET

    assert flood.read <= POLL_BUDGET + 4096
    assert link.flooded == 1
