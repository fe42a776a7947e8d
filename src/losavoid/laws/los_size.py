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
from numba.extending import register_jitable
from pydantic import Field

from losavoid.laws.los import LosFamilyParams
from losavoid.methods import register_method


@register_method("los-size", senses="bearing+size", runs_in="engine")
class LosSizeParams(LosFamilyParams):
    """LOS law triggered by the obstacle's apparent angular size (known diameter), no range."""

    method: Literal["los-size"] = "los-size"
    trigger: Literal["size"] = "size"
    diameter: Annotated[float, Field(gt=0.0, description="assumed obstacle diameter D, m")] = 0.4


@register_jitable
def apparent_size(surface_range, radius):
    """Apparent angular size (rad) of a disc of ``radius`` (m) whose surface is that far (m)."""
    rho = np.maximum(surface_range + radius, radius)
    return 2.0 * np.arcsin(np.minimum(radius / np.maximum(rho, 1e-12), 1.0))


@register_jitable
def range_from_size(size, diameter):
    """The surface range (m) at which a ``diameter``-wide disc shows apparent ``size`` (rad).

    A size of 0 or less (nothing seen) gives about ``1e300`` m: never within any radius.
    """
    half = np.minimum(np.maximum(0.5 * size, 0.0), 0.5 * np.pi)
    r = 0.5 * diameter
    return r / np.maximum(np.sin(half), 1e-300) - r


def size_threshold(diameter: float, surface_range: float) -> float:
    """Apparent size (rad) of a ``diameter``-wide disc whose surface is ``surface_range`` m away."""
    r = 0.5 * diameter
    return float(2.0 * np.arcsin(r / (surface_range + r)))


__all__ = ["LosSizeParams", "apparent_size", "range_from_size", "size_threshold"]
