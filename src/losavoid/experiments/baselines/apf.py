"""Method ``apf``: an artificial potential field around the follower's nominal velocity.

Senses each seen obstacle's relative position (its velocity is not used).
The desired planar velocity is the follower's nominal velocity plus, for
each seen obstacle, a repulsion away from it (Khatib's FIRAS form on the
clearance ``s = d - r_o - safety_distance``, floored at ``min_clearance``)::

    F = gain * (1/s - 1/R) / s^2 * (p_r - p_o) / |p_r - p_o|     for s < R

with ``R`` the detection radius; the sum is mapped to the unicycle by
``baselines.mapping.unicycle_commands``. A field has the usual local minima: an
obstacle dead ahead on the path gives a repulsion opposite to the nominal
velocity, and the robot slows rather than steers until noise or geometry
breaks the symmetry.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from numba.extending import register_jitable
from pydantic import Field

from losavoid.experiments.baselines.mapping import nominal_xy, unicycle_command
from losavoid.methods import MethodParams, register_method


@register_method("apf", senses="position+velocity", runs_in="harness")
class ApfParams(MethodParams):
    """Artificial potential field: nominal velocity plus obstacle repulsion."""

    method: Literal["apf"] = "apf"
    gain: Annotated[float, Field(gt=0.0, description="repulsion gain, m^3/s")] = 0.05
    min_clearance: Annotated[float, Field(gt=0.0, description="m")] = 0.02

    def compiled(self) -> np.ndarray:
        """The compiled step's parameters: ``(gain, min_clearance)``."""
        return np.array([self.gain, self.min_clearance])


@register_jitable
def apf_command(cp, heading, v_nom, w_nom, rx, ry, radius, visible, kh, safety, reach):
    """One robot's ``(speed, turn rate, active)`` (m/s, rad/s); the harness's compiled step.

    ``cp`` the record of :meth:`ApfParams.compiled` (``gain, min_clearance``); ``rx, ry,
    radius, visible`` (M,) each obstacle's relative position and radius (m) and whether it
    is seen; ``kh`` the follower's heading gain (1/s), ``safety`` dsf (m), ``reach`` the
    detection radius R (m). No repulsion: the follower's commands, off.
    """
    gain, min_clear = cp[0], cp[1]
    fx, fy = 0.0, 0.0
    active = False
    for j in range(visible.shape[0]):
        d = np.hypot(rx[j], ry[j])
        clear = max(d - radius[j] - safety, min_clear)
        if visible[j] and clear < reach:
            mag = gain * (1 / clear - 1 / reach) / clear**2
            active = active or mag > 0.0
            dd = max(d, 1e-9)
            fx += mag * (-rx[j] / dd)
            fy += mag * (-ry[j] / dd)
    if not active:
        return v_nom, w_nom, False
    nx, ny = nominal_xy(heading, v_nom, w_nom, kh)
    v, w = unicycle_command(nx + fx, ny + fy, heading, kh)
    return v, w, True
