"""Detectors on rendered images: bearing and size against the truth, bounds in pixels.

The camera (320 x 240, fx = 250) makes one pixel ``1 / fx`` = 0.23 deg. The bounds:

* blob (a sphere, HSV threshold and image moments): its centre and its extent average
  every edge pixel, so the bearing is good to a small fraction of a pixel (bound 0.25 px)
  and the size, from two edges each placed within a quarter of a pixel, to 0.5 px (RMS),
  with blur 3 px (sideways, the vertical extent it is measured on keeps it);
* marker (sub-pixel corners): each corner within half a pixel, the centre from four of
  them (bearing bound 0.5 px), the size from two edges of two corners each (bound 1 px),
  clean and with blur 3 px and noise 8 grey levels.

Only targets wholly in the image and at least 3 pixels a tag cell are in the grid; cut
targets are tested apart (their figures are worse and said so).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from losavoid.perception.accuracy import accuracy_sweep, rms_table, true_size
from losavoid.perception.camera import CameraMount, PinholeCamera
from losavoid.perception.detectors import BlobDetector, MarkerDetector
from losavoid.perception.render import Faults, Renderer, Target

CAM = PinholeCamera(320, 240, 250.0, 250.0, 159.5, 119.5)
HALF_FOV = 0.5 * CAM.horizontal_fov()
BEARINGS = np.linspace(-0.45 * HALF_FOV, 0.45 * HALF_FOV, 5)


def _check(table, bearing_px, size_px):
    for cell in table:
        assert cell["detected"] == 1.0, cell
        assert cell["bearing_rms_px"] < bearing_px, cell
        assert cell["size_rms_px"] < size_px, cell


def test_blob_bearing_and_size_within_pixel_bounds():
    rows = accuracy_sweep(
        CAM, Target(kind="disc"), BlobDetector(CAM), (1.0, 2.0, 3.5), BEARINGS, (0, 3), (0, 8)
    )
    _check(rms_table(rows, CAM.fx), bearing_px=0.25, size_px=0.5)


def test_marker_bearing_and_size_within_pixel_bounds():
    rows = accuracy_sweep(
        CAM, Target(kind="marker"), MarkerDetector(CAM), (0.6, 1.0, 1.6), BEARINGS, (0, 3), (0, 8)
    )
    _check(rms_table(rows, CAM.fx), bearing_px=0.5, size_px=1.0)


def test_a_turned_marker_keeps_its_size():
    det = MarkerDetector(CAM)
    for yaw in (-0.6, 0.0, 0.6):
        r = Renderer(CAM, Target(kind="marker", marker_yaw=yaw))
        found = det.detect(r.render((1.0, 0.1), (0, 0, 0), CameraMount()))
        assert found is not None
        assert abs(found.bearing - math.atan2(0.1, 1.0)) * CAM.fx < 0.5
        assert abs(found.size - true_size(Target(kind="marker"), math.hypot(1.0, 0.1))) * CAM.fx < 1


def test_bearing_sign_left_is_positive_with_a_panned_camera():
    r = Renderer(CAM, Target(kind="disc"))
    det = BlobDetector(CAM)
    # obstacle 30 deg left of the nose; the camera panned 20 deg left sees it 10 deg left
    b = math.radians(30)
    found = det.detect(r.render((2 * math.cos(b), 2 * math.sin(b)), (0, 0, 0), CameraMount(), 0.35))
    assert found.bearing + 0.35 == pytest.approx(b, abs=0.25 / CAM.fx)


def test_a_blob_cut_by_the_side_of_the_image_is_flagged_and_still_close():
    r = Renderer(CAM, Target(kind="disc"))
    b = HALF_FOV  # centre on the image's left edge: half the sphere is out
    img = r.render((1.2 * math.cos(b), 1.2 * math.sin(b)), (0, 0, 0), CameraMount())
    found = BlobDetector(CAM).detect(img)
    assert found is not None and found.confidence <= 0.5
    assert abs(found.bearing - b) < math.radians(2.0)
    assert abs(found.size / true_size(Target(), 1.2) - 1) < 0.1


def test_nothing_in_view_is_no_detection():
    img = Renderer(CAM, Target(kind="disc")).render((-2.0, 0.0), (0, 0, 0), CameraMount())
    assert BlobDetector(CAM).detect(img) is None
    img = Renderer(CAM, Target(kind="marker")).render((-2.0, 0.0), (0, 0, 0), CameraMount())
    assert MarkerDetector(CAM).detect(img) is None


def test_distortion_is_rendered_and_undone():
    cam = PinholeCamera(320, 240, 250.0, 250.0, 160.0, 120.0, (-0.2, 0.05, 0.0, 0.0, 0.0))
    b = 0.75 * HALF_FOV
    img = Renderer(cam, Target(kind="marker")).render(
        (1.0 * math.cos(b), 1.0 * math.sin(b)), (0, 0, 0), CameraMount(), 0.0, Faults(noise=2)
    )
    found = MarkerDetector(cam).detect(img)
    assert abs(found.bearing - b) * cam.fx < 0.5
    # an ideal camera reading the same image is off by pixels: the distortion matters
    assert abs(MarkerDetector(CAM).detect(img).bearing - b) * cam.fx > 3.0


def test_the_error_model_fitted_from_rendered_images_reproduces_them():
    from losavoid.perception.error_model import ErrorModel, fit_error_model

    rows = accuracy_sweep(
        CAM, Target(kind="marker"), MarkerDetector(CAM), (0.6, 1.0, 3.0, 6.0), BEARINGS, (0, 6)
    )
    model = ErrorModel.from_dict(fit_error_model(rows, CAM.fx, "marker").to_dict())
    far = model.cell(2 * math.atan(0.08 / 6.0) * CAM.fx, 0.0)  # a 7-pixel tag: never found
    near = model.cell(2 * math.atan(0.08 / 0.6) * CAM.fx, 0.0)
    assert far.n == 5 and far.detect == 0.0
    assert near.n == 5 and near.detect == 1.0 and near.bearing_std < 0.5
    rng = np.random.default_rng(0)
    assert model.measure(0.1, 2 * math.atan(0.08 / 6.0), 0.0, CAM.fx, rng) is None
    draws = [model.measure(0.1, 0.26, 0.0, CAM.fx, rng) for _ in range(400)]
    b = np.array([d[0] for d in draws])
    assert abs(b.mean() - 0.1) * CAM.fx < 0.2 + abs(near.bearing_mean)
    assert b.std() * CAM.fx == pytest.approx(near.bearing_std, rel=0.2, abs=0.02)
