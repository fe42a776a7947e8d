"""Scenario files: pydantic models of the YAML schema (docs/scenarios.md), and the built-ins.

Units are SI, angles radians (CCW positive). Unknown keys are rejected; every
error names the field path and the value (``ScenarioError``).
"""

from __future__ import annotations

import itertools
import math
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

from pydantic import ConfigDict, Field, ValidationError, model_validator

from losavoid.encounter_check import encounter_warnings
from losavoid.io.nobool import NoBoolNumbers
from losavoid.io.size_caps import run_size_problem
from losavoid.io.yamlio import clip, read_yaml, shorten, shown_path
from losavoid.laws.los import LosParams
from losavoid.methods import AvoidanceField, method_names
from losavoid.unit_checks import unit_warnings

NonNeg = Annotated[float, Field(ge=0.0)]
Pos = Annotated[float, Field(gt=0.0)]


class ScenarioError(ValueError):
    """A scenario that cannot be loaded; the message is one line naming field and value."""


class _Model(NoBoolNumbers):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Point(_Model):
    """A point (m)."""

    x: float
    y: float


class StartPose(_Model):
    """Start pose: x, y (m), heading (rad)."""

    x: float
    y: float
    heading: float = 0.0


class TrackingError(_Model):
    """Bounds on actuator tracking errors: |Vr - Vc| <= speed (m/s), |psi_r' - psi_c'| <= turn_rate.

    ``kind: random`` draws a uniform disturbance in [-bound, bound] every step
    (seeded); ``kind: bias`` adds exactly ``+speed`` and ``+turn_rate`` (which
    may then be signed) every step: a worst-case constant error.
    """

    speed: float = 0.0
    turn_rate: float = 0.0
    kind: Literal["random", "bias"] = "random"

    @model_validator(mode="after")
    def _bounds(self) -> TrackingError:
        if self.kind == "random" and (self.speed < 0 or self.turn_rate < 0):
            raise ValueError("random tracking-error bounds must be >= 0")
        return self


class Robot(_Model):
    """The unicycle robot and its limits."""

    start: StartPose
    speed: Pos = Field(description="commanded cruise speed, m/s")
    speed_limits: tuple[NonNeg, Pos] = (0.0, 2.0)
    turn_rate_limit: Pos = 3.0
    tracking_error: TrackingError = TrackingError()
    # left out of a dump while off: files and sweep digests of earlier scenarios stay as they were
    accel_limit: Pos | None = Field(
        None,
        description="m/s^2: the speed command changes at most this fast (None: at once)",
        exclude_if=lambda v: v is None,
    )
    turn_accel_limit: Pos | None = Field(
        None,
        description="rad/s^2: the turn-rate command changes at most this fast (None: at once)",
        exclude_if=lambda v: v is None,
    )

    @model_validator(mode="after")
    def _limits(self) -> Robot:
        lo, hi = self.speed_limits
        if lo > hi:
            raise ValueError(f"speed_limits: min {lo} > max {hi}")
        if not lo <= self.speed <= hi:
            raise ValueError(
                f"speed {self.speed} m/s is outside speed_limits [{lo}, {hi}] "
                "(the robot would silently run at the limit)"
            )
        return self


class NoPath(_Model):
    """Hold course: commanded speed = cruise, tracking turn rate 0."""

    kind: Literal["none"]


class LinePath(_Model):
    """Straight line through ``start`` with direction ``heading`` (rad)."""

    kind: Literal["line"]
    start: Point = Point(x=0.0, y=0.0)
    heading: float = 0.0


class CirclePath(_Model):
    """Circle of ``radius`` (m) about ``center``, travelled ``ccw`` or ``cw``."""

    kind: Literal["circle"]
    center: Point = Point(x=0.0, y=0.0)
    radius: Pos
    direction: Literal["ccw", "cw"] = "ccw"


class WaypointsPath(_Model):
    """Polyline through ``points`` [[x, y], ...] (m); the robot stops at the last one."""

    kind: Literal["waypoints"]
    points: list[tuple[float, float]] = Field(min_length=2)

    @model_validator(mode="after")
    def _distinct(self) -> WaypointsPath:
        for i, (a, b) in enumerate(zip(self.points, self.points[1:], strict=False)):
            if a == b:
                raise ValueError(f"points {i} and {i + 1} coincide at {list(a)}")
        return self


Path_ = Annotated[NoPath | LinePath | CirclePath | WaypointsPath, Field(discriminator="kind")]


DEFAULT_TRACKING_TURN_RATE = 0.5
"""Default bound b (rad/s) on the follower's turn rate.

The thesis's guarantee assumes b is small against the avoidance law's correction
``k |eta|`` (condition 2.21, docs/theory.md): while avoiding, the follower can hold
eta up to ``b / k`` away from 0 (the robot turns back towards its path and the
obstacle). 0.5 rad/s is ``b / k = 1/3`` rad at the default gain ``k = 1.5``; the
robot's own turn-rate limit (the old default) let the follower cancel the law.
"""

WIDE_TRACKING_RATIO = 0.5
"""``b / k`` (rad) above which a scenario gets a warning: the follower can undo avoidance."""


class Follower(_Model):
    """Path-follower gains (see losavoid.laws.tracking)."""

    speed_p: NonNeg = 0.5
    speed_i: NonNeg = 0.0
    heading_p: NonNeg = 2.0
    lookahead: Pos = 0.5
    cross_i: NonNeg = 0.0
    turn_rate_limit: Pos | None = Field(
        DEFAULT_TRACKING_TURN_RATE,
        description="bound b on |psi_tr'|, rad/s; null: the robot's turn_rate_limit",
    )
    integrator_limit: Pos = 5.0


# ``avoidance``: the method's parameters, chosen by ``avoidance.method`` (default ``los``,
# the thesis's law); the model of any method registered when a scenario is validated (see
# losavoid.methods.validate_avoidance: methods registered after this import count too).
Avoidance = LosParams
AvoidanceParams = AvoidanceField


_OBSTACLE_KIND_KEYS: dict[str, set[str]] = {
    "constant": {"velocity"},
    "waypoints": {"waypoints", "speed"},
    "pursuit": {"speed"},
    "intercept": {"speed"},
    "schedule": {"schedule_times", "schedule_velocities"},
}
_OBSTACLE_KIND_KEYS_ALL = (
    "velocity",
    "waypoints",
    "speed",
    "schedule_times",
    "schedule_velocities",
)


class Obstacle(_Model):
    """An obstacle: a disc of ``radius`` (m) whose centre moves by ``kind``.

    * ``constant``: ``velocity`` (m/s), zero for a static obstacle;
    * ``waypoints``: towards each of ``waypoints`` in turn at ``speed``, then stops;
    * ``pursuit``: pure pursuit of the robot's position at ``speed``;
    * ``intercept``: constant-bearing collision course on the robot's current
      velocity at ``speed`` (pure pursuit when no intercept exists);
    * ``schedule``: piecewise-constant velocity ``schedule_velocities[i]`` from
      ``schedule_times[i]`` (s, starting at 0) to the next time; the last is held.
    """

    start: Point
    radius: NonNeg = 0.0
    kind: Literal["constant", "waypoints", "pursuit", "intercept", "schedule"] = "constant"
    velocity: Point = Point(x=0.0, y=0.0)
    waypoints: list[tuple[float, float]] | None = None
    speed: NonNeg | None = None
    schedule_times: list[NonNeg] | None = None
    schedule_velocities: list[tuple[float, float]] | None = None

    @model_validator(mode="after")
    def _kind_fields(self) -> Obstacle:
        given = {
            key
            for key in _OBSTACLE_KIND_KEYS_ALL
            if getattr(self, key) is not None and getattr(self, key) != Point(x=0.0, y=0.0)
        }
        unused = sorted(given - _OBSTACLE_KIND_KEYS[self.kind])
        if unused:
            hint = " (the default kind)" if "kind" not in self.model_fields_set else ""
            raise ValueError(
                f"{', '.join(unused)} given, but kind is {self.kind!r}{hint}, which ignores "
                f"{'it' if len(unused) == 1 else 'them'}: set kind (waypoints, pursuit, "
                "intercept or schedule) or drop the key"
            )
        if self.kind in ("waypoints", "pursuit", "intercept") and self.speed is None:
            raise ValueError(f"kind {self.kind!r} needs 'speed'")
        if self.kind == "waypoints" and not self.waypoints:
            raise ValueError("kind 'waypoints' needs a non-empty 'waypoints' list")
        if self.kind == "schedule":
            t, v = self.schedule_times, self.schedule_velocities
            if not t or not v or len(t) != len(v):
                raise ValueError(
                    "kind 'schedule' needs schedule_times and schedule_velocities "
                    "of equal, non-zero length"
                )
            if t[0] != 0.0 or any(b <= a for a, b in itertools.pairwise(t)):
                raise ValueError(f"schedule_times must start at 0 and increase: {t}")
        return self


class Sensor(_Model):
    """Bearing sensor: Gaussian bearing noise (rad, std), a pure delay (s), a field of view."""

    bearing_noise: NonNeg = 0.0
    delay: NonNeg = 0.0
    field_of_view: Annotated[float, Field(gt=0.0, le=math.pi)] = Field(
        math.pi,
        description="half-angle (rad) about the heading within which obstacles are seen; "
        "pi (the default): all round. Every method, engine and harness alike.",
    )


class Scenario(_Model):
    """One encounter (docs/scenarios.md)."""

    name: str = "scenario"
    description: str = ""
    duration: Pos
    dt: Pos
    robot: Robot
    path: Path_ = NoPath(kind="none")
    follower: Follower = Follower()
    avoidance: AvoidanceParams = LosParams()
    safety_distance: NonNeg = 0.3
    obstacles: list[Obstacle] = Field(min_length=1)
    sensor: Sensor = Sensor()
    rejoin_tolerance: Pos = Field(0.1, description="m: back on the path when within this")
    snapshots: list[NonNeg] | None = Field(None, description="times (s) of the figure's panels")

    @model_validator(mode="after")
    def _steps(self) -> Scenario:
        if self.dt > self.duration:
            raise ValueError(f"dt {self.dt} > duration {self.duration}")
        too_big = run_size_problem(self.duration, self.dt, self.sensor.delay, len(self.obstacles))
        if too_big:
            raise ValueError(too_big)
        return self

    @property
    def steps(self) -> int:
        """Number of integration steps: ``duration / dt`` rounded (see ``scenario_warnings``)."""
        return int(round(self.duration / self.dt))

    @property
    def delay_steps(self) -> int:
        """The sensor delay in whole steps (``sensor.delay / dt`` rounded)."""
        return int(round(self.sensor.delay / self.dt))

    @property
    def tracking_turn_rate(self) -> float:
        """The follower's turn-rate bound b (rad/s) in effect."""
        b = self.follower.turn_rate_limit
        return self.robot.turn_rate_limit if b is None else b

    def with_changes(self, changes: dict[str, object], source: str | None = None) -> Scenario:
        """A new, validated scenario with ``changes`` applied (this one is frozen, unchanged).

        Keys are dotted paths into the scenario file (docs/scenarios.md), list items by index:
        ``{"avoidance.gain": 2.0, "obstacles.0.velocity.x": -0.3, "sensor.bearing_noise":
        0.02}``; a mapping value replaces the whole sub-tree (``{"path": {"kind": "line"}}``).
        SI units and radians, as in the file. A path that names no key, or a value the schema
        refuses (``avoidance.gain: -5``), raises :class:`ScenarioError` naming the field and
        the value; the result has the same warnings as a file would
        (:func:`scenario_warnings`).
        """
        tree = self.model_dump()
        where = source or f"{self.name}: with_changes"
        for path, value in changes.items():
            parts = str(path).split(".")
            node = tree
            for depth, part in enumerate(parts):
                key: object = int(part) if isinstance(node, list) and part.isdigit() else part
                known = (
                    0 <= key < len(node)
                    if isinstance(node, list) and isinstance(key, int)
                    else isinstance(node, dict) and key in node
                )
                if not known:
                    here = ".".join(parts[: depth + 1])
                    keys = sorted(node) if isinstance(node, dict) else f"0..{len(node) - 1}"
                    raise ScenarioError(f"{where}: {here}: no such key (known here: {keys})")
                if depth == len(parts) - 1:
                    node[key] = value.model_dump() if isinstance(value, _Model) else value
                else:
                    node = node[key]
        return scenario_from_dict(tree, where)

    def model_copy(self, *, update: dict | None = None, deep: bool = False) -> Scenario:
        """As pydantic's, but an ``update`` is validated (:meth:`with_changes`): a scenario
        is never built with a value its file would refuse."""
        if not update:
            return super().model_copy(deep=deep)
        return self.with_changes(update)


def _off_grid(value: float, dt: float) -> bool:
    """True when ``value`` (s) is not a whole number of steps ``dt`` (s), to 1e-9 relative."""
    n = value / dt
    return abs(n - round(n)) > 1e-9 * max(1.0, abs(n))


def scenario_warnings(sc: Scenario) -> list[str]:
    """Lines naming a field, the value given and the value used, where losavoid rounds.

    Times are simulated in whole steps of ``dt``; a duration or sensor delay off that
    grid is rounded to the nearest step. A follower turn-rate bound b large against the
    avoidance gain k is legal but can undo the avoidance (docs/scenarios.md); the line says what
    to change. Values that look like degrees where radians are expected, or lengths far off the
    encounter's scale, are named too (:func:`losavoid.unit_checks.unit_warnings`).
    """
    out = []
    if _off_grid(sc.duration, sc.dt):
        out.append(
            f"duration: {sc.duration:g} s is not a multiple of dt {sc.dt:g} s; "
            f"using {sc.steps * sc.dt:.10g} s ({sc.steps} steps)"
        )
    if _off_grid(sc.sensor.delay, sc.dt):
        out.append(
            f"sensor.delay: {sc.sensor.delay:g} s is not a multiple of dt {sc.dt:g} s; "
            f"using {sc.delay_steps * sc.dt:.10g} s ({sc.delay_steps} steps)"
        )
    gain = getattr(sc.avoidance, "gain", None)  # LOS-family methods; baselines have none
    ratio = sc.tracking_turn_rate / gain if gain else 0.0
    if sc.path.kind != "none" and ratio > WIDE_TRACKING_RATIO:  # path none: no follower
        b = sc.tracking_turn_rate
        if sc.follower.turn_rate_limit is None:
            given = "null: the robot's turn_rate_limit"
        elif "turn_rate_limit" in sc.follower.model_fields_set:
            given = "given"
        else:
            given = "the default"
        out.append(
            f"follower.turn_rate_limit: b = {b:g} rad/s ({given}) is large against "
            f"avoidance.gain k = {gain:g} 1/s (b/k = {ratio:.2g} rad > {WIDE_TRACKING_RATIO:g}): "
            f"the path follower can cancel the avoidance; set follower.turn_rate_limit <= "
            f"{WIDE_TRACKING_RATIO * gain:.3g} rad/s or avoidance.gain >= "
            f"{b / WIDE_TRACKING_RATIO:.3g} 1/s"
        )
    out += unit_warnings(sc)
    out += encounter_warnings(sc)
    return out


def format_validation_error(err: ValidationError, source: str) -> str:
    """One line: source, first failing field path, message and offending value."""
    first = err.errors()[0]
    loc = ".".join(str(p) for p in first["loc"] if not str(p).startswith(("function-", "tagged-")))
    loc = ".".join(
        p
        for p in loc.split(".")
        if p not in ("none", "line", "circle", "waypoints", *method_names())
        or p == loc.split(".")[0]
    )
    loc = shown_path(loc)
    msg = first["msg"].removeprefix("Value error, ")
    value = first.get("input")
    shown = (
        ""
        if isinstance(value, dict) or (value is None and first["type"] == "missing")
        else (f" (got {shorten(value)})")
    )
    more = len(err.errors()) - 1
    tail = f"; and {more} more error(s)" if more else ""
    where = f"{loc}: " if loc else ""  # a check of the whole file names its fields itself
    return f"{source}: {where}{msg}{shown}{tail}"


def scenario_from_dict(data: object, source: str = "scenario") -> Scenario:
    """Validate a mapping into a Scenario; raise ScenarioError with a one-line message."""
    if not isinstance(data, dict):
        raise ScenarioError(
            f"{source}: expected a mapping at the top level, got {type(data).__name__}"
        )
    try:
        return Scenario.model_validate(data)
    except ValidationError as err:
        raise ScenarioError(format_validation_error(err, source)) from None


def builtin_names() -> list[str]:
    """Names of the built-in scenarios (the thesis's cases and more)."""
    root = resources.files("losavoid") / "scenarios"
    return sorted(p.name.removesuffix(".yaml") for p in root.iterdir() if p.name.endswith(".yaml"))


def builtin_path(name: str) -> Path:
    """Path of a built-in scenario's YAML file."""
    return Path(str(resources.files("losavoid") / "scenarios" / f"{name}.yaml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a scenario from a YAML file or a built-in name (``losavoid scenarios`` lists them)."""
    path = Path(name_or_path)
    try:
        exists = path.exists()
    except (OSError, ValueError) as err:  # a name too long, a NUL byte
        reason = getattr(err, "strerror", None) or str(err)
        raise ScenarioError(f"{clip(str(name_or_path), 200)}: cannot read: {reason}") from None
    if not exists:
        if str(name_or_path) in builtin_names():
            path = builtin_path(str(name_or_path))
        else:
            raise ScenarioError(
                f"{clip(str(name_or_path), 200)}: no such file or built-in scenario "
                f"(built-ins: {', '.join(builtin_names())})"
            )
    data = read_yaml(path, ScenarioError)
    return scenario_from_dict(data, str(path))
