"""When avoidance is on.

Triggers are pure functions of the measurement and the previous latch (the
trigger's whole state), so a batch of robots and a replay both work.

* ``range`` (thesis): on while ``d <= R``. With a release radius
  ``R_release > R`` it latches: on at ``d <= R``, off only when ``d > R_release``.
* ``range_ahead``: as ``range``, and only while the obstacle is in front,
  ``|beta| < pi/2`` (beta the body-frame bearing). Avoidance releases as soon as
  the obstacle is abeam or behind, so the robot turns back to its path sooner.

Missing measurements are ``d = inf`` and never trigger.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba.extending import register_jitable

from losavoid.geometry import HALF_PI

TRIGGER_RANGE = 0
TRIGGER_RANGE_AHEAD = 1
TRIGGER_KINDS = {"range": TRIGGER_RANGE, "range_ahead": TRIGGER_RANGE_AHEAD}


class Trigger(NamedTuple):
    """Trigger parameters (read by :func:`trigger_on`)."""

    kind: int  # TRIGGER_RANGE or TRIGGER_RANGE_AHEAD
    detection_radius: float  # R, m
    release_radius: float  # m, >= R (= R: no hysteresis)


@register_jitable
def range_trigger(d, active_prev, detection_radius, release_radius):
    """Range trigger with hysteresis: on at d <= R, held while d <= R_release (m)."""
    return (d <= detection_radius) | (active_prev & (d <= release_radius))


@register_jitable
def avoidance_trigger(kind, d, bearing, active_prev, detection_radius, release_radius):
    """Trigger of either kind (code ``TRIGGER_RANGE`` or ``TRIGGER_RANGE_AHEAD``); returns bool."""
    in_range = range_trigger(d, active_prev, detection_radius, release_radius)
    ahead = (np.abs(bearing) < HALF_PI) | (kind == TRIGGER_RANGE)
    return in_range & ahead


@register_jitable
def trigger_on(trigger, d, bearing, active_prev):
    """:func:`avoidance_trigger` with its parameters from a :class:`Trigger` record."""
    return avoidance_trigger(
        trigger.kind, d, bearing, active_prev, trigger.detection_radius, trigger.release_radius
    )
