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
from pydantic import Field

from losavoid.experiments.baselines.mapping import nominal_velocity, unicycle_commands
from losavoid.methods import MethodParams, register_method


@register_method("apf", senses="position+velocity", runs_in="harness")
class ApfParams(MethodParams):
    """Artificial potential field: nominal velocity plus obstacle repulsion."""

    method: Literal["apf"] = "apf"
    gain: Annotated[float, Field(gt=0.0, description="repulsion gain, m^3/s")] = 0.05
    min_clearance: Annotated[float, Field(gt=0.0, description="m")] = 0.02

    def controller(self, setup):
        return _Apf(self, setup)


class _Apf:
    def __init__(self, p: ApfParams, setup):
        self.p, self.setup = p, setup

    def step(self, obs):
        s, p = self.setup, self.p
        nom = nominal_velocity(obs.heading, obs.speed_nominal, obs.turn_nominal, s.heading_gain)
        d = np.hypot(obs.rel_pos[..., 0], obs.rel_pos[..., 1])
        clear = np.maximum(d - obs.radius - s.safety[:, None], p.min_clearance)
        R = p.detection_radius
        mag = np.where(obs.visible & (clear < R), p.gain * (1 / clear - 1 / R) / clear**2, 0.0)
        away = -obs.rel_pos / np.maximum(d, 1e-9)[..., None]
        u = nom + np.sum(mag[..., None] * away, axis=1)
        active = np.any(mag > 0.0, axis=1)
        speed, turn = unicycle_commands(u, obs.heading, s.heading_gain)
        return (
            np.where(active, speed, obs.speed_nominal),
            np.where(active, turn, obs.turn_nominal),
            active,
        )
