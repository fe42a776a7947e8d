"""Bearing sensor: body-frame bearing (and range, for the trigger) with noise, delay, view.

The sensor reports the range ``d - radius`` (m) to the obstacle's surface and
the bearing ``beta = wrap(lambda - psi_r + noise)`` (rad), Gaussian noise of
standard deviation ``bearing_noise``. A pure delay of ``n`` steps is a ring
buffer of past readings kept by the engine; before the first delayed reading
exists the sensor reports nothing (range ``inf``).

A field of view of half-angle ``field_of_view`` (rad, about the robot's heading; ``pi``, the
default, is all round) hides an obstacle whose centre's true body-frame bearing is wider:
:func:`in_view`, the one test, used by the engine's kernel (on the reading it hands the
method, delayed readings in the heading of then) and by the baselines' harness, so every
method sees the same obstacles. An obstacle out of view is not seen at all (range ``inf``).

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
    field_of_view: float  # half-angle (rad) about the heading; pi: all round


ALL_ROUND = np.pi  # rad: the field of view that hides nothing


@register_jitable
def range_to_surface(dx, dy, radius):
    """Range (m) from the robot's centre to the surface of an obstacle at offset (dx, dy) m."""
    return np.hypot(dx, dy) - radius  # hypot: no overflow of dx * dx beyond 1e154 m


@register_jitable
def measured_bearing(dx, dy, heading, noise_std, n01):
    """Body-frame bearing (rad) of an obstacle at inertial offset (dx, dy) m, with noise.

    ``n01`` is a standard normal draw; the noise is ``noise_std * n01`` (rad).
    """
    return bearing_from_los(heading, np.arctan2(dy, dx) + noise_std * n01)


@register_jitable
def in_view(dx, dy, heading, field_of_view):
    """True where an obstacle centred at inertial offset (dx, dy) m is in the field of view.

    In view: the true body-frame bearing ``abs(wrap(atan2(dy, dx) - heading)) <=
    field_of_view`` (half-angle, rad); with ``field_of_view >= pi`` (all round) always.
    Broadcasts over arrays (the harness) and compiles for scalars (the engine's kernel).
    """
    bearing = bearing_from_los(heading, np.arctan2(dy, dx))
    return (np.abs(bearing) <= field_of_view) | (field_of_view >= ALL_ROUND)
