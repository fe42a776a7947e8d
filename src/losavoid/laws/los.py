"""Method ``los``: the thesis's law, ``psi_ca' = -k eta`` with the obstacle kept on the left.

Senses the line-of-sight angle only (the range reading feeds the trigger and
nothing else). Compiled in the engine, as every line-of-sight method, by the
unit of ``losavoid.laws.los_family``.
"""

from __future__ import annotations

from typing import Literal

from losavoid.laws.los_family import LOS_UNIT, LosFamilyParams, Pos
from losavoid.methods import register_method


@register_method(
    "los", senses="bearing", runs_in="engine", unit=LOS_UNIT, certify="every entry eta"
)
class LosParams(LosFamilyParams):
    """The thesis's law: orbit side fixed (obstacle on the left), trigger ``range``."""

    method: Literal["los"] = "los"


__all__ = ["LosFamilyParams", "LosParams", "Pos"]
