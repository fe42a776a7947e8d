"""The line-of-sight-angle avoidance law (thesis eq. 2.17).

    psi_ca' = -k * eta,   eta = wrap(psi_r - (lambda - pi/2)) = wrap(pi/2 - beta)

``eta = 0`` is flight perpendicular to the line of sight with the obstacle on
the LEFT; the law drives eta to 0, so the robot passes the obstacle keeping it
on its left (it turns clockwise, to the right, on a head-on encounter where
eta = +pi/2). The law sees only an angle: no obstacle position or velocity.
"""

from __future__ import annotations

from typing import NamedTuple

from numba.extending import register_jitable

from losavoid.geometry import eta_from_bearing


class LosLaw(NamedTuple):
    """Parameters of the LOS law (read by ``losavoid.laws.supervisor.supervisor_step``)."""

    gain: float  # k, 1/s


@register_jitable
def los_avoidance_turn_rate(eta, gain):
    """Avoidance turn-rate command psi_ca' = -k * eta (rad/s); ``gain`` k in 1/s, ``eta`` in rad."""
    return -gain * eta


@register_jitable
def los_avoidance_from_bearing(bearing, gain):
    """The same law from a body-frame bearing beta (rad, obstacle left of the nose positive)."""
    return los_avoidance_turn_rate(eta_from_bearing(bearing), gain)
