"""Encounter suites: seeded cells of robot-obstacle encounters, written as sweep files.

Every encounter has the same robot and path: a unicycle at ``0.5 m/s`` on the
line ``y = 0`` from the origin (speed limits 0 to 0.7 m/s, turn-rate limit 2
rad/s, acceleration limits 1.5 m/s^2 and 3 rad/s^2 for every method, the
firmware's defaults: giving way by braking takes time; follower turn-rate bound
0.5 rad/s), one obstacle disc (radius 0.2 m
unless the suite says otherwise), safety distance ``dsf = 0.3 m``, sensing
range ``R = 2 m`` for every method, ``dt = 0.05 s``. The families
(``FAMILIES``):

* ``static``: an obstacle standing on the path;
* ``crossing``: head-on (crossing angle 180 deg) and crossing from the left
  and from the right at the suite's angles (the angle between the two
  velocities; from the left means the obstacle starts on the robot's left and
  moves to its right);
* ``overtaking``: a slower obstacle ahead on the same course;
* ``overtaken``: a faster obstacle from behind on the same course;
* ``pursuer``: an obstacle in pure pursuit of the robot, starting 8 m ahead
  and up to 3 m to either side (an escape test: only speed escapes it).

A **cell** is one encounter at one speed ratio (obstacle speed / robot speed):
``crossing-left-90`` at 1.0, ``static`` at 0, ... Each cell is one sweep file
per method, with the suite's trials, the same seed for every method (so every
method meets the same encounters: a pair of methods can be compared trial by
trial) and the closest approach without avoidance drawn uniformly from
``[-R/2, R/2]`` (signed: either side).

**Every encounter starts outside the sensing range.** A constant-velocity
obstacle is placed so that without avoidance the centres are closest at
``T = (R + START_GAP + r) / c`` seconds, ``c`` the closing speed
``|v_obstacle - v_robot|``: at the start the obstacle's surface is at least
``R + START_GAP`` from the robot. The run lasts ``T + AFTER_MEETING`` seconds,
the same time after the meeting for every cell, so "back on the path by the
end" means the same in every cell.

**The same sensing for every method.** Every method sees the obstacle only
within ``R`` of its surface and within the suite's field of view (``field_of_view_deg``,
half-angle; all round unless the suite says) (``los-side`` reads its LOS-rate filter from ``R``
too: ``lookout: 0``), with the suite's bearing noise; the camera methods'
trackers assume that noise (``bearing_sigma``) and the suite's size prior.

A suite is a :class:`SuiteSpec`: a named one (``SUITES``) or a user's YAML
file (:func:`load_suite`, validated: unknown keys and bad values are refused
with the field and the value).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from losavoid.methods import get_method

ROBOT_SPEED = 0.5  # m/s
DETECTION_RADIUS = 2.0  # m
SAFETY_DISTANCE = 0.3  # m
OBSTACLE_RADIUS = 0.2  # m
START_GAP = 1.5  # m beyond R the obstacle's surface starts
AFTER_MEETING = 20.0  # s simulated after the meeting time
PURSUER_DURATION = 30.0  # s
DT = 0.05  # s
ACCEL_LIMIT = 1.5  # m/s^2: the firmware's default (linear)
TURN_ACCEL_LIMIT = 3.0  # rad/s^2: the firmware's default (angular)
CROSSING_ANGLES = (30, 60, 90, 120, 150)  # deg
SPEED_RATIOS = (0.25, 0.5, 0.75, 1.0)
OVERTAKEN_RATIOS = (1.25, 1.5, 1.75, 2.0)
FAMILIES = ("static", "crossing", "overtaking", "overtaken", "pursuer")
ALL_ROUND_DEG = 180.0  # a field of view's half-angle that hides nothing
Family = Literal["static", "crossing", "overtaking", "overtaken", "pursuer"]


class SuiteError(ValueError):
    """A suite that cannot be used; the message is one line naming the field and value."""


class SuiteSpec(BaseModel):
    """A suite of encounter cells (every field in SI units but the degrees, which say so)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    name: Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9._-]+$")]
    trials: Annotated[int, Field(ge=1, le=100_000, description="trials per cell")]
    seed: Annotated[int, Field(ge=0)] = 20261215
    noise_deg: Annotated[float, Field(ge=0.0, le=45.0, description="bearing noise std, deg")]
    delay: Annotated[float, Field(ge=0.0, le=2.0, description="sensor delay, s")] = 0.0
    field_of_view_deg: Annotated[
        float, Field(gt=0.0, le=180.0, description="every method's view half-angle, deg")
    ] = ALL_ROUND_DEG
    obstacle_radius: Annotated[float, Field(gt=0.0, le=2.0, description="m")] = OBSTACLE_RADIUS
    size_prior: Annotated[
        float, Field(gt=0.0, le=4.0, description="the camera methods' assumed diameter, m")
    ] = 2 * OBSTACLE_RADIUS
    families: tuple[Family, ...] = FAMILIES
    angles: tuple[Annotated[int, Field(gt=0, lt=180)], ...] = CROSSING_ANGLES
    ratios: tuple[Annotated[float, Field(gt=0.0, le=1.0)], ...] = SPEED_RATIOS
    overtaken_ratios: tuple[Annotated[float, Field(gt=1.0, le=4.0)], ...] = OVERTAKEN_RATIOS
    method_settings: dict[str, dict[str, Any]] = Field(default_factory=dict)

    @field_validator("families", "angles", "ratios", "overtaken_ratios")
    @classmethod
    def _distinct(cls, v):
        if len(set(v)) != len(v):
            raise ValueError(f"repeats a value: {list(v)}")
        return v

    @field_validator("method_settings")
    @classmethod
    def _known_methods(cls, v):
        for name in v:
            get_method(name)
        return v


SUITES = {
    "smoke": SuiteSpec(
        name="smoke",
        trials=2,
        noise_deg=2.0,
        angles=(90,),
        ratios=(0.5, 1.0),
        overtaken_ratios=(1.5,),
    ),
    "standard": SuiteSpec(name="standard", trials=200, noise_deg=2.0, angles=(30, 90, 150)),
    "full": SuiteSpec(name="full", trials=400, noise_deg=2.0),
}


def _field_error(err: ValidationError, source: str) -> SuiteError:
    e = err.errors()[0]
    where = ".".join(str(p) for p in e["loc"]) or "(top level)"
    value = e.get("input")
    shown = "" if e["type"] == "missing" else f" = {value!r}"[:80]
    return SuiteError(f"{source}: {where}{shown}: {e['msg']}")


def load_suite(path: str | Path) -> SuiteSpec:
    """A user's suite file (YAML mapping of :class:`SuiteSpec` fields), validated."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError) as err:
        raise SuiteError(f"{path}: cannot read: {getattr(err, 'strerror', None) or err}") from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        at = f" (line {mark.line + 1})" if mark else ""
        raise SuiteError(f"{path}: not YAML{at}") from None
    if not isinstance(data, dict):
        raise SuiteError(f"{path}: a suite file is a mapping of fields, got {type(data).__name__}")
    try:
        return SuiteSpec.model_validate(data)
    except ValidationError as err:
        raise _field_error(err, str(path)) from None
    except ValueError as err:  # an unknown method name in method_settings
        raise SuiteError(f"{path}: method_settings: {err}") from None


def suite_from_name_or_file(text: str) -> SuiteSpec:
    """``--suite``: a named suite, else a suite file."""
    if text in SUITES:
        return SUITES[text]
    if Path(text).is_file():
        return load_suite(text)
    raise SuiteError(f"--suite: {text!r} is neither a named suite ({', '.join(SUITES)}) nor a file")


@dataclass(frozen=True)
class Cell:
    """One encounter at one speed ratio: ``heading`` of the obstacle (rad; robot at 0)."""

    family: str
    encounter: str
    ratio: float
    heading: float

    @property
    def name(self) -> str:
        return f"{self.encounter}@{self.ratio:.2f}"

    @property
    def closing_speed(self) -> float:
        """|v_obstacle - v_robot| (m/s) without avoidance."""
        vo = self.ratio * ROBOT_SPEED
        return math.hypot(vo * math.cos(self.heading) - ROBOT_SPEED, vo * math.sin(self.heading))

    def meeting_time(self, radius: float) -> float:
        """Seconds to the closest approach without avoidance: the start is beyond R + START_GAP."""
        return (DETECTION_RADIUS + START_GAP + radius) / self.closing_speed

    def duration(self, radius: float) -> float:
        if self.family == "pursuer":
            return PURSUER_DURATION
        return round(self.meeting_time(radius) + AFTER_MEETING, 2)


def crossing_headings(angles=CROSSING_ANGLES) -> list[float]:
    """Obstacle headings (rad; robot heading 0): head-on, then from the left, then the right."""
    left = [-math.radians(a) for a in angles]
    right = [math.radians(a) for a in angles]
    return [math.pi, *left, *right]


def encounter_label(family: str, heading: float | None) -> str:
    """``head-on``, ``crossing-left-90``, ... from a family and the obstacle heading (rad)."""
    if family != "crossing" or heading is None:
        return family
    deg = math.degrees(heading)
    if abs(abs(deg) - 180.0) < 1e-6:
        return "head-on"
    return f"crossing-{'left' if deg < 0 else 'right'}-{round(abs(deg))}"


def suite_cells(suite: SuiteSpec) -> list[Cell]:
    """The suite's cells in table order (family, encounter, speed ratio)."""
    cells: list[Cell] = []
    for fam in FAMILIES:
        if fam not in suite.families:
            continue
        if fam == "static":
            cells.append(Cell(fam, fam, 0.0, 0.0))
        elif fam == "crossing":
            for h in crossing_headings(suite.angles):
                for r in suite.ratios:
                    cells.append(Cell(fam, encounter_label(fam, h), r, h))
        elif fam == "overtaking":
            cells += [Cell(fam, fam, r, 0.0) for r in suite.ratios if r < 1.0]
        elif fam == "overtaken":
            cells += [Cell(fam, fam, r, 0.0) for r in suite.overtaken_ratios]
        else:
            cells += [Cell(fam, fam, r, 0.0) for r in suite.ratios]
    return cells


def base_scenario(method: str = "los", suite: SuiteSpec | None = None, cell: Cell | None = None):
    """The suite's scenario (a mapping) with avoidance ``method`` and the suite's settings."""
    get_method(method)
    radius = suite.obstacle_radius if suite else OBSTACLE_RADIUS
    noise = math.radians(suite.noise_deg) if suite else 0.0
    avoidance: dict[str, Any] = {"method": method, "detection_radius": DETECTION_RADIUS}
    fields = get_method(method).params.model_fields
    if "lookout" in fields:
        avoidance["lookout"] = 0.0  # the same sensing range as every other method
    if suite is not None:
        if "bearing_sigma" in fields:
            avoidance["bearing_sigma"] = max(noise, math.radians(0.5))
        if "diameter" in fields:
            avoidance["diameter"] = suite.size_prior
        avoidance.update(suite.method_settings.get(method, {}))
    obstacle: dict[str, Any] = {
        "start": {"x": 6.0, "y": 0.0},
        "radius": radius,
        "velocity": {"x": -0.25, "y": 0.0},
    }
    if cell is not None and cell.family == "pursuer":
        obstacle = {"start": {"x": 8.0, "y": 0.0}, "radius": radius, "kind": "pursuit",
                    "speed": cell.ratio * ROBOT_SPEED}  # fmt: skip
    sensor: dict[str, Any] = {"bearing_noise": noise, "delay": suite.delay if suite else 0.0}
    if suite is not None and suite.field_of_view_deg < ALL_ROUND_DEG:  # else the default
        sensor["field_of_view"] = math.radians(suite.field_of_view_deg)
    return {
        "name": f"encounter-{method}",
        "description": "encounter suite: robot on y = 0 at 0.5 m/s, one obstacle",
        "duration": cell.duration(radius) if cell else 30.0,
        "dt": DT,
        "robot": {
            "start": {"x": 0.0, "y": 0.0, "heading": 0.0},
            "speed": ROBOT_SPEED,
            "speed_limits": [0.0, 0.7],
            "turn_rate_limit": 2.0,
            "accel_limit": ACCEL_LIMIT,
            "turn_accel_limit": TURN_ACCEL_LIMIT,
        },
        "path": {"kind": "line", "start": {"x": 0.0, "y": 0.0}, "heading": 0.0},
        "follower": {"speed_p": 0.5, "heading_p": 2.0, "lookahead": 0.5, "turn_rate_limit": 0.5},
        "avoidance": avoidance,
        "safety_distance": SAFETY_DISTANCE,
        "sensor": sensor,
        "obstacles": [obstacle],
    }


def cell_spec(suite: SuiteSpec, cell: Cell, index: int) -> dict:
    """The sweep-file mapping (without ``base``) of one cell: the same for every method."""
    jitter = {"uniform": {"low": -0.5 * DETECTION_RADIUS, "high": 0.5 * DETECTION_RADIUS}}
    if cell.family == "pursuer":
        fixed: dict[str, Any] = {"obstacles.0.start.x": 8.0}
        axes = {"obstacles.0.start.y": {"uniform": {"low": -3.0, "high": 3.0}}}
    else:
        fixed = {
            "obstacles.0.collision_time": cell.meeting_time(suite.obstacle_radius),
            "obstacles.0.heading": cell.heading,
            "obstacles.0.speed_ratio": cell.ratio,
        }
        axes = {"obstacles.0.closest_approach": jitter}
    return {
        "name": f"{suite.name}-{cell.name}",
        "fixed": fixed,
        "axes": axes,
        "trials": suite.trials,
        "seed": suite.seed + index,
    }


def write_suite(
    suite: SuiteSpec, methods: list[str], folder: str | Path
) -> dict[tuple[Cell, str], Path]:
    """Write ``folder/<cell>--<method>.yaml`` sweep files with their base scenarios beside them.

    Returns ``{(cell, method): sweep file}``; any file also runs alone with
    ``losavoid sweep``. Files are written atomically.
    """
    from losavoid.io.atomic import write_text

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for i, cell in enumerate(suite_cells(suite)):
        spec = cell_spec(suite, cell, i)
        for method in methods:
            base = base_scenario(method, suite, cell)
            base_name = f"base-{cell.name}--{method}.yaml"
            write_text(folder / base_name, yaml.safe_dump(base, sort_keys=False))
            data = {**spec, "name": f"{spec['name']}-{method}", "base": base_name}
            path = folder / f"{cell.name}--{method}.yaml"
            write_text(path, yaml.safe_dump(data, sort_keys=False))
            out[(cell, method)] = path
    return out


__all__ = [
    "FAMILIES",
    "SUITES",
    "Cell",
    "SuiteError",
    "SuiteSpec",
    "base_scenario",
    "cell_spec",
    "crossing_headings",
    "encounter_label",
    "load_suite",
    "suite_cells",
    "suite_from_name_or_file",
    "write_suite",
]
