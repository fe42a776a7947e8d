"""Bearing sensor: body-frame bearing (and range, for the trigger) with noise and delay.

The sensor reports the range ``d - radius`` (m) to the obstacle's surface and
the bearing ``beta = wrap(lambda - psi_r + noise)`` (rad), Gaussian noise of
standard deviation ``bearing_noise``. A pure delay of ``n`` steps is a ring
buffer of past readings kept by the engine; before the first delayed reading
exists the sensor reports nothing (range ``inf``).

The engine reads the bearing only when the trigger could fire (the range is
within the release radius): the law ignores it otherwise, and the
counter-based noise (``sim.noise``) makes skipping a draw change nothing else.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba.extending import register_jitable

from losavoid.geometry import bearing_from_los


class SensorParams(NamedTuple):
    """The bearing sensor of one trial (read by the engine around :func:`measured_bearing`)."""

    bearing_noise: float  # std (rad)
    delay_steps: int  # pure delay, in steps


@register_jitable
def range_to_surface(dx, dy, radius):
    """Range (m) from the robot's centre to the surface of an obstacle at offset (dx, dy) m."""
    return np.sqrt(dx * dx + dy * dy) - radius  # no hypot: ranges never overflow


@register_jitable
def measured_bearing(dx, dy, heading, noise_std, n01):
    """Body-frame bearing (rad) of an obstacle at inertial offset (dx, dy) m, with noise.

    ``n01`` is a standard normal draw; the noise is ``noise_std * n01`` (rad).
    """
    return bearing_from_los(heading, np.arctan2(dy, dx) + noise_std * n01)
