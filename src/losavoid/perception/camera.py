"""Pinhole camera in OpenCV's model: intrinsics, distortion, calibration files, bearings.

Conventions (the rest of losavoid's):

* **Camera frame** (OpenCV's): x to the right of the image, y down, z along the optical
  axis. Pixel ``(u, v)``: column, row; ``(0, 0)`` is the centre of the top-left pixel.
* **Body frame**: x forward (the nose), y to the left. A **bearing** is the angle from the
  nose to the direction of a point in the body's horizontal plane, left positive (rad).
  A point right of the optical axis (``u > cx``) therefore has a *smaller* bearing than
  the axis: ``bearing = mount.yaw + pan - atan(x_n)``, ``x_n`` the undistorted normalised
  image coordinate.
* **Mount**: the camera's optical axis at yaw ``mount.yaw`` (rad, CCW from the nose) when
  the pan servo reads 0; its centre at ``(x, y, z)`` m in the body frame; optical axis
  horizontal (no pitch or roll).

Distortion is OpenCV's ``(k1, k2, p1, p2, k3)`` model; points are undistorted with
``cv2.undistortPoints``. Calibration files are OpenCV's ``FileStorage`` YAML with the
node names ``image_width``, ``image_height``, ``camera_matrix``,
``distortion_coefficients`` (what ``losavoid calibrate`` and OpenCV's calibration sample
write).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from losavoid.io.atomic import atomic_path


class CalibrationError(ValueError):
    """A calibration file or camera parameter that cannot be used; the message is one line."""


@dataclass(frozen=True)
class CameraMount:
    """Where the camera sits on the robot: ``x, y, z`` (m, body frame), ``yaw`` (rad, CCW)."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics ``fx, fy, cx, cy`` (pixels) of a ``width`` x ``height`` image, and distortion.

    ``dist`` holds OpenCV's ``(k1, k2, p1, p2, k3)`` (zeros: an ideal pinhole).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    dist: tuple[float, ...] = field(default=(0.0, 0.0, 0.0, 0.0, 0.0))

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if not (isinstance(v, int) and 1 <= v <= 16384):
                raise CalibrationError(f"{name}: must be a whole number of pixels 1-16384, got {v}")
        for name in ("fx", "fy", "cx", "cy"):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise CalibrationError(f"{name}: must be finite, got {v}")
        if self.fx <= 0 or self.fy <= 0:
            raise CalibrationError(f"fx, fy: must be positive, got {self.fx}, {self.fy}")
        if len(self.dist) not in (4, 5, 8, 12, 14) or not all(math.isfinite(d) for d in self.dist):
            raise CalibrationError(
                f"distortion_coefficients: 4, 5, 8, 12 or 14 finite values, got {self.dist}"
            )

    @classmethod
    def from_fov(cls, width: int, height: int, hfov: float) -> PinholeCamera:
        """An ideal camera of horizontal field of view ``hfov`` (rad), principal point centred."""
        if not (0.0 < hfov < math.pi):
            raise CalibrationError(f"hfov: must be in (0, 180) deg, got {math.degrees(hfov)} deg")
        f = 0.5 * width / math.tan(0.5 * hfov)
        return cls(width, height, f, f, 0.5 * (width - 1), 0.5 * (height - 1))

    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix ``K``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def distortion(self) -> np.ndarray:
        """The distortion coefficients as OpenCV's array."""
        return np.asarray(self.dist, float)

    @property
    def distorted(self) -> bool:
        """Whether any distortion coefficient is non-zero."""
        return any(d != 0.0 for d in self.dist)

    def horizontal_fov(self) -> float:
        """Horizontal field of view (rad) between the outer edges of the first and last column."""
        left = math.atan((self.cx + 0.5) / self.fx)
        right = math.atan((self.width - 0.5 - self.cx) / self.fx)
        return left + right

    def normalized(self, uv) -> np.ndarray:
        """Undistorted normalised coordinates ``(x_n, y_n)`` (N x 2) of pixels ``uv`` (N x 2)."""
        pts = np.asarray(uv, float).reshape(-1, 2)
        if not self.distorted:
            return np.column_stack(
                ((pts[:, 0] - self.cx) / self.fx, (pts[:, 1] - self.cy) / self.fy)
            )
        import cv2

        out = cv2.undistortPoints(pts.reshape(-1, 1, 2), self.matrix, self.distortion)
        return out.reshape(-1, 2)

    def project(self, points_cam) -> np.ndarray:
        """Pixels (N x 2) of camera-frame points (N x 3, z > 0), with distortion."""
        p = np.asarray(points_cam, float).reshape(-1, 3)
        if not self.distorted:
            return np.column_stack(
                (self.fx * p[:, 0] / p[:, 2] + self.cx, self.fy * p[:, 1] / p[:, 2] + self.cy)
            )
        import cv2

        uv, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), self.matrix, self.distortion)
        return uv.reshape(-1, 2)

    def camera_bearing(self, uv) -> np.ndarray:
        """Bearing (rad, left of the optical axis positive) of pixels ``uv`` in the camera."""
        return -np.arctan(self.normalized(uv)[:, 0])


def body_bearing(camera_bearing, mount: CameraMount, pan: float = 0.0):
    """Body-frame bearing (rad, left of the nose positive) of a camera bearing (rad).

    The camera's axis points at ``mount.yaw + pan`` from the nose. The camera's offset
    ``(mount.x, mount.y)`` from the robot's centre is not corrected (a parallax of about
    ``|offset| sin(beta) / rho``: 1.4 deg for 0.05 m at 1 m, side-on).
    """
    return mount.yaw + pan + np.asarray(camera_bearing, float)


def angle_between(uv_a, uv_b, camera: PinholeCamera) -> np.ndarray:
    """Angle (rad) between the viewing rays of pixels ``uv_a`` and ``uv_b`` (N x 2 each)."""
    a = np.column_stack((camera.normalized(uv_a), np.ones(len(np.atleast_2d(uv_a)))))
    b = np.column_stack((camera.normalized(uv_b), np.ones(len(np.atleast_2d(uv_b)))))
    cross = np.linalg.norm(np.cross(a, b), axis=1)
    return np.arctan2(cross, np.sum(a * b, axis=1))


def in_view(camera_bearing, half_size, camera: PinholeCamera) -> np.ndarray:
    """Whether a target at ``camera_bearing`` (rad) of angular half-size is wholly in the image.

    The horizontal field of view is the bound (distortion ignored at the edge).
    """
    left = math.atan((camera.cx + 0.5) / camera.fx)
    right = math.atan((camera.width - 0.5 - camera.cx) / camera.fx)
    b = np.asarray(camera_bearing, float)
    return (b + half_size < left) & (b - half_size > -right)


# ---- calibration files (OpenCV FileStorage YAML) ----


def read_calibration(path: str | Path) -> PinholeCamera:
    """The camera of an OpenCV calibration file; :class:`CalibrationError` names what is wrong."""
    import cv2

    path = Path(path)
    if not path.is_file():
        raise CalibrationError(f"{path}: no such calibration file")
    if path.stat().st_size > 1 << 20:
        raise CalibrationError(f"{path}: larger than 1 MiB, not a calibration file")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_FORMAT_YAML)
    except (cv2.error, SystemError) as err:  # SystemError: OpenCV 5's parser error path
        raise CalibrationError(f"{path}: not an OpenCV YAML file ({_first_line(err)})") from None
    try:
        if not fs.isOpened():
            raise CalibrationError(f"{path}: not an OpenCV YAML file")
        k = _matrix(fs, "camera_matrix", path)
        d = _matrix(fs, "distortion_coefficients", path)
        width, height = (_whole(fs, n, path) for n in ("image_width", "image_height"))
    except (cv2.error, SystemError) as err:
        raise CalibrationError(f"{path}: not an OpenCV calibration ({_first_line(err)})") from None
    finally:
        fs.release()
    if k.shape != (3, 3):
        raise CalibrationError(f"{path}: camera_matrix must be 3x3, got {k.shape}")
    if not np.allclose(k[2], [0, 0, 1]) or k[1, 0] != 0 or k[0, 1] != 0:
        raise CalibrationError(
            f"{path}: camera_matrix: not a pinhole matrix [[fx 0 cx][0 fy cy][0 0 1]]"
        )
    return PinholeCamera(
        width, height, float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]),
        tuple(float(v) for v in d.ravel()),
    )  # fmt: skip


def write_calibration(path: str | Path, camera: PinholeCamera, rms: float | None = None) -> Path:
    """Write ``camera`` as an OpenCV calibration file (atomically); returns the path.

    ``rms`` (pixels), when given, is stored as ``avg_reprojection_error``.
    """
    import cv2

    path = Path(path)
    with atomic_path(path) as tmp:
        tmp_yaml = tmp.with_name(tmp.name + ".yaml")  # FileStorage picks the format by suffix
        fs = cv2.FileStorage(str(tmp_yaml), cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_FORMAT_YAML)
        fs.write("image_width", camera.width)
        fs.write("image_height", camera.height)
        fs.write("camera_matrix", camera.matrix)
        fs.write("distortion_coefficients", camera.distortion.reshape(1, -1))
        if rms is not None:
            fs.write("avg_reprojection_error", float(rms))
        fs.release()
        tmp_yaml.replace(tmp)
    return path


def _matrix(fs, name: str, path: Path) -> np.ndarray:
    node = fs.getNode(name)
    if node.empty():
        raise CalibrationError(f"{path}: {name}: missing")
    m = node.mat()
    if m is None or not np.all(np.isfinite(m)):
        raise CalibrationError(f"{path}: {name}: not a finite matrix")
    return np.asarray(m, float)


def _whole(fs, name: str, path: Path) -> int:
    node = fs.getNode(name)
    if node.empty() or not node.isInt():
        raise CalibrationError(f"{path}: {name}: missing or not a whole number")
    return int(node.real())


def _first_line(err: Exception) -> str:
    lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
    return lines[-1] if lines else type(err).__name__


__all__ = [
    "CalibrationError",
    "CameraMount",
    "PinholeCamera",
    "angle_between",
    "body_bearing",
    "in_view",
    "read_calibration",
    "write_calibration",
]
