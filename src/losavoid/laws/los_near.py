"""Method ``los-near``: at detection, the orbit side whose ``|eta|`` is smaller (latched).

With the obstacle kept on the left, ``eta_L = wrap(psi_r - (lambda - pi/2))``;
on the right, ``eta_R = wrap(psi_r - (lambda + pi/2)) = wrap(eta_L - pi)``.
At the instant avoidance switches on the law takes the side with the smaller
``|eta|`` (the left one on a tie), so the entry value obeys ``|eta| <= pi/2``:
the fixed side's worst entry, the obstacle abeam on the right with ``eta``
near ``pi``, where the law swings the robot across the obstacle's line of
sight, cannot happen. Latched until release. Senses the LOS angle only.
Compiled in the engine.
"""

from __future__ import annotations

from typing import ClassVar, Literal

from losavoid.laws.avoidance import SIDE_NEAR
from losavoid.laws.los_family import LOS_UNIT, LosFamilyParams
from losavoid.methods import register_method


@register_method(
    "los-near",
    senses="bearing",
    runs_in="engine",
    unit=LOS_UNIT,
    certify="entries with |eta| <= pi/2 (the side choice guarantees it)",
)
class LosNearParams(LosFamilyParams):
    """LOS law on the side with the smaller |eta| at detection (latched)."""

    method: Literal["los-near"] = "los-near"
    side_mode: ClassVar[int] = SIDE_NEAR


__all__ = ["LosNearParams"]
