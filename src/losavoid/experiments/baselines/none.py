"""Method ``none``: no avoidance, the path follower's commands as they are.

The reference for path deviation and time lost. Senses nothing.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from losavoid.methods import MethodParams, register_method


@register_method("none", senses="nothing", runs_in="harness")
class NoneParams(MethodParams):
    """No avoidance: the reference run for path deviation and time lost."""

    method: Literal["none"] = "none"

    def controller(self, setup):
        return _Follow(setup.n)


class _Follow:
    def __init__(self, n: int):
        self.off = np.zeros(n, bool)

    def step(self, obs):
        return obs.speed_nominal, obs.turn_nominal, self.off
