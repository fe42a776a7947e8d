"""A pan servo under the camera and the policy that keeps the obstacle in view.

The servo turns the camera about the vertical axis: angle ``pan`` (rad, CCW from the
mount's axis, so positive looks left), within ``+-limit``, at most ``rate_limit`` rad/s.
Its **encoder** reports the angle quantised to ``resolution`` rad (the bearing code uses
the encoder's reading, never the command), so the bearing error it adds is at most half a
count.

The policy: centre the target (command ``pan + camera_bearing``, with a gain below 1 so
a noisy bearing does not shake the camera); with no detection, hold the angle for
``hold`` s and then point at the bearing the filter predicts (``predicted``, body frame),
or back to the nose when there is none.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PanServo:
    """Servo: ``limit`` (rad, each side), ``rate_limit`` (rad/s), encoder ``resolution`` (rad)."""

    limit: float = math.radians(90.0)
    rate_limit: float = math.radians(300.0)  # a hobby servo: 60 deg in 0.2 s
    resolution: float = math.radians(0.1)

    def step(self, angle: float, command: float, dt: float) -> float:
        """The true angle (rad) after ``dt`` s moving from ``angle`` toward ``command``."""
        target = min(max(command, -self.limit), self.limit)
        move = min(max(target - angle, -self.rate_limit * dt), self.rate_limit * dt)
        return angle + move

    def encoder(self, angle: float) -> float:
        """The angle (rad) the servo's encoder reports."""
        if self.resolution <= 0.0:
            return angle
        return round(angle / self.resolution) * self.resolution


@dataclass(frozen=True)
class KeepInView:
    """Pan policy: centre the target with ``gain`` per frame; hold ``hold`` s when it is lost."""

    gain: float = 0.7
    hold: float = 0.3  # s

    def command(
        self,
        pan: float,
        camera_bearing: float | None,
        since_seen: float,
        predicted: float | None,
        mount_yaw: float = 0.0,
    ) -> float:
        """The pan command (rad) given the encoder's ``pan`` and this frame's detection.

        ``camera_bearing`` (rad, in the camera, left positive) is None without a
        detection; ``since_seen`` (s) is the time since the last one; ``predicted`` (rad,
        body frame) is the filter's bearing, or None.
        """
        if camera_bearing is not None:
            return pan + self.gain * camera_bearing
        if since_seen <= self.hold:
            return pan
        if predicted is not None:
            return predicted - mount_yaw
        return 0.0


__all__ = ["KeepInView", "PanServo"]
