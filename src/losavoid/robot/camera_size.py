"""The apparent size the runtime hands the supervisor, from the pose source (until a camera does).

A camera measures the obstacle's apparent angular size; with a motion-capture
pose source the runtime computes the size such a camera would see from the
robot's and the obstacle's poses and the obstacle's radius in the scenario,
``theta = 2 asin(r / rho)`` (rad, ``rho`` the centre distance), so the
size-based methods (``los-size``, ``los-ttc``) run on a robot exactly as in
simulation. A point obstacle (radius 0) or none in sight has no size (nan).
"""

from __future__ import annotations

import math

from losavoid.laws.los_size import apparent_size


def apparent_size_from_poses(surface_range: float, radius: float) -> float:
    """Apparent angular size (rad) of a disc of ``radius`` (m) whose surface is that far (m).

    nan when nothing is seen (``surface_range`` not finite) or the obstacle is a point.
    """
    if not math.isfinite(surface_range) or not radius > 0.0:
        return math.nan
    return float(apparent_size(surface_range, radius))


__all__ = ["apparent_size_from_poses"]
