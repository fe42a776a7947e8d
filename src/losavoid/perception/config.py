"""The camera configuration file of ``losavoid run --camera`` and ``losavoid robot --camera``.

YAML, every key optional (docs/camera.md lists them); unknown keys are refused and every
error names the field and the value (:class:`CameraConfigError`, one line). Angles in the
file are in **degrees** where the key says ``_deg``, otherwise SI (m, s, rad/s).

``camera: default`` (or no file) is a 640 x 480 camera of 60 deg field of view at 0.2 m,
30 frames/s with 50 ms latency, a blue ball, the colour-blob detector, a pan servo, an
MPU-6050 gyro and mild noise.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal

from pydantic import ConfigDict, Field, ValidationError, model_validator

from losavoid.io.nobool import NoBoolNumbers
from losavoid.perception.camera import CalibrationError, CameraMount, PinholeCamera
from losavoid.perception.imu import GyroModel
from losavoid.perception.pan import KeepInView, PanServo
from losavoid.perception.render import Target

NonNeg = Annotated[float, Field(ge=0.0)]
Pos = Annotated[float, Field(gt=0.0)]
Byte = Annotated[int, Field(ge=0, le=255)]


class CameraConfigError(ValueError):
    """A camera configuration that cannot be used; the message is one line."""


class _Model(NoBoolNumbers):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Lens(_Model):
    """The camera: a calibration file, or an ideal pinhole of ``hfov_deg``."""

    calibration: str | None = Field(
        None, description="OpenCV calibration YAML (losavoid calibrate)"
    )
    width: Annotated[int, Field(ge=16, le=4096)] = 640
    height: Annotated[int, Field(ge=16, le=4096)] = 480
    hfov_deg: Annotated[float, Field(gt=1.0, lt=179.0)] = 60.0
    fps: Annotated[float, Field(gt=0.0, le=1000.0)] = 30.0
    latency: Annotated[float, Field(ge=0.0, le=1.0)] = 0.05  # s, capture to detection
    exposure: Annotated[float, Field(ge=0.0, le=0.5)] = 0.01  # s: motion blur while turning
    x: float = 0.0  # m, mount position in the body frame
    y: float = 0.0
    z: Annotated[float, Field(ge=0.0)] = 0.2
    yaw_deg: Annotated[float, Field(ge=-180.0, le=180.0)] = 0.0


class TargetConfig(_Model):
    """What marks the obstacle: a coloured ball (``disc``) or an AprilTag (``marker``)."""

    kind: Literal["disc", "marker"] = "disc"
    bgr: tuple[Byte, Byte, Byte] = (200, 60, 20)
    marker_id: Annotated[int, Field(ge=0, le=586)] = 0
    marker_side: Pos = 0.16  # m, the black square
    radius: Pos = 0.2  # m: given to obstacles of radius 0 (a point has nothing to render)


class DetectorConfig(_Model):
    """Which detector reads the images (``blob`` for a disc, ``marker``/``apriltag`` for a tag)."""

    kind: Literal["blob", "marker", "apriltag"] | None = None  # None: the target's own
    hsv_low: tuple[int, int, int] = (100, 120, 60)
    hsv_high: tuple[int, int, int] = (130, 255, 255)
    min_area: Pos = 12.0  # pixels


class ImageFaults(_Model):
    """Image faults: pixel ``noise`` (grey levels), dropped frames, exposure changes."""

    noise: NonNeg = 2.0
    drop: Annotated[float, Field(ge=0.0, le=1.0)] = 0.02  # probability a frame is lost
    gain_min: Pos = 0.85
    gain_max: Pos = 1.15

    @model_validator(mode="after")
    def _gains(self):
        if self.gain_max < self.gain_min:
            raise ValueError(f"gain_max {self.gain_max} < gain_min {self.gain_min}")
        return self


class PanConfig(_Model):
    """The pan servo under the camera (``enabled: false``: a fixed camera)."""

    enabled: bool = True
    limit_deg: Annotated[float, Field(ge=0.0, le=180.0)] = 90.0
    rate_deg: Annotated[float, Field(gt=0.0)] = 300.0  # deg/s
    resolution_deg: NonNeg = 0.1
    gain: Annotated[float, Field(gt=0.0, le=1.0)] = 0.7
    hold: NonNeg = 0.3  # s


class ImuConfig(_Model):
    """The gyro (degrees in the keys' names; defaults: an MPU-6050)."""

    noise_density_deg: NonNeg = 0.005  # deg/s/sqrt(Hz)
    offset_deg: float = 0.8  # deg/s
    bias_walk_deg: NonNeg = 0.0002  # deg/s/sqrt(s)
    scale_error: Annotated[float, Field(ge=-0.5, le=0.5)] = 0.01
    rest: NonNeg = 2.0  # s standing still before the run (the bias is learnt)


class CameraConfig(_Model):
    """The whole camera path: lens, target, detector, faults, pan servo, gyro, hold time."""

    camera: Lens = Lens()
    target: TargetConfig = TargetConfig()
    detector: DetectorConfig = DetectorConfig()
    faults: ImageFaults = ImageFaults()
    pan: PanConfig = PanConfig()
    imu: ImuConfig = ImuConfig()
    hold: NonNeg = 0.5  # s: the filter's estimate stands in for a lost obstacle this long
    bearing_noise_deg: Pos = 0.2  # what the filter assumes of a detection

    # ---- the objects it describes ----
    def pinhole(self, base: Path | None = None) -> PinholeCamera:
        """The camera model (from the calibration file when one is named)."""
        from losavoid.perception.camera import read_calibration

        c = self.camera
        if c.calibration is not None:
            path = Path(c.calibration)
            if base is not None and not path.is_absolute():
                path = base / path
            return read_calibration(path)
        return PinholeCamera.from_fov(c.width, c.height, math.radians(c.hfov_deg))

    def mount(self) -> CameraMount:
        """Where the camera sits."""
        c = self.camera
        return CameraMount(c.x, c.y, c.z, math.radians(c.yaw_deg))

    def render_target(self) -> Target:
        """The target the renderer draws."""
        t = self.target
        return Target(t.kind, t.radius, t.bgr, t.marker_id, t.marker_side)

    def detector_kind(self) -> str:
        """The detector to run."""
        if self.detector.kind is not None:
            return self.detector.kind
        return "blob" if self.target.kind == "disc" else "marker"

    def make_detector(self, camera: PinholeCamera):
        """The detector object."""
        from losavoid.perception.detectors import AprilTagDetector, BlobDetector, MarkerDetector

        kind = self.detector_kind()
        if kind == "blob":
            d = self.detector
            return BlobDetector(camera, d.hsv_low, d.hsv_high, d.min_area)
        marker_id = self.target.marker_id
        if kind == "apriltag":
            return AprilTagDetector(camera, marker_id=marker_id)
        return MarkerDetector(camera, marker_id=marker_id)

    def servo(self) -> PanServo | None:
        """The pan servo, or None for a fixed camera."""
        p = self.pan
        if not p.enabled:
            return None
        return PanServo(
            math.radians(p.limit_deg), math.radians(p.rate_deg), math.radians(p.resolution_deg)
        )

    def pan_policy(self) -> KeepInView:
        """The policy that points the servo."""
        return KeepInView(self.pan.gain, self.pan.hold)

    def gyro(self) -> GyroModel:
        """The gyro's error model."""
        i = self.imu
        return GyroModel(
            math.radians(i.noise_density_deg),
            math.radians(i.offset_deg),
            math.radians(i.bias_walk_deg),
            i.scale_error,
        )


def load_camera_config(source: str | Path) -> tuple[CameraConfig, Path | None]:
    """The configuration of a YAML file (or ``default``) and the folder it was read from."""
    from losavoid.io.yamlio import read_yaml
    from losavoid.scenario import format_validation_error

    if str(source) == "default":
        return CameraConfig(), None
    path = Path(source)
    if not path.is_file():
        raise CameraConfigError(f"{source}: no such camera configuration file (or 'default')")
    data = read_yaml(path, CameraConfigError)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise CameraConfigError(f"{path}: expected a mapping at the top level")
    try:
        cfg = CameraConfig.model_validate(data)
    except ValidationError as err:
        raise CameraConfigError(format_validation_error(err, str(path))) from None
    try:
        cfg.pinhole(path.parent)
    except CalibrationError as err:
        raise CameraConfigError(f"{path}: camera.calibration: {err}") from None
    return cfg, path.parent


__all__ = ["CameraConfig", "CameraConfigError", "load_camera_config"]
