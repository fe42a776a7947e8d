"""Method ``none``: no avoidance, the path follower's commands as they are.

The reference for path deviation and time lost. Senses nothing. Its step (the
follower's commands) is the compiled harness's code ``NONE`` (``harness_kernel``).
"""

from __future__ import annotations

from typing import Literal

from losavoid.methods import MethodParams, register_method


@register_method("none", senses="nothing", runs_in="harness")
class NoneParams(MethodParams):
    """No avoidance: the reference run for path deviation and time lost."""

    method: Literal["none"] = "none"
