"""Method ``slow-down``: a small compiled method from outside the package (one file).

While obstacles are seen within ``detection_radius`` it commands ``slow_factor``
times the follower's speed once for each of them, and turns away from the nearest
one's side at ``turn_rate`` (rad/s); otherwise the follower's commands. Senses the bearing
(and the range, for its radius). The registration at the bottom is all it takes.
"""

from __future__ import annotations

from typing import Annotated, Literal, NamedTuple

import numpy as np
from numba.extending import register_jitable
from pydantic import Field

from losavoid.methods import MethodParams, MethodUnit, register_method


class SlowRecord(NamedTuple):
    """The method's parameters as the kernel reads them."""

    detection_radius: float  # m
    slow_factor: float  # -
    turn_rate: float  # rad/s


class SlowState(NamedTuple):
    """Whether it was slowing at the last step, and how many steps it has so far (-)."""

    active: bool = False
    steps_on: int = 0


@register_jitable
def slow_init(rec):
    return SlowState(False, 0)


@register_jitable
def slow_reach(rec):
    return rec.detection_radius, rec.detection_radius, rec.detection_radius


@register_jitable
def slow_perceived_range(rec, rng, size):
    return rng


@register_jitable
def slow_uses_size(rec):
    return False


@register_jitable
def slow_sense(rec, state, readings, own):
    return state


@register_jitable
def slow_command(rec, state, readings, own, speed_tr, turn_tr):
    best, bearing, factor = np.inf, 0.0, 1.0
    for j in range(len(readings.valid)):
        r = readings.range[j]
        if readings.valid[j] and r <= rec.detection_radius:
            factor *= rec.slow_factor  # once per obstacle seen
            if r < best:
                best, bearing = r, readings.bearing[j]
    on = best <= rec.detection_radius
    if not on:
        return speed_tr, turn_tr, False, SlowState(False, state.steps_on)
    away = -rec.turn_rate if bearing > 0.0 else rec.turn_rate
    return factor * speed_tr, turn_tr + away, True, SlowState(True, state.steps_on + 1)


SLOW_UNIT = MethodUnit(
    name="slow-down",
    record=SlowRecord,
    state=SlowState,
    init_state=slow_init,
    sense=slow_sense,
    command=slow_command,
    reach=slow_reach,
    perceived_range=slow_perceived_range,
    uses_size=slow_uses_size,
    quiet_when_blind=True,
)


@register_method("slow-down", senses="bearing", runs_in="engine", unit=SLOW_UNIT)
class SlowDownParams(MethodParams):
    """Slow down and turn away while an obstacle is within the detection radius."""

    method: Literal["slow-down"] = "slow-down"
    slow_factor: Annotated[float, Field(gt=0.0, le=1.0, description="speed fraction")] = 0.5
    turn_rate: Annotated[float, Field(ge=0.0, description="rad/s away")] = 0.6

    def to_record(self, scenario=None) -> SlowRecord:
        return SlowRecord(self.detection_radius, self.slow_factor, self.turn_rate)
