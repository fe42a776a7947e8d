"""Angles and robot-obstacle relative kinematics.

Conventions (docs/theory.md, fixed): metres, seconds, radians, counter-clockwise
positive, inertial x-axis as zero heading.

* ``lambda = atan2(y_o - y_r, x_o - x_r)``: line-of-sight (LOS) angle from the
  robot to the obstacle, inertial frame.
* ``eta = wrap(psi_r - (lambda - pi/2))`` in [-pi, pi): ``eta = 0`` means the
  robot moves perpendicular to the LOS with the obstacle on its left;
  ``eta = +pi/2`` means it heads straight at the obstacle.
* ``beta = wrap(lambda - psi_r)``: body-frame bearing of the obstacle (left of
  the nose positive), so ``eta = wrap(pi/2 - beta)``.

Every function is plain numpy arithmetic on floats or arrays (they broadcast),
and compiles unchanged with numba, which the batched engine relies on.
"""

from __future__ import annotations

import numpy as np
from numba import types
from numba.extending import overload, register_jitable

HALF_PI = 0.5 * np.pi
TWO_PI = 2.0 * np.pi
INV_TWO_PI = 1.0 / TWO_PI


def wrap_angle(angle):
    """Wrap an angle (rad) to [-pi, pi).

    Written with ``floor`` rather than ``%``: the same result, and several
    times cheaper in compiled code (Python's modulo semantics cost a branch).
    """
    return angle - TWO_PI * np.floor((angle + np.pi) * INV_TWO_PI)


# Inside this band floor((angle + pi) / 2 pi) is surely 0, so wrap_angle returns angle itself
# (angle - 0.0: the same bits, -0.0 included). The margin is far above the rounding of the sum.
_WRAP_SAFE = np.pi - 1e-9


@overload(wrap_angle, inline="always")
def _wrap_angle_compiled(angle):
    """The same values for the compiled engine: a predicted branch where nothing wraps.

    Most angles the loop wraps are in range already; the floor-based formula then costs
    a chain of add, multiply, round and subtract on the step's critical path, the
    branch costs nothing. Arrays take the formula.
    """
    if isinstance(angle, types.Float):

        def impl(angle):
            if -_WRAP_SAFE < angle < _WRAP_SAFE:
                return angle
            return angle - TWO_PI * np.floor((angle + np.pi) * INV_TWO_PI)

        return impl

    def impl_any(angle):
        return angle - TWO_PI * np.floor((angle + np.pi) * INV_TWO_PI)

    return impl_any


@register_jitable
def los_angle(x_r, y_r, x_o, y_o):
    """Line-of-sight angle lambda (rad) from robot (x_r, y_r) to obstacle (x_o, y_o), metres."""
    return np.arctan2(y_o - y_r, x_o - x_r)


@register_jitable
def eta_from_los(heading, los):
    """eta = wrap(psi_r - (lambda - pi/2)) (rad), docs/theory.md eq. 2.11."""
    return wrap_angle(heading - los + HALF_PI)


@register_jitable
def eta_from_bearing(bearing):
    """eta from the body-frame bearing beta (rad, obstacle left of the nose positive).

    ``eta = wrap(pi/2 - beta)``: the law needs no inertial heading.
    """
    return wrap_angle(HALF_PI - bearing)


@register_jitable
def bearing_from_los(heading, los):
    """Body-frame bearing beta = wrap(lambda - psi_r) (rad)."""
    return wrap_angle(los - heading)


@register_jitable
def distance(x_r, y_r, x_o, y_o):
    """Euclidean range d (m) between robot and obstacle centres."""
    return np.hypot(x_o - x_r, y_o - y_r)


@register_jitable
def range_rate(speed_r, eta, speed_o, heading_o, heading_r):
    """d' (m/s), docs/theory.md eq. 2.25: ``-Vr sin(eta) + Vo sin(eta + psi_o - psi_r)``."""
    return -speed_r * np.sin(eta) + speed_o * np.sin(eta + heading_o - heading_r)


@register_jitable
def los_rate(d, speed_r, eta, speed_o, heading_o, heading_r):
    """lambda' (rad/s), docs/theory.md eq. 2.23.

    ``lambda' = (Vr cos(eta) - Vo cos(eta + psi_o - psi_r)) / d``.
    """
    return (speed_r * np.cos(eta) - speed_o * np.cos(eta + heading_o - heading_r)) / d


@register_jitable
def eta_rate(d, speed_r, turn_rate_r, eta, speed_o, heading_o, heading_r):
    """eta' (rad/s), docs/theory.md eq. 2.24 with the corrected sign on the obstacle term.

    ``eta' = psi_r' - Vr cos(eta)/d + Vo cos(eta + psi_o - psi_r)/d``.
    """
    return turn_rate_r - los_rate(d, speed_r, eta, speed_o, heading_o, heading_r)


@register_jitable
def apparent_size(surface_range, radius):
    """Apparent angular size (rad) of a disc of ``radius`` (m) whose surface is that far (m)."""
    rho = np.maximum(surface_range + radius, radius)
    return 2.0 * np.arcsin(np.minimum(radius / np.maximum(rho, 1e-12), 1.0))
