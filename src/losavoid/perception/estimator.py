"""From detections and gyro samples to the measurement the supervisor reads, each step.

:class:`ObstacleEstimator` is the one piece the simulated camera loop and the robot's
camera runtime share. It holds the :class:`~losavoid.perception.imu.LosFilter`, the last
apparent size and the pan servo's policy:

* each control step, :meth:`gyro` advances the filter on the gyro's reading;
* each detection (body-frame bearing, size, capture time) updates it, late frames at
  their capture time;
* :meth:`measurement` gives ``Measurement(bearing, inf, size)``: the bearing the filter
  predicts *now* (so latency and the frames between are bridged by the gyro) and the last
  size, while the last detection is at most ``hold`` s old; after that, nothing
  (bearing 0 and size ``nan``: the trigger sees no obstacle, and the law's term, off,
  stays finite). No range is ever produced.
* :meth:`pan_command` points the servo (hold, then the filter's prediction, when lost).
"""

from __future__ import annotations

import math

from losavoid.laws.supervisor import Measurement
from losavoid.perception.imu import GyroModel, LosFilter
from losavoid.perception.pan import KeepInView


class ObstacleEstimator:
    """Filter, hold and pan policy for one obstacle; times in s, angles in rad."""

    def __init__(
        self,
        gyro: GyroModel,
        bearing_noise: float,
        hold: float,
        policy: KeepInView | None = None,
        mount_yaw: float = 0.0,
        t0: float = 0.0,
    ):
        self.filter = LosFilter(gyro, bearing_noise=bearing_noise, t0=t0)
        self.hold = float(hold)
        self.policy = policy
        self.mount_yaw = float(mount_yaw)
        self.size = math.nan
        self.last_seen = -math.inf
        self.detections = 0
        self.late_refused = 0

    @property
    def t(self) -> float:
        """The filter's time (s)."""
        return self.filter.t

    def gyro(self, rate: float, dt: float, still: bool = False) -> None:
        """One gyro sample (rad/s) held over ``dt`` s."""
        self.filter.gyro_sample(rate, dt, still)

    def detection(self, bearing: float, size: float, t_capture: float) -> None:
        """A detection: body-frame ``bearing`` and apparent ``size`` (rad) captured then."""
        if self.filter.bearing(bearing, t_capture=t_capture):
            self.size = float(size)
            self.last_seen = max(self.last_seen, float(t_capture))
            self.detections += 1
        else:
            self.late_refused += 1

    def since_seen(self) -> float:
        """Seconds since the capture of the last detection."""
        return self.filter.t - self.last_seen

    def measurement(self) -> Measurement:
        """What the supervisor reads now (see the module's text)."""
        if self.since_seen() > self.hold or not self.filter.seen:
            return Measurement(0.0, math.inf, math.nan)
        return Measurement(self.filter.predicted_bearing(), math.inf, self.size)

    def pan_command(self, pan: float) -> float:
        """The servo's command (rad) given its encoder reading ``pan`` (rad).

        While the estimate is held, centre the bearing the filter predicts; after that the
        policy holds the angle for its own hold time, then points at the prediction.
        """
        if self.policy is None:
            return 0.0
        predicted = self.filter.predicted_bearing() if self.filter.seen else None
        fresh = predicted is not None and self.since_seen() <= self.hold
        camera_bearing = predicted - self.mount_yaw - pan if fresh else None
        return self.policy.command(
            pan, camera_bearing, self.since_seen(), predicted, self.mount_yaw
        )


__all__ = ["ObstacleEstimator"]
