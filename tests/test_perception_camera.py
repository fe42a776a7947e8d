"""Camera model: bearings and their sign, field of view, calibration files, the pan servo."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from losavoid.geometry import apparent_size
from losavoid.perception.camera import (
    CalibrationError,
    CameraMount,
    PinholeCamera,
    angle_between,
    body_bearing,
    in_view,
    read_calibration,
    write_calibration,
)
from losavoid.perception.pan import KeepInView, PanServo

CAM = PinholeCamera(640, 480, 500.0, 500.0, 319.5, 239.5)
DISTORTED = PinholeCamera(640, 480, 500.0, 505.0, 322.0, 241.0, (-0.25, 0.08, 0.001, -0.0005, 0.0))


def test_a_point_right_of_the_axis_has_a_negative_bearing():
    b = CAM.camera_bearing([[CAM.cx, 100.0], [CAM.cx + 100.0, 240.0], [CAM.cx - 100.0, 240.0]])
    assert b[0] == 0.0
    assert b[1] == pytest.approx(-math.atan(100 / 500))
    assert b[2] == pytest.approx(math.atan(100 / 500))


def test_body_bearing_adds_the_mount_yaw_and_the_pan():
    assert body_bearing(0.1, CameraMount(yaw=0.2), pan=-0.05) == pytest.approx(0.25)


def test_field_of_view_of_a_camera_made_from_it():
    cam = PinholeCamera.from_fov(640, 480, math.radians(60.0))
    assert math.degrees(cam.horizontal_fov()) == pytest.approx(60.0, abs=1e-9)
    assert cam.fx == pytest.approx(320 / math.tan(math.radians(30)))


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-0.6, 0.6),
    y=st.floats(-0.45, 0.45),
    z=st.floats(0.3, 20.0),
    cam=st.sampled_from([CAM, DISTORTED]),
)
def test_projecting_then_undistorting_gives_the_ray_back(x, y, z, cam):
    uv = cam.project([[x * z, y * z, z]])
    assert np.allclose(cam.normalized(uv), [[x, y]], atol=1e-5)
    assert cam.camera_bearing(uv)[0] == pytest.approx(-math.atan(x), abs=1e-5)


def test_angle_between_two_rays_and_the_apparent_size():
    uv = CAM.project([[-0.1, 0.0, 1.0], [0.1, 0.0, 1.0]])
    assert angle_between(uv[:1], uv[1:], CAM)[0] == pytest.approx(2 * math.atan(0.1))
    # the one apparent-size function: surface range 0.8 m, radius 0.2 m (centre at 1 m)
    assert apparent_size(0.8, 0.2) == pytest.approx(2 * math.asin(0.2))
    assert apparent_size(-0.1, 0.2) == pytest.approx(math.pi)  # inside the disc


def test_in_view_needs_the_whole_target_in_the_image():
    half = 0.5 * CAM.horizontal_fov()
    assert in_view(0.0, 0.1, CAM)
    assert not in_view(half - 0.05, 0.1, CAM)
    assert not in_view(-half + 0.05, 0.1, CAM)


def test_calibration_file_round_trip(tmp_path):
    path = write_calibration(tmp_path / "cam.yaml", DISTORTED, rms=0.31)
    text = path.read_text()
    assert text.startswith("%YAML") and "camera_matrix" in text and "opencv-matrix" in text
    assert read_calibration(path) == DISTORTED


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("%YAML:1.0\nimage_width: 640\nimage_height: 480\n", "camera_matrix: missing"),
        ("not yaml at all: [", "not an OpenCV YAML file"),
        (
            "%YAML:1.0\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n"
            "  rows: 2\n  cols: 2\n  dt: d\n  data: [1, 0, 0, 1]\n"
            "distortion_coefficients: !!opencv-matrix\n  rows: 1\n  cols: 5\n  dt: d\n"
            "  data: [0, 0, 0, 0, 0]\n",
            "camera_matrix must be 3x3",
        ),
        (
            "%YAML:1.0\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n"
            "  rows: 3\n  cols: 3\n  dt: d\n  data: [-5, 0, 320, 0, 500, 240, 0, 0, 1]\n"
            "distortion_coefficients: !!opencv-matrix\n  rows: 1\n  cols: 5\n  dt: d\n"
            "  data: [0, 0, 0, 0, 0]\n",
            "fx, fy: must be positive",
        ),
    ],
)
def test_a_broken_calibration_file_is_one_clear_error(tmp_path, text, needle):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(CalibrationError, match=needle) as err:
        read_calibration(path)
    assert "\n" not in str(err.value)


def test_a_missing_calibration_file_is_named(tmp_path):
    with pytest.raises(CalibrationError, match="no such calibration file"):
        read_calibration(tmp_path / "none.yaml")


def test_pan_servo_respects_its_rate_and_angle_limits():
    servo = PanServo(limit=math.radians(60), rate_limit=1.0, resolution=math.radians(1))
    assert servo.step(0.0, 2.0, 0.1) == pytest.approx(0.1)  # rate-limited
    angle = 0.0
    for _ in range(100):
        angle = servo.step(angle, 5.0, 0.1)
    assert angle == pytest.approx(math.radians(60))  # stops at its limit
    assert servo.encoder(math.radians(10.4)) == pytest.approx(math.radians(10))


def test_keep_in_view_centres_then_holds_then_predicts():
    policy = KeepInView(gain=0.5, hold=0.3)
    assert policy.command(0.2, 0.1, 0.0, None) == pytest.approx(0.25)  # centre the target
    assert policy.command(0.2, None, 0.1, 0.9) == pytest.approx(0.2)  # lost: hold
    assert policy.command(0.2, None, 0.5, 0.9, mount_yaw=0.1) == pytest.approx(0.8)  # predict
    assert policy.command(0.2, None, 0.5, None) == 0.0  # nothing known: look ahead
