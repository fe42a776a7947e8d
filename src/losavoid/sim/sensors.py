"""Bearing sensor: body-frame bearing (and range, for the trigger) with noise and delay.

The sensor reports ``beta = wrap(lambda - psi_r + noise)`` (rad) with Gaussian
noise of standard deviation ``bearing_noise``, and the range ``d`` (m) to the
obstacle's surface; a pure delay of ``n`` steps is a ring buffer of past
readings, kept by the engine. Before the first delayed reading exists the
sensor reports nothing (range ``inf``).
"""

from __future__ import annotations

from numba.extending import register_jitable

from losavoid.geometry import bearing_from_los, distance, los_angle


@register_jitable
def true_bearing_range(xr, yr, heading, xo, yo, radius):
    """Noise-free (bearing rad, range-to-surface m, LOS angle rad) to an obstacle."""
    los = los_angle(xr, yr, xo, yo)
    return bearing_from_los(heading, los), distance(xr, yr, xo, yo) - radius, los


@register_jitable
def noisy_bearing(bearing, noise_std, n01):
    """Bearing plus Gaussian noise ``noise_std * n01`` (``n01`` a standard normal draw), wrapped."""
    return bearing_from_los(0.0, bearing + noise_std * n01)
