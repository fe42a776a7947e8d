"""Path follower (the thesis's "Path Follower" subsystem).

Speed from the along-track error (PI), turn rate from the cross-track and
heading errors (a look-ahead heading reference, P on heading, I on cross-track)
plus curvature feed-forward. Both integrators use conditional integration for
anti-windup: they integrate only while their output is not saturated, and are
frozen while ``freeze`` is true (the supervisor freezes them during avoidance,
so a detour does not wind them up).

Gains are a :class:`FollowerGains` record; all other inputs are floats or
arrays that broadcast together.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba.extending import register_jitable

from losavoid.geometry import wrap_angle


class Limits(NamedTuple):
    """Actuator limits (read by ``laws.supervisor.track_path`` and ``apply_limits``)."""

    speed_min: float  # m/s
    speed_max: float  # m/s
    turn_rate_limit: float  # rad/s


class FollowerGains(NamedTuple):
    """Path-follower gains (read by :func:`path_follower`)."""

    speed_p: float  # 1/s: speed per metre of along-track error
    speed_i: float  # 1/s^2
    heading_p: float  # 1/s: turn rate per radian of heading error
    lookahead: float  # m: look-ahead distance of the heading reference
    cross_i: float  # 1/(m s^2): turn rate per metre-second of cross-track error
    turn_rate_limit: float  # rad/s: bound b on the tracking turn rate, |psi_tr'| <= b
    integrator_limit: float  # clamp on both integrators (m s)


@register_jitable
def path_follower(
    e_along,
    e_cross,
    path_heading,
    curvature,
    ff_speed,
    heading,
    int_along,
    int_cross,
    gains,
    speed_min,
    speed_max,
    dt,
    freeze,
):
    """One follower step.

    Returns ``(speed m/s, turn_rate rad/s, int_along, int_cross)`` with the
    integrators advanced by ``dt`` seconds (unless frozen or saturated).
    """
    speed_raw = ff_speed + gains.speed_p * e_along + gains.speed_i * int_along
    speed = np.minimum(np.maximum(speed_raw, speed_min), speed_max)
    heading_ref = path_heading - np.arctan(e_cross / gains.lookahead)
    e_heading = wrap_angle(heading_ref - heading)
    b = gains.turn_rate_limit
    turn_raw = speed * curvature + gains.heading_p * e_heading - gains.cross_i * int_cross
    turn = np.minimum(np.maximum(turn_raw, -b), b)
    lim = gains.integrator_limit
    run = 1.0 - freeze
    new_along = int_along + e_along * dt * run * (speed_raw == speed)
    new_cross = int_cross + e_cross * dt * run * (turn_raw == turn)
    new_along = np.minimum(np.maximum(new_along, -lim), lim)
    new_cross = np.minimum(np.maximum(new_cross, -lim), lim)
    return speed, turn, new_along, new_cross
