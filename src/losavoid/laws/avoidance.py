"""The line-of-sight-angle avoidance law (thesis eq. 2.17).

    psi_ca' = -k * eta,   eta = wrap(psi_r - (lambda - pi/2)) = wrap(pi/2 - beta)

``eta = 0`` is flight perpendicular to the line of sight with the obstacle on
the LEFT; the law drives eta to 0, so the robot passes the obstacle keeping it
on its left (it turns clockwise, to the right, on a head-on encounter where
eta = +pi/2). The law sees only an angle: no obstacle position or velocity.
"""

from __future__ import annotations

import numpy as np
from numba import types
from numba.extending import overload, register_jitable

from losavoid.geometry import HALF_PI, eta_from_bearing, wrap_angle

# orbit-side rules (laws.los_family.LosRecord.side_mode)
SIDE_LEFT = 0  # the thesis: obstacle always on the left
SIDE_LOS_RATE = 1  # los-side: from the sign of the LOS rate at detection, latched
SIDE_NEAR = 2  # los-near: the side with the smaller |eta| at detection, latched


@register_jitable
def orbit_eta(eta_left, side):
    """eta for orbit ``side`` (+1: obstacle on the left; -1: on the right), rad.

    ``eta_R = wrap(psi_r - (lambda + pi/2)) = wrap(eta_L - pi)``.
    """
    return wrap_angle(eta_left - HALF_PI * (1.0 - side))


def orbit_side(side_mode, rising, side_prev, eta_left, lam_rate):
    """The orbit side (+1 left, -1 right): chosen when avoidance switches on, else kept.

    ``rising`` is true at the step avoidance switches on; ``eta_left`` (rad) the
    left-side eta then, ``lam_rate`` (rad/s) the filtered LOS rate. Broadcasts.
    """
    near = 1.0 - 2.0 * (np.abs(eta_left) > HALF_PI)
    by_rate = 1.0 - 2.0 * (lam_rate < 0.0)
    m_near = side_mode == SIDE_NEAR
    m_rate = side_mode == SIDE_LOS_RATE
    chosen = m_near * near + m_rate * by_rate + (1.0 - m_near - m_rate) * 1.0
    fixed = side_mode == SIDE_LEFT
    return fixed * 1.0 + (1.0 - fixed) * (rising * chosen + (1.0 - rising) * side_prev)


@overload(orbit_side, inline="always")
def _orbit_side_compiled(side_mode, rising, side_prev, eta_left, lam_rate):
    """The same values for the compiled engine (scalars), with branches instead of selects.

    The select form keeps the side, and so eta, waiting on every step's bearing even for the
    thesis's fixed left side; the branches give it at once (all values are +-1, so each
    branch returns exactly what the arithmetic does).
    """
    if not isinstance(eta_left, types.Float):
        return None

    def impl(side_mode, rising, side_prev, eta_left, lam_rate):
        if side_mode == SIDE_LEFT:
            return 1.0
        if not rising:
            return side_prev
        if side_mode == SIDE_NEAR:
            return -1.0 if np.abs(eta_left) > HALF_PI else 1.0
        if side_mode == SIDE_LOS_RATE:
            return -1.0 if lam_rate < 0.0 else 1.0
        return 1.0

    return impl


@register_jitable
def los_avoidance_turn_rate(eta, gain):
    """Avoidance turn-rate command psi_ca' = -k * eta (rad/s); ``gain`` k in 1/s, ``eta`` in rad."""
    return -gain * eta


@register_jitable
def los_avoidance_from_bearing(bearing, gain):
    """The same law from a body-frame bearing beta (rad, obstacle left of the nose positive)."""
    return los_avoidance_turn_rate(eta_from_bearing(bearing), gain)
