"""`losavoid calibrate`: chessboard views of a known camera give its intrinsics back."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from losavoid.cli.app import app
from losavoid.perception.calibrate import CalibrateError, calibrate, parse_pattern
from losavoid.perception.camera import PinholeCamera, read_calibration

TRUE = PinholeCamera(320, 240, 260.0, 262.0, 158.0, 121.0, (-0.1, 0.02, 0.0, 0.0, 0.0))
COLS, ROWS, SQUARE = 7, 5, 0.03


def _board_views(folder, n: int = 8) -> None:
    """Views of a 7x5-corner board (8 x 6 squares) by ``TRUE``, rendered by projecting it."""
    px = 40  # texture pixels per square
    tex = np.full((8 * px + 2 * px, 9 * px + 2 * px), 255, np.uint8)  # white margin
    for i in range(6):
        for j in range(8):
            if (i + j) % 2 == 0:
                tex[px + i * px : px + (i + 1) * px, px + j * px : px + (j + 1) * px] = 0
    # texture pixel (u, v) is the board point ((u - px) / px - 0.5 ... ) in squares; we map
    # texture corners to 3-D points and warp by the homography of the undistorted camera,
    # then bend by the distortion with a remap
    h, w = TRUE.height, TRUE.width
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
    ideal = cv2.undistortPoints(
        np.column_stack((uu.ravel(), vv.ravel())).reshape(-1, 1, 2),
        TRUE.matrix, TRUE.distortion, P=TRUE.matrix,
    ).reshape(h, w, 2).astype(np.float32)  # fmt: skip
    rng = np.random.default_rng(3)
    for k in range(n):
        rvec = rng.uniform(-0.35, 0.35, 3)
        tvec = np.array([rng.uniform(-0.05, 0.05) - 0.13, rng.uniform(-0.04, 0.04) - 0.09,
                         rng.uniform(0.45, 0.6)])  # fmt: skip
        s = SQUARE / px
        corners_tex = np.array([[0, 0], [tex.shape[1], 0], [tex.shape[1], tex.shape[0]],
                                [0, tex.shape[0]]], np.float64)  # fmt: skip
        pts3 = np.column_stack(((corners_tex - [2 * px, 2 * px]) * s, np.zeros(4)))
        uv, _ = cv2.projectPoints(pts3, rvec, tvec, TRUE.matrix, np.zeros(5))
        H = cv2.getPerspectiveTransform(
            corners_tex.astype(np.float32), uv.reshape(4, 2).astype(np.float32)
        )
        view = cv2.warpPerspective(tex, H, (w, h), borderValue=128, flags=cv2.INTER_AREA)
        view = cv2.remap(view, ideal[..., 0], ideal[..., 1], cv2.INTER_LINEAR)
        cv2.imwrite(str(folder / f"{k:02d}.png"), cv2.cvtColor(view, cv2.COLOR_GRAY2BGR))


def test_calibrating_rendered_views_finds_the_camera(tmp_path):
    _board_views(tmp_path)
    res = calibrate(str(tmp_path), (COLS, ROWS), SQUARE)
    assert res.used >= 6
    assert res.rms < 0.5
    c = res.camera
    assert c.fx == pytest.approx(TRUE.fx, rel=0.02) and c.fy == pytest.approx(TRUE.fy, rel=0.02)
    assert c.cx == pytest.approx(TRUE.cx, abs=4) and c.cy == pytest.approx(TRUE.cy, abs=4)
    assert c.dist[0] == pytest.approx(TRUE.dist[0], abs=0.05)


def test_calibrate_command_writes_the_file_the_model_reads(tmp_path):
    views = tmp_path / "views"
    views.mkdir()
    _board_views(views)
    out = tmp_path / "cam.yaml"
    res = CliRunner().invoke(app, ["calibrate", str(views), "--pattern", "7x5", "--square",
                                   "0.03", "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "RMS reprojection error" in res.output
    cam = read_calibration(out)
    assert cam.width == 320 and cam.fx == pytest.approx(TRUE.fx, rel=0.02)
    assert math.degrees(cam.horizontal_fov()) == pytest.approx(
        math.degrees(TRUE.horizontal_fov()), abs=1.0
    )


def test_too_few_views_and_a_bad_pattern_are_one_line(tmp_path):
    cv2.imwrite(str(tmp_path / "a.png"), np.full((240, 320, 3), 128, np.uint8))
    with pytest.raises(CalibrateError, match="found in 0 of 1 views; at least 5 needed"):
        calibrate(str(tmp_path), (COLS, ROWS), SQUARE)
    with pytest.raises(CalibrateError, match="COLUMNSxROWS"):
        parse_pattern("nine by six")
    res = CliRunner().invoke(app, ["calibrate", str(tmp_path / "none")])
    assert res.exit_code == 2 and "no such device index, video file or image folder" in res.output
