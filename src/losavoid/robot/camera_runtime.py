"""The camera path of the robot runtime: the obstacle from a camera, the pose from odometry.

``losavoid robot --camera SOURCE`` builds a :class:`CameraPerception` and hands it to the
runtime, which then

* takes the robot's pose from :class:`~losavoid.robot.dead_reckoning.DeadReckoning`
  (TELEM's encoder counts and the gyro), no motion capture, and no obstacle poses;
* passes every frame from the board to :meth:`CameraPerception.on_message` (TELEM for
  the odometry, ``IMU`` for the gyro);
* asks :meth:`CameraPerception.fault` each tick: a camera with no new frame, a frozen or
  unreadable frame, or a camera that could not be opened, is one line, and the runtime
  e-stops on it (before ARM, it never arms);
* reads :meth:`CameraPerception.measurement` instead of measuring poses: the bearing the
  filter predicts now and the last apparent size (``los-size`` triggers on it), held for
  the configured time after the obstacle was last seen, never a range.

A worker thread reads the camera (so a 30 frame/s device does not hold up a 50 Hz loop),
runs the detector and queues detections with their capture times; the runtime's thread
applies them to the filter at their capture time. The pan servo is not driven on the
robot yet (no firmware output for it): the camera is fixed at the mount's yaw.

IMU sources (:class:`BoardImu`, :class:`OdometryRate`) share one interface:
``on_message(msg, now)`` and ``rate(now) -> float | None`` (rad/s, CCW positive), so an
IMU on the PC side plugs in the same way.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque

from losavoid.laws.supervisor import Measurement
from losavoid.perception.camera import body_bearing
from losavoid.perception.config import CameraConfig
from losavoid.perception.estimator import ObstacleEstimator
from losavoid.perception.source import CameraError, CameraSource, FrameWatchdog
from losavoid.robot.dead_reckoning import DeadReckoning

IMU_MAX_AGE = 0.1  # s: an IMU reading older than this is not used


class BoardImu:
    """Gyro z-rate from the board's ``IMU`` messages (``gyro_z`` rad/s)."""

    def __init__(self):
        self._rate: float | None = None
        self._t = -math.inf
        self.samples = 0

    def on_message(self, msg, now: float) -> None:
        if type(msg).__name__ == "Imu":
            rate = float(msg.gyro_z)
            if math.isfinite(rate):
                self._rate, self._t = rate, now
                self.samples += 1

    def rate(self, now: float) -> float | None:
        return self._rate if now - self._t <= IMU_MAX_AGE else None


class OdometryRate:
    """The wheels' turn rate ``(v_right - v_left) / wheel_base`` from TELEM: no gyro at all."""

    def __init__(self, wheel_base: float):
        self.wheel_base = float(wheel_base)
        self._rate: float | None = None
        self._t = -math.inf

    def on_message(self, msg, now: float) -> None:
        if type(msg).__name__ == "Telem":
            v_l, v_r = msg.speed_left_mm_s / 1000.0, msg.speed_right_mm_s / 1000.0
            self._rate, self._t = (v_r - v_l) / self.wheel_base, now

    def rate(self, now: float) -> float | None:
        return self._rate if now - self._t <= IMU_MAX_AGE else None


class CameraPerception:
    """Camera, detector, filter and odometry for the runtime (module text)."""

    def __init__(
        self,
        source: CameraSource,
        config: CameraConfig,
        start: tuple[float, float, float],
        m_per_tick: float,
        wheel_base: float,
        imu=None,
        timeout: float = 0.5,
        clock=time.monotonic,
        base=None,
    ):
        self.source = source
        self.config = config
        self.camera = config.pinhole(base)
        self.detector = config.make_detector(self.camera)
        self.mount = config.mount()
        self.clock = clock
        self.pose = DeadReckoning(start, m_per_tick, wheel_base)
        self.imu = imu if imu is not None else OdometryRate(wheel_base)
        self.odometry_rate = OdometryRate(wheel_base)
        self.watchdog = FrameWatchdog(timeout)
        self.estimator = ObstacleEstimator(
            config.gyro(), math.radians(config.bearing_noise_deg), config.hold, None,
            self.mount.yaw, t0=clock(),
        )  # fmt: skip
        self._queue: deque = deque()
        self._lock = threading.Lock()
        self._error = ""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._worker, name="camera", daemon=True)
        self.frames = 0
        self.detections = 0
        self._thread.start()

    # -- the camera thread --------------------------------------------------
    def _worker(self) -> None:
        fps = getattr(self.source, "fps", None)
        period = 1.0 / fps if fps and self.source.paced else 0.0
        try:
            while not self._stop.is_set():
                t_next = self.clock() + period
                frame = self.watchdog.check(self.source.read())
                det = self.detector.detect(frame.image)
                with self._lock:
                    self.frames += 1
                    if det is not None:
                        self._queue.append((frame.t, det))
                wait = t_next - self.clock()
                if wait > 0:  # a file or folder plays at its frame rate
                    self._stop.wait(wait)
        except CameraError as err:
            with self._lock:
                self._error = str(err)
        except Exception as err:  # the detector or OpenCV: one line, and the robot stops
            with self._lock:
                self._error = f"camera: {type(err).__name__}: {err}"

    def close(self) -> None:
        """Stop the camera thread and release the camera."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.source.close()

    # -- the runtime's hooks -------------------------------------------------
    def on_message(self, msg, now: float) -> None:
        """A frame's message from the board at runtime clock ``now`` (s).

        Each TELEM advances the filter on the gyro (a rest update while both wheels are
        still: the bias is learnt while the robot waits to ARM) and the odometry on the
        encoder counts, with the gyro rate less the filter's bias.
        """
        self.imu.on_message(msg, now)
        self.odometry_rate.on_message(msg, now)
        if type(msg).__name__ == "Telem":
            still = msg.speed_left_mm_s == 0 and msg.speed_right_mm_s == 0
            self._advance(now, still)
            rate = self.imu.rate(now)
            if rate is not None:
                rate -= self.estimator.filter.bias
            self.pose.update(msg.ticks_left, msg.ticks_right, now, rate)

    def _advance(self, now: float, still: bool = False) -> None:
        rate = self.imu.rate(now)
        if rate is None:
            rate, still = self.odometry_rate.rate(now) or 0.0, False  # no gyro: no bias
        dt = now - self.estimator.t
        if dt > 0:
            self.estimator.gyro(rate, dt, still)

    def fault(self, now: float) -> str:
        """Why the camera cannot be trusted now ('' when it can): one line."""
        with self._lock:
            if self._error:
                return self._error
        return self.watchdog.stale(now)

    def measurement(self, now: float) -> Measurement:
        """Advance the filter to ``now`` on the gyro, apply the queued detections, measure."""
        self._advance(now)
        with self._lock:
            ready = list(self._queue)
            self._queue.clear()
        for t_capture, det in ready:
            bearing = float(body_bearing(det.bearing, self.mount, 0.0))
            self.estimator.detection(bearing, det.size, t_capture)
            self.detections += 1
        return self.estimator.measurement()


def open_perception(scenario, camera: str, config_source: str = "default", timeout: float = 0.5):
    """The :class:`CameraPerception` of ``losavoid robot --camera``; ValueError (one line)."""
    from losavoid.perception.camera import CalibrationError
    from losavoid.perception.config import CameraConfigError, load_camera_config
    from losavoid.perception.source import open_camera
    from losavoid.robot.dead_reckoning import wheel_geometry

    if not (timeout > 0 and math.isfinite(timeout)):
        raise ValueError(f"--camera-timeout: must be a positive number of s, got {timeout}")
    if scenario.avoidance.method != "los-size":
        raise ValueError(
            f"--camera: the scenario's avoidance.method is {scenario.avoidance.method!r}; a "
            "camera measures no range: give the scenario avoidance.method los-size"
        )
    try:
        config, base = load_camera_config(config_source)
        cam = config.pinhole(base)
        source = open_camera(camera, config.camera.fps, size=(cam.width, cam.height))
    except (CameraConfigError, CalibrationError, CameraError) as err:
        raise ValueError(str(err)) from None
    m_per_tick, wheel_base = wheel_geometry()
    st = scenario.robot.start
    return CameraPerception(
        source, config, (st.x, st.y, st.heading), m_per_tick, wheel_base, imu=BoardImu(),
        timeout=timeout, base=base,
    )  # fmt: skip


__all__ = ["BoardImu", "CameraPerception", "OdometryRate", "open_perception"]
