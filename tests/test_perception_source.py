"""Camera sources (video file, image folder, no device needed), the frozen-camera watchdog,
dead reckoning, and the runtime stopping the robot on a camera fault."""

from __future__ import annotations

import itertools
import json
import math

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from losavoid.cli.app import app
from losavoid.perception.camera import CameraMount, PinholeCamera
from losavoid.perception.config import CameraConfig
from losavoid.perception.detectors import BlobDetector
from losavoid.perception.render import Faults, Renderer, Target
from losavoid.perception.source import (
    CameraError,
    CameraFrame,
    FolderSource,
    FrameWatchdog,
    open_camera,
)
from losavoid.robot.camera_runtime import CameraPerception
from losavoid.robot.dead_reckoning import DeadReckoning

CAM = PinholeCamera.from_fov(160, 120, math.radians(60))
SMALL = CameraConfig.model_validate({"camera": {"width": 160, "height": 120, "fps": 30.0}})


def _frames(n: int) -> list[np.ndarray]:
    r = Renderer(CAM, Target(kind="disc"), seed=1)
    return [
        r.render((2.0, 0.3 - 0.02 * k), (0.0, 0.0, 0.0), CameraMount(), 0.0, Faults(noise=2))
        for k in range(n)
    ]


def _one_line(err: pytest.ExceptionInfo) -> str:
    text = str(err.value)
    assert "\n" not in text
    return text


def test_a_video_file_is_read_frame_by_frame_then_ends(tmp_path):
    path = tmp_path / "run.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (160, 120))
    assert writer.isOpened()
    frames = _frames(12)
    for f in frames:
        writer.write(f)
    writer.release()
    src = open_camera(str(path))
    det = BlobDetector(CAM)
    try:
        assert src.fps == pytest.approx(30.0)
        got = [src.read() for _ in range(12)]
        with pytest.raises(CameraError, match="no frame after frame 12") as err:
            src.read()
        _one_line(err)
    finally:
        src.close()
    assert [g.index for g in got] == list(range(12))
    bearings = [det.detect(g.image).bearing for g in got]  # the ball moves right: bearing falls
    assert all(b2 < b1 for b1, b2 in itertools.pairwise(bearings))
    assert bearings[0] == pytest.approx(math.atan2(0.3, 2.0), abs=math.radians(0.5))


def test_an_image_folder_is_read_in_name_order_and_a_broken_file_is_named(tmp_path):
    for k, f in enumerate(_frames(4)):
        cv2.imwrite(str(tmp_path / f"{k:03d}.png"), f)
    (tmp_path / "004.png").write_bytes(b"\x89PNG not really")
    (tmp_path / "notes.txt").write_text("not an image")
    src = open_camera(str(tmp_path), fps=10.0)
    assert isinstance(src, FolderSource) and len(src.files) == 5
    got = [src.read() for _ in range(4)]
    assert [g.stamp for g in got] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    with pytest.raises(CameraError, match=r"004\.png: unreadable frame") as err:
        src.read()
    _one_line(err)


def test_a_frame_of_the_wrong_size_is_refused(tmp_path):
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((50, 60, 3), np.uint8))
    with pytest.raises(CameraError, match="60x50 pixels, the calibration is 160x120"):
        open_camera(str(tmp_path), size=(160, 120)).read()


@pytest.mark.parametrize("spec", ["63", "/no/such/video.avi"])
def test_a_missing_camera_is_one_line(spec, capfd):
    with pytest.raises(CameraError) as err:
        open_camera(spec)
    assert spec.split("/")[-1] in _one_line(err)
    assert capfd.readouterr().err == ""  # OpenCV's own warnings are silenced


def test_the_watchdog_refuses_a_frozen_camera_and_a_silent_one():
    img = _frames(1)[0]
    dog = FrameWatchdog(timeout=0.35)
    for k in range(4):  # the same image, 0.1 s apart: fine up to 0.35 s
        dog.check(CameraFrame(0.1 * k, img, k))
    with pytest.raises(CameraError, match=r"the same image for 0\.40 s"):
        dog.check(CameraFrame(0.4, img, 4))
    dog = FrameWatchdog(timeout=0.35)
    other = _frames(2)
    for k in range(4):  # new images with one time stamp: frozen too
        dog.check(CameraFrame(0.1 * k, other[k % 2], k, stamp=1.0))
    with pytest.raises(CameraError, match="the same time stamp"):
        dog.check(CameraFrame(0.5, other[1], 5, stamp=1.0))
    assert dog.stale(0.3) == ""
    assert "no new frame for 0.60 s" in dog.stale(0.6)
    assert FrameWatchdog().stale(0.0) == "camera: no frame yet"


def test_dead_reckoning_drives_straight_and_turns():
    dr = DeadReckoning((1.0, 2.0, math.pi / 2), m_per_tick=0.001, wheel_base=0.3)
    assert dr.latest("robot") is None
    dr.update(100, 100, 0.0, None)
    dr.update(1100, 1100, 1.0, None)  # 1 m straight, north
    p = dr.latest("robot")
    assert (p.x, p.y, p.yaw) == pytest.approx((1.0, 3.0, math.pi / 2))
    # a quarter circle of radius 1 m to the left, heading from the gyro
    arc = math.pi / 2
    dr.update(1100 + round(1000 * arc), 1100 + round(1000 * arc), 2.0, arc)
    p = dr.latest("robot")
    assert (p.x, p.y, p.yaw) == pytest.approx((0.0, 4.0, math.pi), abs=2e-3)
    assert dr.latest("obstacle_0") is None


def test_dead_reckoning_counts_across_the_i32_wrap():
    dr = DeadReckoning((0.0, 0.0, 0.0), m_per_tick=0.001, wheel_base=0.3)
    dr.update(2**31 - 10, 2**31 - 10, 0.0, None)
    dr.update(-(2**31) + 90, -(2**31) + 90, 0.1, None)  # +100 counts each
    assert dr.latest("robot").x == pytest.approx(0.1)


def _runtime_with_camera(tmp_path, n_good: int, broken: bool):
    from losavoid.robot import protocol
    from losavoid.robot.links import open_link
    from losavoid.robot.runtime import CommandLink, Runtime, RuntimeConfig
    from losavoid.scenario import load_scenario
    from robot_fakes import FakeRobot

    folder = tmp_path / "frames"
    folder.mkdir()
    for k, f in enumerate(_frames(n_good)):
        cv2.imwrite(str(folder / f"{k:03d}.png"), f)
    if broken:
        (folder / f"{n_good:03d}.png").write_bytes(b"broken")
    data = load_scenario("thesis-2").model_dump(mode="json")
    data["avoidance"] = {"method": "los-size", "detection_radius": 1.5, "diameter": 0.4}
    sc = type(load_scenario("thesis-2")).model_validate(data)
    key = bytes(range(32))
    fake = FakeRobot(0, start=(0.0, 0.0, math.pi / 4), key=key, mocap=False)
    perception = CameraPerception(
        FolderSource(folder, fps=30.0), SMALL, (0.0, 0.0, math.pi / 4), 0.001, 0.3
    )
    link = CommandLink(open_link(f"serial://{fake.device}"), key)
    rt = Runtime(sc, perception.pose, link, RuntimeConfig(rate=50, start_delay=0.2, duration=3.0),
                 perception=perception)  # fmt: skip
    try:
        stats = rt.run()
    finally:
        link.link.close()
        perception.close()
        fake.close()
    kinds = [type(f.message).__name__ for f in fake.frames]
    return stats, kinds, perception, protocol


def test_an_unreadable_frame_during_the_run_stops_the_robot(tmp_path):
    stats, kinds, perception, _ = _runtime_with_camera(tmp_path, n_good=25, broken=True)
    assert stats.status == "estop"
    assert stats.reason == "camera frames: 025.png: unreadable frame"
    assert "CmdVel" in kinds  # it was driving on the camera's detections
    assert kinds[-1] == "Estop"
    assert perception.detections > 5


def test_a_camera_that_runs_out_of_frames_stops_the_robot(tmp_path):
    stats, kinds, _, _ = _runtime_with_camera(tmp_path, n_good=20, broken=False)
    assert stats.status == "estop"
    assert "no frame after its 20 images" in stats.reason
    assert kinds[-1] == "Estop"


def test_robot_camera_missing_device_is_one_line_exit_2(tmp_path):
    data = {"duration": 5.0, "dt": 0.02, "robot": {"start": {"x": 0, "y": 0}, "speed": 0.3},
            "avoidance": {"method": "los-size", "detection_radius": 1.0},
            "obstacles": [{"start": {"x": 3, "y": 0}, "radius": 0.2}]}  # fmt: skip
    (tmp_path / "sc.yaml").write_text(json.dumps(data))
    res = CliRunner().invoke(app, ["robot", str(tmp_path / "sc.yaml"),
                                   "--camera", "63", "--link", "udp://127.0.0.1:9"])  # fmt: skip
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "camera 63: cannot open device 63" in lines[0]


def test_dead_reckoning_drift_on_a_simulated_run_gyro_against_wheels():
    from losavoid.robot.dead_reckoning import drift_trial

    gyro = drift_trial("thesis-2", use_gyro=True)
    wheels = drift_trial("thesis-2", use_gyro=False)
    assert gyro["distance"] > 20.0
    assert gyro["position_error"] < 0.02 * gyro["distance"]  # the 1 % wheel radius, mostly
    assert abs(gyro["heading_error"]) < math.radians(0.5)
    # a 0.5 % difference of the wheels turns the wheels-only heading by about 20 deg
    assert abs(wheels["heading_error"]) > math.radians(10.0)


def test_an_image_claiming_huge_dimensions_is_refused_before_decoding(tmp_path):
    import struct
    import zlib

    def chunk(kind, data):
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    ihdr = struct.pack(">IIBBBBB", 60000, 60000, 8, 2, 0, 0, 0)  # 3.6 G pixels, RGB
    (tmp_path / "bomb.png").write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr)
                                        + chunk(b"IEND", b""))  # fmt: skip
    with pytest.raises(
        CameraError, match=r"bomb\.png: (60000x60000 pixels, too large|too many pixels)"
    ):
        open_camera(str(tmp_path)).read()


def test_the_boards_imu_message_feeds_the_gyro_and_goes_stale():
    from losavoid.robot import protocol
    from losavoid.robot.camera_runtime import IMU_MAX_AGE, BoardImu

    imu = BoardImu()
    assert imu.rate(0.0) is None
    imu.on_message(protocol.Imu(t_ms=10, gyro_z=0.25, accel_x=0.0, accel_y=0.0), 5.0)
    imu.on_message(protocol.Telem(0, 0, 0, 0, 0, 0, 0, 0, 0), 5.01)  # not an IMU frame
    assert imu.rate(5.05) == 0.25 and imu.samples == 1
    assert imu.rate(5.0 + IMU_MAX_AGE + 0.01) is None
