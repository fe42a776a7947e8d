"""Method ``los-size``: the thesis's law triggered by apparent angular size, not range.

A camera sees the obstacle's bearing and its apparent angular size
``alpha = 2 asin(r / rho)`` (rad; ``r`` its radius, ``rho`` the distance to its
centre), never its range. Knowing the obstacle's ``diameter`` (m), the robot
switches avoidance on when ``alpha`` reaches the size a ``diameter``-wide
obstacle has at ``detection_radius`` from its surface,
``alpha_R = 2 asin((D/2) / (R + D/2))``, and off below the size at
``release_radius``. An obstacle larger than assumed triggers earlier, a smaller
one later; a point obstacle (radius 0) is never seen. The measured size carries
the bearing noise of each of the two edges (standard deviation ``sqrt(2)``
times the bearing noise). Orbit side fixed as in ``los``. Senses LOS angle +
size. Compiled in the engine.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from losavoid.laws.los_family import LOS_UNIT, LosFamilyParams, apparent_size, range_from_size
from losavoid.methods import register_method


@register_method(
    "los-size",
    senses="bearing+size",
    runs_in="engine",
    unit=LOS_UNIT,
    certify="as los, when the obstacle is the assumed size (detected at R)",
)
class LosSizeParams(LosFamilyParams):
    """LOS law triggered by the obstacle's apparent angular size (known diameter), no range."""

    method: Literal["los-size"] = "los-size"
    trigger: Literal["size"] = "size"
    diameter: Annotated[float, Field(gt=0.0, description="assumed obstacle diameter D, m")] = 0.4

    def to_record(self, scenario=None):
        """The family's record with the ``size`` trigger's assumed ``diameter`` (m)."""
        return super().to_record(scenario)._replace(diameter=self.diameter)


def size_threshold(diameter: float, surface_range: float) -> float:
    """Apparent size (rad) of a ``diameter``-wide disc whose surface is ``surface_range`` m away."""
    r = 0.5 * diameter
    return float(2.0 * np.arcsin(r / (surface_range + r)))


__all__ = ["LosSizeParams", "apparent_size", "range_from_size", "size_threshold"]
