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

from typing import Annotated, ClassVar, Literal

from pydantic import Field

from losavoid.laws.avoidance import SIDE_LOS_RATE
from losavoid.laws.los_family import LOS_UNIT, LosFamilyParams, los_rate_filter
from losavoid.methods import register_method


@register_method(
    "los-side",
    senses="bearing",
    runs_in="engine",
    unit=LOS_UNIT,
    certify="every entry eta (latched side: the law or its mirror image)",
)
class LosSideParams(LosFamilyParams):
    """LOS law whose orbit side follows the sign of the LOS rate at detection (latched)."""

    method: Literal["los-side"] = "los-side"
    rate_window: Annotated[
        float, Field(gt=0.0, description="s: time constant of the LOS-angle filter")
    ] = 0.5
    lookout: Annotated[
        float, Field(ge=0.0, description="m beyond detection_radius the filter starts reading")
    ] = 1.0
    side_mode: ClassVar[int] = SIDE_LOS_RATE

    def to_record(self, scenario=None):
        """The family's record with this filter's ``rate_window`` (s) and ``lookout`` (m)."""
        return (
            super().to_record(scenario)._replace(rate_window=self.rate_window, lookout=self.lookout)
        )


__all__ = ["LosSideParams", "los_rate_filter"]
