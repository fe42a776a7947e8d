"""Sweep files: a base scenario, parameter axes, trials per point, a root seed.

A sweep file is YAML, parsed into :class:`SweepSpec` (pydantic, unknown keys
rejected)::

    name: speed-ratio-x-gain
    base: thesis-3                 # built-in scenario name, or a scenario file
                                   # (a relative path is read relative to this file)
    fixed:                         # overrides applied to every trial (optional)
      duration: 20.0
      sensor.bearing_noise: 0.02
    axes:                          # one entry per parameter, in this order
      obstacles.0.speed_ratio: {values: [0.5, 0.8, 1.0]}      # grid
      avoidance.gain: {linspace: [0.5, 3.0, 6]}               # grid: start, stop, num
      obstacles.0.heading: {uniform: {low: -3.14, high: 3.14}} # drawn per trial
      avoidance.detection_radius: {normal: {mean: 2.0, std: 0.2}}
      robot.speed: {choice: {values: [0.5, 1.0], p: [0.5, 0.5]}}
    trials: 200                    # trials per grid point
    seed: 20261214                 # root seed
    chunk_size: 5000               # trials per chunk (optional; results do not depend on it)
    record: [0, 1234]              # keep these trials' trajectories (optional)

**Parameters** are dotted paths into the scenario (``avoidance.gain``,
``obstacles.0.velocity.x``, ``sensor.bearing_noise``, ``robot.speed``; list
items by index). Each trial's scenario is re-built and re-validated, so a bad
value is reported with its path. Besides the scenario's own fields, every
obstacle offers **derived** parameters (applied after the plain ones, in this
order):

* ``obstacles.<i>.heading``: direction of a constant-velocity obstacle's
  velocity (rad), speed kept;
* ``obstacles.<i>.speed``: its speed (m/s), heading kept (for ``waypoints``,
  ``pursuit`` and ``intercept`` obstacles this is their own ``speed`` field);
* ``obstacles.<i>.speed_ratio``: its speed divided by the trial's commanded
  robot speed ``robot.speed`` (after overrides), heading kept;
* ``obstacles.<i>.collision_time`` (s) and ``obstacles.<i>.miss_distance`` (m,
  default 0): place a constant-velocity obstacle's start on a collision course.
  If the robot held its start heading at cruise speed, it would be at point
  ``P`` at ``collision_time``; the obstacle's start is moved so that it passes
  ``P`` shifted by ``miss_distance`` to the robot's left (negative: right) at
  that same time, with its (possibly overridden) velocity. Sweeping heading,
  speed ratio and miss distance then spans encounters that stay encounters.
* ``obstacles.<i>.closest_approach`` (m, signed; with ``collision_time``,
  instead of ``miss_distance``): the start is placed so that, without
  avoidance, the centres are closest at ``collision_time`` and that closest
  distance is ``|closest_approach|``: at that time the obstacle sits
  ``closest_approach`` along the left normal of the relative velocity
  ``v_o - v_r`` from the robot. For a crossing obstacle this is the same as
  shifting its timing along its own track.

**Trials.** Grid axes span a Cartesian product of points (the last axis varies
fastest); each point gets ``trials`` trials, so trial ``i`` belongs to point
``i // trials``. Trial ``i``'s seed is ``SeedSequence(seed, spawn_key=(i,))``:
its distribution-valued parameters are drawn, in axis order, from
``numpy.random.default_rng`` of that SeedSequence, and the same SeedSequence
seeds the engine's noise. A trial's result therefore depends only on
``(spec, i)``, never on chunking, worker count or order.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import ConfigDict, Field, ValidationError, field_validator, model_validator

from losavoid.io.nobool import NoBoolNumbers
from losavoid.io.size_caps import linspace_problem, sweep_size_problem
from losavoid.io.yamlio import read_yaml, shorten, shown_path

Scalar = bool | int | float | str

DERIVED_OBSTACLE_PARAMS = (
    "heading",
    "speed",
    "speed_ratio",
    "collision_time",
    "miss_distance",
    "closest_approach",
)
SPEED_KINDS = ("waypoints", "pursuit", "intercept")  # obstacle kinds moving at a `speed`
DEFAULT_CHUNK_SIZE = 5000


class SweepSpecError(ValueError):
    """A sweep file is invalid; the message is one line naming the field."""


class _Strict(NoBoolNumbers):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Uniform(_Strict):
    low: float
    high: float

    @model_validator(mode="after")
    def _ordered(self):
        if not self.high >= self.low:
            raise ValueError(f"high ({self.high}) must be >= low ({self.low})")
        return self


class Normal(_Strict):
    mean: float
    std: Annotated[float, Field(ge=0.0)]


class Choice(_Strict):
    values: list[Scalar]
    p: list[Annotated[float, Field(ge=0.0)]] | None = None

    @model_validator(mode="after")
    def _check(self):
        if not self.values:
            raise ValueError("empty axis: 'values' must list at least one value")
        if self.p is not None:
            if len(self.p) != len(self.values):
                raise ValueError(f"'p' has {len(self.p)} entries for {len(self.values)} values")
            if not math.isclose(sum(self.p), 1.0, rel_tol=0, abs_tol=1e-9):
                raise ValueError(f"'p' must sum to 1 (sums to {sum(self.p)})")
        return self


class Axis(_Strict):
    """One parameter axis: exactly one of a grid (values, linspace) or a distribution."""

    values: list[Scalar] | None = None
    linspace: tuple[float, float, Annotated[int, Field(ge=1)]] | None = None
    uniform: Uniform | None = None
    normal: Normal | None = None
    choice: Choice | None = None

    @model_validator(mode="after")
    def _exactly_one(self):
        kinds = ("values", "linspace", "uniform", "normal", "choice")
        given = [k for k in kinds if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "give exactly one of values, linspace (grid) or uniform, normal, choice "
                f"(distribution); got {', '.join(given) or 'none'}"
            )
        if self.values is not None and not self.values:
            raise ValueError("empty axis: 'values' must list at least one value")
        if self.linspace is not None and (too_long := linspace_problem(self.linspace[2])):
            raise ValueError(f"linspace: {too_long}")
        return self

    @property
    def grid_size(self) -> int:
        """Number of grid values (1 for a distribution), without building them."""
        if self.values is not None:
            return len(self.values)
        return self.linspace[2] if self.linspace is not None else 1

    @property
    def kind(self) -> Literal["grid", "uniform", "normal", "choice"]:
        if self.values is not None or self.linspace is not None:
            return "grid"
        return "uniform" if self.uniform else "normal" if self.normal else "choice"

    def grid_values(self) -> list[Scalar]:
        if self.values is not None:
            return list(self.values)
        start, stop, num = self.linspace
        return [float(v) for v in np.linspace(start, stop, num)]


class SweepSpec(_Strict):
    """A validated sweep file (see the module docstring for the format)."""

    name: str = "sweep"
    base: str
    fixed: dict[str, Scalar] = Field(default_factory=dict)
    axes: dict[str, Axis]
    trials: Annotated[int, Field(ge=1)]
    seed: Annotated[int, Field(ge=0)]
    chunk_size: Annotated[int, Field(ge=1)] = DEFAULT_CHUNK_SIZE
    record: list[Annotated[int, Field(ge=0)]] = Field(default_factory=list)

    @field_validator("axes")
    @classmethod
    def _some_axes(cls, v):
        if not v:
            raise ValueError("at least one axis is needed")
        return v

    @model_validator(mode="after")
    def _no_overlap(self):
        both = sorted(set(self.fixed) & set(self.axes))
        if both:
            raise ValueError(f"parameter {both[0]!r} is both fixed and an axis")
        too_big = sweep_size_problem([a.grid_size for a in self.axes.values()], self.trials)
        if too_big:
            raise ValueError(too_big)
        return self


# ----------------------------------------------------------------------------- loading


def format_validation_error(err: ValidationError, prefix: str = "") -> str:
    """One line: ``field.path: message (got value)`` for the first error."""
    e = err.errors()[0]
    parts = [str(p) for p in e["loc"]]
    if len(parts) > 1 and parts[0] == "avoidance":  # drop the method tag of the union
        from losavoid.methods import method_names

        parts = [parts[0]] + [p for p in parts[1:2] if p not in method_names()] + parts[2:]
    loc = shown_path(".".join(parts))
    loc = f"{prefix}.{loc}" if prefix and loc else (prefix or loc)
    msg = e["msg"].removeprefix("Value error, ")
    got = ""
    if e["type"] not in ("missing", "value_error") and "input" in e:
        val = e["input"]
        if not isinstance(val, dict | list):
            got = f" (got {shorten(val)})"
    more = len(err.errors()) - 1
    tail = f" [+{more} more error{'s' if more > 1 else ''}]" if more else ""
    return f"{loc}: {msg}{got}{tail}" if loc else f"{msg}{got}{tail}"


def parse_spec(data: Any, source: str = "sweep") -> SweepSpec:
    """Validate a parsed sweep mapping; raise :class:`SweepSpecError` with one line."""
    if not isinstance(data, dict):
        raise SweepSpecError(f"{source}: a sweep file must be a mapping, got {type(data).__name__}")
    try:
        return SweepSpec.model_validate(data)
    except ValidationError as err:
        raise SweepSpecError(f"{source}: {format_validation_error(err)}") from None


def read_spec_file(path: str | Path) -> tuple[SweepSpec, Path]:
    """Read and validate a sweep YAML file; returns the spec and its folder."""
    path = Path(path)
    data = read_yaml(path, SweepSpecError)
    return parse_spec(data, str(path)), path.parent


# ----------------------------------------------------------------------------- parameter paths


@functools.lru_cache(maxsize=1024)
def split_path(path: str) -> tuple[str | int, ...]:
    """``"obstacles.0.velocity.x"`` -> ``("obstacles", 0, "velocity", "x")``."""
    return tuple(int(p) if p.isdigit() else p for p in path.split("."))


def _obstacle_derived(parts: tuple) -> tuple[int, str] | None:
    if (
        len(parts) == 3
        and parts[0] == "obstacles"
        and isinstance(parts[1], int)
        and parts[2] in DERIVED_OBSTACLE_PARAMS
    ):
        return parts[1], parts[2]
    return None


def _lookup(tree: Any, parts: list) -> tuple[bool, str]:
    """Does ``parts`` name an existing leaf of ``tree``? (ok, reason-if-not)."""
    node = tree
    for depth, p in enumerate(parts):
        here = shown_path(".".join(str(q) for q in parts[:depth])) or "the scenario"
        if isinstance(node, dict):
            if p not in node:
                keys = ", ".join(sorted(str(k) for k in node))
                return False, f"{here} has no field {p!r} (fields: {keys})"
            node = node[p]
        elif isinstance(node, list):
            if not isinstance(p, int) or not 0 <= p < len(node):
                return False, f"{here} is a list of {len(node)}; {p!r} is not an index of it"
            node = node[p]
        else:
            return False, f"{here} is a value, not a group"
    if isinstance(node, dict | list):
        return False, "names a group of fields, not one value"
    return True, ""


def check_parameter_path(base: dict, path: str) -> None:
    """Raise ValueError (with reason) unless ``path`` is a plain or derived parameter."""
    parts = split_path(path)
    derived = _obstacle_derived(parts)
    if derived is not None:
        i, what = derived
        obstacles = base.get("obstacles") or []
        if i >= len(obstacles):
            n = len(obstacles)
            raise ValueError(f"unknown parameter path: the scenario has {n} obstacle(s)")
        kind = obstacles[i].get("kind", "constant")
        if kind == "constant" or (what == "speed_ratio" and kind in SPEED_KINDS):
            return
        if what == "speed" and kind in SPEED_KINDS:
            return  # the obstacle's own speed field
        raise ValueError(
            f"derived parameter {what!r} does not apply to obstacle {i} of kind {kind!r}"
        )
    ok, why = _lookup(base, parts)
    if not ok:
        raise ValueError(f"unknown parameter path: {why}")


def column_dtype(values: list[Scalar]) -> str:
    """The Parquet/numpy dtype a column of these values gets: bool, int64, float64 or str."""
    if all(isinstance(v, bool) for v in values):
        return "bool"
    if any(isinstance(v, bool) for v in values):
        raise ValueError("mixes booleans and other values")
    if all(isinstance(v, int) for v in values):
        return "int64"
    if all(isinstance(v, int | float) for v in values):
        return "float64"
    if all(isinstance(v, str) for v in values):
        return "str"
    raise ValueError("mixes numbers and strings")


def spec_digest(spec: SweepSpec, base_scenario: dict) -> str:
    """A short hash of everything that determines a sweep's results: the sweep, the base
    scenario and the code (the stamp of losavoid's sources), so that a chunk or a part made
    by other code (a law changed since) is recomputed on resume, never reused."""
    from losavoid.sim.jitcache import package_source_stamp

    blob = json.dumps(
        {"spec": spec.model_dump(mode="json"), "base": base_scenario,
         "code": package_source_stamp()},
        sort_keys=True,
        default=str,
    )  # fmt: skip
    return hashlib.sha256(blob.encode()).hexdigest()[:16]
