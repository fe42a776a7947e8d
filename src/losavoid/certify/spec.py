"""The certification spec file: robot bounds, obstacle bound, safety distance, law gains.

Units are SI throughout: metres, seconds, radians, rad/s. The keys follow docs/theory.md:

    robot:
      speed_min: 0.2                # Vr_min, m/s (> 0: the theorem divides by it)
      speed_max: 0.5                # Vr_max, m/s
      turn_rate_limit: 2.0          # |psi_r'| saturation of the commanded turn rate, rad/s
      tracking_turn_rate_bound: 0.2 # b: |psi_tr'| <= b, rad/s
      speed_error: 0.0              # dv, m/s (the speed range above already bounds the true speed)
      turn_rate_error: 0.05         # dpsi: |psi_r' - psi_c'| <= dpsi, rad/s
    obstacle: {speed_max: 0.05}     # Vo_max, m/s
    safety_distance: 0.3            # dsf, m
    detection_radius: 2.0           # R, m
    law: {gain: 5.0, dd: 0.5, cd: 0.3, lambda_v: 0.1}  # k 1/s, dd rad, cd rad, lambda_v 1/s
    entry_angle: 0.0                # optional eta(t0), rad, used by condition (2.18)
    reach: {n_d: 400, n_eta: 720}   # optional grid options for the reachability solve

Every model forbids unknown keys; :func:`load_spec` turns a validation failure into a
:class:`SpecError` whose message is one line naming the field path and the offending value.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import ConfigDict, Field, ValidationError, model_validator

from losavoid.io.nobool import NoBoolNumbers
from losavoid.io.size_caps import reach_grid_problem
from losavoid.io.yamlio import read_yaml, shorten


class _Strict(NoBoolNumbers):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)  # every number finite


class RobotBounds(_Strict):
    """Robot speed and turn-rate bounds (m/s, rad/s)."""

    speed_min: float = Field(gt=0.0, description="Vr_min, m/s")
    speed_max: float = Field(gt=0.0, description="Vr_max, m/s")
    turn_rate_limit: float = Field(gt=0.0, description="turn-rate saturation, rad/s")
    tracking_turn_rate_bound: float = Field(0.0, ge=0.0, description="b, rad/s")
    speed_error: float = Field(0.0, ge=0.0, description="dv, m/s")
    turn_rate_error: float = Field(0.0, ge=0.0, description="dpsi, rad/s")

    @model_validator(mode="after")
    def _ordered(self) -> RobotBounds:
        if self.speed_max < self.speed_min:
            raise ValueError(
                f"speed_max ({self.speed_max}) must be >= speed_min ({self.speed_min})"
            )
        return self


class ObstacleBounds(_Strict):
    """Obstacle speed bound Vo_max (m/s); its heading is arbitrary."""

    speed_max: float = Field(ge=0.0, description="Vo_max, m/s")


class LawGains(_Strict):
    """Avoidance gain k (1/s) and the proof's design constants dd, cd (rad), lambda_v (1/s)."""

    gain: float = Field(gt=0.0, description="k, 1/s")
    dd: float = Field(gt=0.0, description="dd, rad")
    cd: float = Field(gt=0.0, description="cd, rad")
    lambda_v: float = Field(ge=0.0, description="lambda_v, 1/s")


MAX_STEP = 2.0  # s: ten times the default abstraction step; each step is face-lifted in
# sub-steps of about 0.025 s, so a longer step costs minutes and certifies less


class ReachOptions(_Strict):
    """Grid options of the reachability solve (see :mod:`losavoid.certify.reach`)."""

    n_d: int = Field(400, ge=8, description="cells along d")
    n_eta: int = Field(720, ge=16, description="cells along eta (full circle)")
    d_min: float | None = Field(None, gt=0.0, description="lowest d of the grid, m")
    step: float | None = Field(
        None, gt=0.0, le=MAX_STEP, description="abstraction time step, s (at most 2 s)"
    )
    refine: int = Field(
        0, ge=0, le=3, description="levels of refinement where the value jumps (0: uniform)"
    )
    refine_threshold: float | None = Field(
        None, gt=0.0, description="jump between neighbouring cells that splits them, m"
    )

    @model_validator(mode="after")
    def _fits(self) -> ReachOptions:
        too_big = reach_grid_problem(self.n_d, self.n_eta)
        if too_big:
            raise ValueError(too_big)
        return self


class CertifySpec(_Strict):
    """A robot/law certification problem."""

    robot: RobotBounds
    obstacle: ObstacleBounds
    safety_distance: float = Field(gt=0.0, description="dsf, m")
    detection_radius: float = Field(gt=0.0, description="R, m")
    law: LawGains | None = None
    entry_angle: float = Field(0.0, ge=-3.141592653589794, le=3.141592653589794)
    reach: ReachOptions = Field(default_factory=ReachOptions)

    @model_validator(mode="after")
    def _radius(self) -> CertifySpec:
        if self.detection_radius <= self.safety_distance:
            raise ValueError(
                f"detection_radius ({self.detection_radius}) must exceed "
                f"safety_distance ({self.safety_distance})"
            )
        d_min = self.reach.d_min
        if d_min is not None and d_min >= self.detection_radius:
            raise ValueError(
                f"reach.d_min ({d_min}) must be below detection_radius "
                f"({self.detection_radius}): the grid runs from d_min up to R"
            )
        return self

    def with_law(self, law: LawGains) -> CertifySpec:
        """A copy with the given gains."""
        return self.model_copy(update={"law": law})

    def gain_or(self, gain: float | None) -> float:
        """``gain`` (k, 1/s), or the spec's ``law.gain`` when None: the one place certify
        falls back to the spec's gain."""
        if gain is not None:
            return float(gain)
        if self.law is None:
            raise ValueError("no gain: give law.gain in the spec or pass gain=")
        return float(self.law.gain)

    @property
    def obstacle_speed(self) -> float:
        """The obstacle speed bound Vo_max (m/s): the file's ``obstacle.speed_max``. In code the
        bound is called ``obstacle_speed`` everywhere (records, parameters, ``ReachProblem``)."""
        return float(self.obstacle.speed_max)

    def obstacle_speed_or(self, speed: float | None) -> float:
        """``speed`` (m/s), or the spec's bound :attr:`obstacle_speed` when None: the one place
        certify falls back to the spec's obstacle speed."""
        return self.obstacle_speed if speed is None else float(speed)

    def with_obstacle_speed(self, speed: float) -> CertifySpec:
        """A copy with ``obstacle.speed_max = speed`` (m/s)."""
        return self.model_copy(update={"obstacle": ObstacleBounds(speed_max=speed)})


class SpecError(ValueError):
    """A spec file failed to load; the message is one line (field path and value)."""


def _format_error(err: ValidationError) -> str:
    first = err.errors()[0]
    loc = ".".join(str(p) for p in first["loc"]) or "<root>"
    value = first.get("input")
    msg = first["msg"].removeprefix("Value error, ")
    if isinstance(value, dict):
        return f"{loc}: {msg}"
    return f"{loc}: {msg} (value: {shorten(value)})"


def parse_spec(data: Any) -> CertifySpec:
    """Validate a mapping into a :class:`CertifySpec`; raise :class:`SpecError` on failure."""
    if not isinstance(data, dict):
        raise SpecError(f"<root>: expected a mapping, got {type(data).__name__}")
    try:
        return CertifySpec.model_validate(data)
    except ValidationError as err:
        raise SpecError(_format_error(err)) from None


def load_spec(path: str | Path) -> CertifySpec:
    """Read a YAML spec file; raise :class:`SpecError` (one line) on any problem."""
    path = Path(path)
    data = read_yaml(path, SpecError)
    return parse_spec(data)
