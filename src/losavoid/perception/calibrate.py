"""``losavoid calibrate``: OpenCV's chessboard calibration, written as the camera model reads it.

Give a folder (or a video file) of views of a printed chessboard with ``columns x rows``
inner corners and squares of ``square`` m. Each image's corners are found
(``cv2.findChessboardCorners``) and refined to sub-pixel (``cv2.cornerSubPix``);
``cv2.calibrateCamera`` fits the camera matrix and the distortion ``(k1, k2, p1, p2, k3)``;
the result is written atomically as OpenCV's FileStorage YAML
(:func:`~losavoid.perception.camera.write_calibration`) with the RMS reprojection error.
At least ``MIN_VIEWS`` views must show the whole board.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from losavoid.perception.camera import PinholeCamera, write_calibration
from losavoid.perception.source import CameraError, open_camera

MIN_VIEWS = 5


class CalibrateError(ValueError):
    """The calibration cannot be made; the message is one line."""


@dataclass(frozen=True)
class CalibrationResult:
    """The fitted camera, its RMS reprojection error (pixels) and the views used/seen."""

    camera: PinholeCamera
    rms: float
    used: int
    seen: int


def parse_pattern(text: str) -> tuple[int, int]:
    """``"9x6"`` -> (9, 6): inner corners per row and per column."""
    try:
        a, b = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise CalibrateError(f"--pattern: COLUMNSxROWS of inner corners, got {text!r}") from None
    if not (2 <= a <= 64 and 2 <= b <= 64):
        raise CalibrateError(f"--pattern: 2-64 inner corners each way, got {text!r}")
    return a, b


def calibrate(source: str, pattern: tuple[int, int], square: float, max_views: int = 200):
    """Calibrate from the images of ``source`` (folder or video); :class:`CalibrateError`."""
    import cv2

    if not (square > 0 and np.isfinite(square)):
        raise CalibrateError(f"--square: the square's side in m, > 0, got {square}")
    cols, rows = pattern
    board = np.zeros((cols * rows, 3), np.float32)
    board[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    try:
        cam = open_camera(source)
    except CameraError as err:
        raise CalibrateError(str(err)) from None
    obj, img, size, seen = [], [], None, 0
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3)
    try:
        while seen < max_views:
            try:
                frame = cam.read()
            except CameraError as err:
                if "no frame after" in str(err):
                    break
                raise CalibrateError(str(err)) from None
            seen += 1
            grey = cv2.cvtColor(frame.image, cv2.COLOR_BGR2GRAY)
            if size is None:
                size = grey.shape[::-1]
            elif grey.shape[::-1] != size:
                raise CalibrateError(
                    f"{source}: view {frame.index} is {grey.shape[1]}x{grey.shape[0]}, the first "
                    f"{size[0]}x{size[1]}: one camera, one size"
                )
            found, corners = cv2.findChessboardCorners(grey, (cols, rows))
            if not found:
                continue
            corners = cv2.cornerSubPix(grey, corners, (5, 5), (-1, -1), criteria)
            obj.append(board)
            img.append(corners)
    finally:
        cam.close()
    if len(obj) < MIN_VIEWS:
        raise CalibrateError(
            f"{source}: the {cols}x{rows} board was found in {len(obj)} of {seen} views; "
            f"at least {MIN_VIEWS} needed"
        )
    rms, k, d, _r, _t = cv2.calibrateCamera(obj, img, size, None, None)
    d = np.asarray(d, float).ravel()[:5]
    camera = PinholeCamera(int(size[0]), int(size[1]), float(k[0, 0]), float(k[1, 1]),
                           float(k[0, 2]), float(k[1, 2]), tuple(float(v) for v in d))  # fmt: skip
    return CalibrationResult(camera, float(rms), len(obj), seen)


def calibrate_to_file(source: str, pattern: str, square: float, out: str | Path):
    """Calibrate and write ``out``; returns the :class:`CalibrationResult`."""
    result = calibrate(source, parse_pattern(pattern), square)
    write_calibration(out, result.camera, result.rms)
    return result


__all__ = ["CalibrateError", "CalibrationResult", "calibrate", "calibrate_to_file", "parse_pattern"]
