"""Path follower (the thesis's "Path Follower" subsystem).

Speed from the along-track error (PI), turn rate from the cross-track and
heading errors (a look-ahead heading reference, P on heading, I on cross-track)
plus curvature feed-forward. Both integrators use conditional integration for
anti-windup: they integrate only while their output is not saturated, and are
frozen while ``freeze`` is true (the supervisor freezes them during avoidance,
so a detour does not wind them up).

Gains are in a parameter vector (indices below); all inputs are floats or
arrays that broadcast together.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

from losavoid.geometry import wrap_angle

# follower parameter vector layout
F_SPEED_P = 0  # 1/s: speed per metre of along-track error
F_SPEED_I = 1  # 1/s^2
F_HEADING_P = 2  # 1/s: turn rate per radian of heading error
F_LOOKAHEAD = 3  # m: look-ahead distance of the heading reference
F_CROSS_I = 4  # 1/(m s^2): turn rate per metre-second of cross-track error
F_TURN_LIMIT = 5  # rad/s: bound b on the tracking turn rate, |psi_tr'| <= b
F_INT_LIMIT = 6  # clamp on both integrators (m s)
N_FOLLOWER_PARAMS = 7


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
    fp,
    speed_min,
    speed_max,
    dt,
    freeze,
):
    """One follower step.

    Returns ``(speed m/s, turn_rate rad/s, int_along, int_cross)`` with the
    integrators advanced by ``dt`` seconds (unless frozen or saturated).
    """
    speed_raw = ff_speed + fp[F_SPEED_P] * e_along + fp[F_SPEED_I] * int_along
    speed = np.minimum(np.maximum(speed_raw, speed_min), speed_max)
    heading_ref = path_heading - np.arctan(e_cross / fp[F_LOOKAHEAD])
    e_heading = wrap_angle(heading_ref - heading)
    b = fp[F_TURN_LIMIT]
    turn_raw = speed * curvature + fp[F_HEADING_P] * e_heading - fp[F_CROSS_I] * int_cross
    turn = np.minimum(np.maximum(turn_raw, -b), b)
    lim = fp[F_INT_LIMIT]
    run = 1.0 - freeze
    new_along = int_along + e_along * dt * run * (speed_raw == speed)
    new_cross = int_cross + e_cross * dt * run * (turn_raw == turn)
    new_along = np.minimum(np.maximum(new_along, -lim), lim)
    new_cross = np.minimum(np.maximum(new_cross, -lim), lim)
    return speed, turn, new_along, new_cross
