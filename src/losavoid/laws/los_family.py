"""The compiled unit every line-of-sight method shares, and their common parameters.

``LOS_UNIT`` (a :class:`~losavoid.methods.MethodUnit`): its record
:class:`LosRecord`, its state :class:`LosState` and its sensing and command
steps. ``los-ahead``, ``los-side``, ``los-near`` and ``los-size`` are each one
file that registers a parameter model with this unit and says how its
parameters fill the record (``to_record``); they share one compiled kernel,
so one batch may mix them (a sweep over ``avoidance.method``).
"""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal, NamedTuple

import numpy as np
from numba.extending import register_jitable
from pydantic import Field, model_validator

from losavoid.geometry import apparent_size, eta_from_bearing, wrap_angle
from losavoid.laws.avoidance import (
    SIDE_LEFT,
    SIDE_LOS_RATE,
    los_avoidance_turn_rate,
    orbit_eta,
    orbit_side,
)
from losavoid.laws.triggers import TRIGGER_KINDS, TRIGGER_SIZE, trigger_on
from losavoid.methods import MethodParams, MethodUnit

Pos = Annotated[float, Field(gt=0.0)]


@register_jitable
def los_rate_filter(lam_f, rate_f, tracking, lam_meas, dt, window):
    """One step of the fading-memory (alpha-beta) filter of the LOS angle and its rate.

    ``lam_meas = psi_r + beta`` (rad) is this step's reading; ``tracking``
    false starts the filter at it with rate 0. Gains ``alpha = 1 - theta^2``,
    ``beta = (1 - theta)^2`` with ``theta = exp(-dt / window)``. Returns the
    filtered angle (rad, not wrapped) and rate (rad/s). Used by ``los-side``.
    """
    theta = np.exp(-dt / window)
    a, b = 1.0 - theta * theta, (1.0 - theta) * (1.0 - theta)
    pred = lam_f + rate_f * dt
    resid = wrap_angle(lam_meas - pred)
    new_lam = pred + a * resid
    new_rate = rate_f + b * resid / dt
    return (
        tracking * new_lam + (1.0 - tracking) * lam_meas,
        tracking * new_rate + (1.0 - tracking) * 0.0,
    )


@register_jitable
def range_from_size(size, diameter):
    """The surface range (m) at which a ``diameter``-wide disc shows apparent ``size`` (rad).

    A size of 0 or less (nothing seen) gives about ``1e300`` m: never within any radius.
    Used by ``los-size``.
    """
    half = np.minimum(np.maximum(0.5 * size, 0.0), 0.5 * np.pi)
    r = 0.5 * diameter
    return r / np.maximum(np.sin(half), 1e-300) - r


class LosRecord(NamedTuple):
    """The parameters of every line-of-sight method (the engine's ``Batch.method`` row).

    The law ``psi_ca' = -k eta`` (``gain``, 1/s), its orbit-side rule
    (``side_mode``, ``laws.avoidance.SIDE_*``) with ``los-side``'s LOS-rate
    filter (``rate_window``, s; ``lookout``, m beyond the trigger's reach where
    the filter already reads bearings), and the trigger (``kind``,
    ``laws.triggers.TRIGGER_*``; radii in m; ``diameter``, m, the obstacle size
    the ``size`` trigger assumes). Read by name by ``laws.triggers.trigger_on``.
    """

    gain: float  # k, 1/s
    side_mode: int = SIDE_LEFT
    rate_window: float = 0.5  # s
    lookout: float = 0.0  # m
    kind: int = 0  # trigger kind
    detection_radius: float = 2.0  # R, m
    release_radius: float = 2.0  # m, >= R (= R: no hysteresis)
    diameter: float = 0.0  # m


class LosState(NamedTuple):
    """A line-of-sight method's state: trigger latch, orbit side, LOS filter, last eta.

    ``side`` +1 keeps the obstacle on the left, -1 on the right; ``lam``,
    ``lam_rate`` (rad, rad/s) the LOS-angle filter of ``los-side``, ``tracking``
    whether it runs; ``eta`` (rad) the last step's.
    """

    active: bool = False
    side: float = 1.0
    lam: float = 0.0
    lam_rate: float = 0.0
    tracking: bool = False
    eta: float = 0.0


@register_jitable
def los_init(rec):
    """The state at the start of a run (avoidance off, obstacle on the left)."""
    return LosState(False, 1.0, 0.0, 0.0, False, 0.0)


@register_jitable
def los_reach(rec):
    """(R, R_release, reach) in m: beyond ``reach`` a reading is ignored."""
    return (
        rec.detection_radius,
        rec.release_radius,
        max(rec.detection_radius, rec.release_radius) + rec.lookout,
    )


@register_jitable
def los_uses_size(rec):
    """Whether the method reads the apparent size (the ``size`` trigger, ``los-size``)."""
    return rec.kind == TRIGGER_SIZE


@register_jitable
def los_perceived_range(rec, rng, size):
    """The range (m) the method takes a reading at: from its size for ``los-size``."""
    if rec.kind == TRIGGER_SIZE:  # a camera: the range a known-size obstacle would be at
        if not np.isfinite(size):
            return np.inf
        return range_from_size(size, rec.diameter)
    return rng


@register_jitable(inline="always")  # it takes the readings' arrays: no call per step
def los_pick(rec, readings):
    """(index, range): the valid reading with a finite bearing nearest within reach (-1, inf)."""
    reach = los_reach(rec)[2]
    best, pick = np.inf, -1
    for j in range(len(readings.valid)):
        if readings.valid[j] and np.isfinite(readings.bearing[j]):
            r = los_perceived_range(rec, readings.range[j], readings.size[j])
            if r <= reach and (pick < 0 or r < best):
                best, pick = r, j
    return pick, best


@register_jitable
def los_sense(rec, state, readings, own):
    """Fold a step's readings in: ``los-side``'s LOS-rate filter (lambda = heading + bearing).

    ``own.heading`` is the heading when the readings were taken. Without a
    reading within reach the filter stops (it restarts at the next one).
    """
    lam, rate, tracking = state.lam, state.lam_rate, False
    if rec.side_mode == SIDE_LOS_RATE:
        j, _r = los_pick(rec, readings)
        if j >= 0:
            lam, rate = los_rate_filter(
                lam, rate, state.tracking, own.heading + readings.bearing[j], own.dt,
                rec.rate_window,
            )  # fmt: skip
            tracking = True
    return LosState(state.active, state.side, lam, rate, tracking, state.eta)


@register_jitable
def los_command(rec, state, readings, own, speed_tr, turn_tr):
    """The follower's commands plus ``active * (-k eta)``; the trigger on the nearest reading.

    The law sees only the bearing; the range (or, for ``los-size``, the range
    the apparent size gives) feeds only the trigger. The orbit side is chosen
    when avoidance switches on (``side_mode``) and kept while it is on. Returns
    ``(speed, turn_rate, active, state)``; the robot's limits come after.
    """
    j, rng = los_pick(rec, readings)
    bearing = readings.bearing[j] if j >= 0 else 0.0
    active = trigger_on(rec, rng, bearing, state.active)
    eta_left = eta_from_bearing(bearing)
    side = orbit_side(rec.side_mode, active > state.active, state.side, eta_left, state.lam_rate)
    eta = orbit_eta(eta_left, side)
    turn = turn_tr + active * los_avoidance_turn_rate(eta, rec.gain)
    return speed_tr, turn, active, LosState(active, side, state.lam, state.lam_rate,
                                            state.tracking, eta)  # fmt: skip


LOS_UNIT = MethodUnit(
    name="los",
    record=LosRecord,
    state=LosState,
    init_state=los_init,
    sense=los_sense,
    command=los_command,
    reach=los_reach,
    perceived_range=los_perceived_range,
    uses_size=los_uses_size,
    quiet_when_blind=True,
)


class LosFamilyParams(MethodParams):
    """Parameters every line-of-sight law shares: gain k (1/s) and the trigger's radii (m)."""

    gain: Annotated[float, Field(gt=0.0, description="k, 1/s")] = 1.5
    trigger: Literal["range", "range_ahead"] = "range"
    release_radius: Annotated[
        float | None, Field(gt=0.0, description="m, >= detection_radius: latch until beyond it")
    ] = None
    side_mode: ClassVar[int] = SIDE_LEFT  # the orbit-side rule (laws.avoidance.SIDE_*)

    @model_validator(mode="after")
    def _release(self):
        if self.release_radius is not None and self.release_radius < self.detection_radius:
            raise ValueError(
                f"release_radius {self.release_radius} < detection_radius {self.detection_radius}"
            )
        return self

    def to_record(self, scenario=None) -> LosRecord:
        """The unit's record of these parameters (no release radius: release at R)."""
        release = self.release_radius if self.release_radius is not None else self.detection_radius
        return LosRecord(
            self.gain,
            self.side_mode,
            kind=TRIGGER_KINDS[self.trigger],
            detection_radius=self.detection_radius,
            release_radius=release,
        )


__all__ = [
    "LOS_UNIT",
    "LosFamilyParams",
    "LosRecord",
    "LosState",
    "Pos",
    "apparent_size",
    "los_command",
    "los_init",
    "los_rate_filter",
    "los_sense",
    "range_from_size",
]
