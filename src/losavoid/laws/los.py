"""Method ``los``: the thesis's law, ``psi_ca' = -k eta`` with the obstacle kept on the left.

Senses the line-of-sight angle only (the range reading feeds the trigger and
nothing else). Compiled in the engine (``losavoid.sim.engine``).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from losavoid.methods import MethodParams, register_method

Pos = Annotated[float, Field(gt=0.0)]


class LosFamilyParams(MethodParams):
    """Parameters every line-of-sight law shares: gain k (1/s) and the trigger's radii (m)."""

    gain: Annotated[float, Field(gt=0.0, description="k, 1/s")] = 1.5
    trigger: Literal["range", "range_ahead"] = "range"
    release_radius: Annotated[
        float | None, Field(gt=0.0, description="m, >= detection_radius: latch until beyond it")
    ] = None

    @model_validator(mode="after")
    def _release(self):
        if self.release_radius is not None and self.release_radius < self.detection_radius:
            raise ValueError(
                f"release_radius {self.release_radius} < detection_radius {self.detection_radius}"
            )
        return self


@register_method("los", senses="bearing", runs_in="engine")
class LosParams(LosFamilyParams):
    """The thesis's law: orbit side fixed (obstacle on the left), trigger ``range``."""

    method: Literal["los"] = "los"


__all__ = ["LosFamilyParams", "LosParams", "Pos"]
