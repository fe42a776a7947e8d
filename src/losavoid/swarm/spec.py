"""World files: N robots (a pattern, not N copies), M obstacles, walls (docs/swarm.md).

A world file is YAML validated here (pydantic, unknown keys rejected); an error is
one line naming the field path and the value (:class:`WorldError`; exit code 2 in
the CLI). Units SI, angles radians. The robots come from one ``robots.pattern``:

* ``circle_swap``: ``n`` robots evenly on a circle of ``radius`` about ``center``,
  each going to the antipodal point;
* ``crossing``: ``flows`` groups of ``n_per_flow`` robots (``lanes`` abreast,
  ``spacing`` apart) approaching ``center`` from ``distance`` away at headings
  spread evenly over ``spread`` (rad), each crossing to the far side;
* ``corridor``: ``n_per_side`` robots at each end of a corridor of ``length`` and
  ``width`` (its two walls added), going to the other end (two-way traffic);
* ``random``: ``n`` robots at ``density`` (robots per m^2) on a square, random
  starts and random goals (a jittered grid, so no two start closer than the grid
  allows);
* ``list``: ``robots`` given one by one (``start`` and ``goal``, optional
  ``waypoints`` in between).

``robots.jitter`` (m) moves every start and goal of the generated patterns (not a
``list``'s, placed as written) by a seeded uniform draw in a disc of that radius, a
trial's only randomness besides the sensor and actuator noise.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal

from pydantic import ConfigDict, Field, ValidationError, model_validator

from losavoid.io.nobool import NoBoolNumbers
from losavoid.io.yamlio import read_yaml, shorten
from losavoid.methods import AvoidanceField
from losavoid.scenario import Follower, Obstacle, Point, Sensor, StartPose, TrackingError
from losavoid.sim.sensors import ALL_ROUND

NonNeg = Annotated[float, Field(ge=0.0)]
Pos = Annotated[float, Field(gt=0.0)]
MAX_ROBOTS = 100_000
MAX_STEPS = 2_000_000
MAX_ROBOT_STEPS = 1e10  # about an hour and a half of the compiled loop at 2 M robot-steps/s
SWARM_METHODS = (
    "los", "los-ahead", "los-side", "los-near", "los-size", "los-ttc", "none", "orca", "cbf",
)  # fmt: skip


class WorldError(ValueError):
    """A world file that cannot be used; the message is one line naming field and value."""


class _Model(NoBoolNumbers):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class CircleSwap(_Model):
    """``n`` robots on a circle, each to the antipodal point."""

    kind: Literal["circle_swap"]
    n: Annotated[int, Field(ge=1, le=MAX_ROBOTS)]
    radius: Pos
    center: Point = Point(x=0.0, y=0.0)


class Crossing(_Model):
    """Flows of robots crossing at ``center``."""

    kind: Literal["crossing"]
    flows: Annotated[int, Field(ge=1, le=16)] = 2
    n_per_flow: Annotated[int, Field(ge=1, le=MAX_ROBOTS)]
    lanes: Annotated[int, Field(ge=1, le=1000)] = 2
    spacing: Pos = 1.0
    distance: Pos = 8.0
    spread: Annotated[float, Field(gt=0.0, le=2 * math.pi)] = math.pi
    center: Point = Point(x=0.0, y=0.0)


class Corridor(_Model):
    """Two-way traffic in a corridor along x, centred on the origin."""

    kind: Literal["corridor"]
    n_per_side: Annotated[int, Field(ge=1, le=MAX_ROBOTS)]
    length: Pos = 16.0
    width: Pos = 3.0
    spacing: Pos = 1.0


class RandomGoals(_Model):
    """``n`` robots with random starts and goals at a constant density."""

    kind: Literal["random"]
    n: Annotated[int, Field(ge=1, le=MAX_ROBOTS)]
    density: Annotated[float, Field(gt=0.0, le=4.0, description="robots per m^2")] = 0.25


class OneRobot(_Model):
    """One robot of a ``list`` pattern."""

    start: StartPose
    goal: tuple[float, float]
    waypoints: list[tuple[float, float]] = Field(default_factory=list)


class RobotList(_Model):
    """Robots given one by one."""

    kind: Literal["list"]
    robots: list[OneRobot] = Field(min_length=1, max_length=MAX_ROBOTS)


Pattern = Annotated[
    CircleSwap | Crossing | Corridor | RandomGoals | RobotList, Field(discriminator="kind")
]


class Robots(_Model):
    """Every robot of the world: where they are (``pattern``) and what they are."""

    pattern: Pattern
    radius: NonNeg = Field(0.2, description="m: the footprint (contact, ORCA, apparent size)")
    speed: Pos = Field(0.5, description="cruise speed, m/s")
    speed_limits: tuple[NonNeg, Pos] = (0.0, 0.75)
    turn_rate_limit: Pos = 3.0
    tracking_error: TrackingError = TrackingError()
    jitter: NonNeg = Field(0.05, description="m: seeded perturbation of starts and goals")

    @model_validator(mode="after")
    def _limits(self) -> Robots:
        lo, hi = self.speed_limits
        if lo > hi:
            raise ValueError(f"speed_limits: min {lo} > max {hi}")
        if not lo <= self.speed <= hi:
            raise ValueError(f"speed {self.speed} m/s is outside speed_limits [{lo}, {hi}]")
        return self


class Deadlock(_Model):
    """A robot is deadlocked once it has not come ``progress`` m nearer its goal for ``after`` s."""

    after: Pos = 10.0
    progress: Pos = 0.1


Wall = tuple[float, float, float, float]


class World(_Model):
    """One world of many robots (docs/swarm.md)."""

    name: str = "world"
    description: str = ""
    duration: Pos
    dt: Pos = 0.05
    robots: Robots
    avoidance: AvoidanceField = Field(default_factory=lambda: _default_avoidance())
    selection: Literal["nearest", "largest", "ttc"] = Field(
        "nearest", description="which obstacle a line-of-sight robot reacts to"
    )
    follower: Follower = Follower()
    sensor: Sensor = Sensor()
    obstacles: list[Obstacle] = Field(default_factory=list)
    walls: list[Wall] = Field(default_factory=list)
    safety_distance: NonNeg = 0.1
    goal_tolerance: Pos = 0.2
    deadlock: Deadlock = Deadlock()

    @model_validator(mode="after")
    def _check(self) -> World:
        if self.dt > self.duration:
            raise ValueError(f"dt {self.dt} > duration {self.duration}")
        if self.duration / self.dt > MAX_STEPS:
            raise ValueError(f"duration / dt = {self.duration / self.dt:.0f} steps > {MAX_STEPS}")
        work = self.robot_count * (self.duration / self.dt)
        if work > MAX_ROBOT_STEPS:
            raise ValueError(
                f"{self.robot_count} robots x {self.duration / self.dt:.0f} steps = {work:.3g} "
                f"robot-steps > {MAX_ROBOT_STEPS:.0e} (days of computing): fewer robots or a "
                "shorter duration"
            )
        if self.avoidance.method not in SWARM_METHODS:
            raise ValueError(
                f"avoidance.method {self.avoidance.method!r} does not run in swarm worlds "
                f"(these do: {', '.join(SWARM_METHODS)})"
            )
        if self.sensor.delay > 0.0:
            raise ValueError(f"sensor.delay {self.sensor.delay} s: swarm worlds have no delay yet")
        if self.sensor.field_of_view < ALL_ROUND:
            raise ValueError(
                f"sensor.field_of_view {self.sensor.field_of_view} rad: swarm worlds see all "
                "round (no field of view yet)"
            )
        for j, o in enumerate(self.obstacles):
            if o.kind in ("pursuit", "intercept"):
                raise ValueError(
                    f"obstacles.{j}.kind {o.kind!r}: a swarm obstacle cannot chase one robot "
                    "(constant, waypoints or schedule)"
                )
        for w, seg in enumerate(self.walls):
            if seg[0] == seg[2] and seg[1] == seg[3]:
                raise ValueError(f"walls.{w}: both ends at ({seg[0]}, {seg[1]})")
        return self

    @property
    def robot_count(self) -> int:
        """How many robots the pattern makes."""
        p = self.robots.pattern
        if p.kind == "crossing":
            return p.flows * p.n_per_flow
        if p.kind == "corridor":
            return 2 * p.n_per_side
        if p.kind == "list":
            return len(p.robots)
        return p.n

    def with_method(self, method: str, **params) -> World:
        """This world with ``avoidance`` replaced by ``method``'s defaults (and ``params``)."""
        data = self.model_dump()
        keep = {k: v for k, v in data["avoidance"].items() if k == "detection_radius"}
        data["avoidance"] = {"method": method, **keep, **params}
        return world_from_dict(data, f"{self.name}: method {method}")


def _default_avoidance():
    from losavoid.laws.los import LosParams

    return LosParams()


def format_error(err: ValidationError, source: str) -> str:
    """One line: source, the first failing field path, the message and the value."""
    first = err.errors()[0]
    loc = ".".join(
        str(p) for p in first["loc"]
        if not str(p).startswith(("function-", "tagged-"))
        and str(p) not in ("circle_swap", "crossing", "corridor", "random", "list", *SWARM_METHODS)
    )  # fmt: skip
    msg = first["msg"].removeprefix("Value error, ")
    value = first.get("input")
    shown = (
        "" if isinstance(value, dict) or first["type"] == "missing" else f" (got {shorten(value)})"
    )
    more = len(err.errors()) - 1
    tail = f"; and {more} more error(s)" if more else ""
    return f"{source}: {loc + ': ' if loc else ''}{msg}{shown}{tail}"


def world_from_dict(data: object, source: str = "world") -> World:
    """Validate a mapping into a :class:`World`; :class:`WorldError` (one line) otherwise."""
    if not isinstance(data, dict):
        raise WorldError(
            f"{source}: expected a mapping at the top level, got {type(data).__name__}"
        )
    try:
        return World.model_validate(data)
    except ValidationError as err:
        raise WorldError(format_error(err, source)) from None
    except ValueError as err:  # an unknown method name (with its suggestion)
        raise WorldError(f"{source}: avoidance.method: {err}") from None


def builtin_worlds() -> list[str]:
    """Names of the built-in worlds (``losavoid swarm worlds`` lists them)."""
    from importlib import resources

    root = resources.files("losavoid.swarm") / "worlds"
    return sorted(p.name.removesuffix(".yaml") for p in root.iterdir() if p.name.endswith(".yaml"))


def load_world(name_or_path: str | Path) -> World:
    """A world from a YAML file or a built-in name."""
    from importlib import resources

    path = Path(name_or_path)
    try:
        exists = path.is_file()
    except (OSError, ValueError) as err:
        raise WorldError(f"{str(name_or_path)[:200]}: cannot read: {err}") from None
    if not exists:
        if str(name_or_path) in builtin_worlds():
            path = Path(str(resources.files("losavoid.swarm") / "worlds" / f"{name_or_path}.yaml"))
        else:
            raise WorldError(
                f"{str(name_or_path)[:200]}: no such file or built-in world "
                f"(built-ins: {', '.join(builtin_worlds())})"
            )
    return world_from_dict(read_yaml(path, WorldError), str(path))


__all__ = [
    "SWARM_METHODS",
    "World",
    "WorldError",
    "builtin_worlds",
    "load_world",
    "world_from_dict",
]
