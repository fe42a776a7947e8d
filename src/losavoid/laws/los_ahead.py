"""Method ``los-ahead``: the thesis's law with the ``range_ahead`` trigger.

Avoidance is on while the obstacle is within range *and* in front
(``|beta| < pi/2``), so the robot turns back to its path once the obstacle is
abeam. Senses the line-of-sight angle only. Compiled in the engine.
"""

from __future__ import annotations

from typing import Literal

from losavoid.laws.los_family import LOS_UNIT, LosFamilyParams
from losavoid.methods import register_method


@register_method(
    "los-ahead",
    senses="bearing",
    runs_in="engine",
    unit=LOS_UNIT,
    certify="not covered: releases inside R when the obstacle is abeam",
)
class LosAheadParams(LosFamilyParams):
    """The thesis's law with trigger ``range_ahead`` (on only while the obstacle is ahead)."""

    method: Literal["los-ahead"] = "los-ahead"
    trigger: Literal["range_ahead"] = "range_ahead"


__all__ = ["LosAheadParams"]
