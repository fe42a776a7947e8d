"""Method ``los-side``: the orbit side chosen at detection from the sign of the LOS rate.

The thesis's law keeps the obstacle on the left, ``eta = wrap(psi_r - (lambda -
pi/2))``. Keeping it on the right is the mirror law, ``eta = wrap(psi_r -
(lambda + pi/2))``; both are ``psi_ca' = -k eta``. At the instant avoidance
switches on, ``los-side`` looks at which way the line of sight has been
turning over the last ``rate_window`` seconds (``lambda = psi_r + beta``: the
bearing plus the robot's own heading, which odometry gives):

* ``lambda`` turning counter-clockwise (``lambda' >= 0``): the obstacle drifts
  to the robot's left, so keep it on the **left** (turn right, away from it);
* turning clockwise: it drifts to the right, so keep it on the **right** (turn
  left): the robot passes behind an obstacle crossing from its left instead of
  turning into it.

The side is latched until avoidance releases. Senses the LOS angle only.
Compiled in the engine.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from numba.extending import register_jitable
from pydantic import Field

from losavoid.geometry import wrap_angle
from losavoid.laws.los import LosFamilyParams
from losavoid.methods import register_method


@register_method("los-side", senses="bearing", runs_in="engine")
class LosSideParams(LosFamilyParams):
    """LOS law whose orbit side follows the sign of the LOS rate at detection (latched)."""

    method: Literal["los-side"] = "los-side"
    rate_window: Annotated[
        float, Field(gt=0.0, description="s: time constant of the LOS-angle filter")
    ] = 0.5
    lookout: Annotated[
        float, Field(ge=0.0, description="m beyond detection_radius the filter starts reading")
    ] = 1.0


@register_jitable
def los_rate_filter(lam_f, rate_f, tracking, lam_meas, dt, window):
    """One step of the fading-memory (alpha-beta) filter of the LOS angle and its rate.

    ``lam_meas = psi_r + beta`` (rad) is this step's reading; ``tracking``
    false starts the filter at it with rate 0. Gains ``alpha = 1 - theta^2``,
    ``beta = (1 - theta)^2`` with ``theta = exp(-dt / window)``. Returns the
    filtered angle (rad, not wrapped) and rate (rad/s).
    """
    theta = np.exp(-dt / window)
    a, b = 1.0 - theta * theta, (1.0 - theta) * (1.0 - theta)
    pred = lam_f + rate_f * dt
    resid = wrap_angle(lam_meas - pred)
    new_lam = pred + a * resid
    new_rate = rate_f + b * resid / dt
    return (
        tracking * new_lam + (1.0 - tracking) * lam_meas,
        tracking * new_rate + (1.0 - tracking) * 0.0,
    )


__all__ = ["LosSideParams", "los_rate_filter"]
