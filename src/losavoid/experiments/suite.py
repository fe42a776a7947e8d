"""Encounter suites: seeded families of robot-obstacle encounters, written as sweep files.

Every encounter has the same robot and path: a unicycle at ``0.5 m/s`` on the
line ``y = 0`` from the origin (speed limits 0 to 0.7 m/s, turn-rate limit 2
rad/s, follower turn-rate bound 0.5 rad/s), an obstacle disc of radius 0.2 m,
safety distance ``dsf = 0.3 m``, detection radius ``R = 2 m``, ``dt = 0.05 s``,
30 s. The families (``FAMILIES``):

* ``static``: an obstacle standing on the path;
* ``crossing``: head-on (crossing angle 180 deg) and crossing from the left
  and from the right at 30, 60, 90, 120 and 150 deg (the angle between the two
  velocities; from the left means the obstacle starts on the robot's left and
  moves to its right);
* ``overtaking``: a slower obstacle ahead on the same course;
* ``overtaken``: a faster obstacle from behind on the same course;
* ``pursuer``: an obstacle in pure pursuit of the robot, starting 8 m ahead
  and up to 3 m to either side.

Speed ratios (obstacle speed / robot speed) 0.25, 0.5, 0.75 and 1.0 (0 is the
static family; overtaking omits 1.0, where the two never meet; being
overtaken needs a faster obstacle, ratios 1.25 to 2.0). Bearing noise 0 and 2
deg. Timing jitter: a constant-velocity obstacle is placed so that without
avoidance its centre passes the robot's at 12 s at a closest distance drawn
uniformly from ``[-R/2, R/2]`` (signed: either side; ``closest_approach``), so
the closest approach without avoidance spreads over ``[0, R/2]``.

Each family is a sweep file (``losavoid.experiments.sweep_spec``) per method:
:func:`write_suite` writes them, one base scenario per method, so any of them
runs alone with ``losavoid sweep`` (locally, on Dask, resumable).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from losavoid.methods import get_method

ROBOT_SPEED = 0.5  # m/s
DETECTION_RADIUS = 2.0  # m
SAFETY_DISTANCE = 0.3  # m
OBSTACLE_RADIUS = 0.2  # m
MEET_TIME = 12.0  # s: closest approach without avoidance
CROSSING_ANGLES = (30, 60, 90, 120, 150)  # deg
SPEED_RATIOS = (0.25, 0.5, 0.75, 1.0)
OVERTAKEN_RATIOS = (1.25, 1.5, 1.75, 2.0)
NOISES_DEG = (0.0, 2.0)
FAMILIES = ("static", "crossing", "overtaking", "overtaken", "pursuer")


def base_scenario(method: str = "los") -> dict:
    """The suite's scenario (a mapping) with avoidance ``method`` at its defaults and R."""
    get_method(method)
    return {
        "name": f"encounter-{method}",
        "description": "encounter suite: robot on y = 0 at 0.5 m/s, one obstacle",
        "duration": 30.0,
        "dt": 0.05,
        "robot": {
            "start": {"x": 0.0, "y": 0.0, "heading": 0.0},
            "speed": ROBOT_SPEED,
            "speed_limits": [0.0, 0.7],
            "turn_rate_limit": 2.0,
        },
        "path": {"kind": "line", "start": {"x": 0.0, "y": 0.0}, "heading": 0.0},
        "follower": {"speed_p": 0.5, "heading_p": 2.0, "lookahead": 0.5, "turn_rate_limit": 0.5},
        "avoidance": {"method": method, "detection_radius": DETECTION_RADIUS},
        "safety_distance": SAFETY_DISTANCE,
        "sensor": {"bearing_noise": 0.0, "delay": 0.0},
        "obstacles": [
            {
                "start": {"x": 6.0, "y": 0.0},
                "radius": OBSTACLE_RADIUS,
                "velocity": {"x": -0.25, "y": 0.0},
            }
        ],
    }


def crossing_headings() -> list[float]:
    """Obstacle headings (rad; robot heading 0): head-on, then from the left, then the right."""
    left = [-math.radians(a) for a in CROSSING_ANGLES]
    right = [math.radians(a) for a in CROSSING_ANGLES]
    return [math.pi, *left, *right]


def encounter_label(family: str, heading: float | None) -> str:
    """``head-on``, ``crossing-left-90``, ... from a family and the obstacle heading (rad)."""
    if family != "crossing" or heading is None:
        return family
    deg = math.degrees(heading)
    if abs(abs(deg) - 180.0) < 1e-6:
        return "head-on"
    return f"crossing-{'left' if deg < 0 else 'right'}-{round(abs(deg))}"


@dataclass(frozen=True)
class SuiteSize:
    """How large a named suite is: trials per grid point and which grid values."""

    trials: int
    angles: tuple[int, ...]
    ratios: tuple[float, ...]
    noises_deg: tuple[float, ...]
    families: tuple[str, ...] = FAMILIES


SUITES = {
    "smoke": SuiteSize(1, (90,), (0.5,), (2.0,)),
    "standard": SuiteSize(6, CROSSING_ANGLES, SPEED_RATIOS, NOISES_DEG),
    "full": SuiteSize(40, CROSSING_ANGLES, SPEED_RATIOS, NOISES_DEG),
}


def _jitter_axis() -> dict:
    return {"uniform": {"low": -0.5 * DETECTION_RADIUS, "high": 0.5 * DETECTION_RADIUS}}


def family_specs(suite: str, seed: int = 20261215) -> dict[str, dict]:
    """The sweep-file mappings (without ``base``) of every family of a named suite."""
    if suite not in SUITES:
        raise ValueError(f"unknown suite {suite!r} (known: {', '.join(SUITES)})")
    z = SUITES[suite]
    noise = {"values": [math.radians(n) for n in z.noises_deg]}
    meet = {"obstacles.0.collision_time": MEET_TIME}
    left = [-math.radians(a) for a in z.angles]
    right = [math.radians(a) for a in z.angles]
    ratios = list(z.ratios)
    specs = {
        "static": {
            "fixed": {**meet, "obstacles.0.heading": 0.0, "obstacles.0.speed_ratio": 0.0},
            "axes": {"sensor.bearing_noise": noise, "obstacles.0.closest_approach": _jitter_axis()},
            "trials": 2 * z.trials,
        },
        "crossing": {
            "fixed": meet,
            "axes": {
                "obstacles.0.heading": {"values": [math.pi, *left, *right]},
                "obstacles.0.speed_ratio": {"values": ratios},
                "sensor.bearing_noise": noise,
                "obstacles.0.closest_approach": _jitter_axis(),
            },
            "trials": z.trials,
        },
        "overtaking": {
            "fixed": {**meet, "obstacles.0.heading": 0.0},
            "axes": {
                "obstacles.0.speed_ratio": {"values": [r for r in ratios if r < 1.0] or [0.5]},
                "sensor.bearing_noise": noise,
                "obstacles.0.closest_approach": _jitter_axis(),
            },
            "trials": z.trials,
        },
        "overtaken": {
            "fixed": {**meet, "obstacles.0.heading": 0.0},
            "axes": {
                "obstacles.0.speed_ratio": {"values": [1.0 + r for r in ratios]},
                "sensor.bearing_noise": noise,
                "obstacles.0.closest_approach": _jitter_axis(),
            },
            "trials": z.trials,
        },
        "pursuer": {
            "fixed": {"obstacles.0.start.x": 8.0},  # the base obstacle is a pursuer
            "axes": {
                "obstacles.0.speed_ratio": {"values": ratios},
                "sensor.bearing_noise": noise,
                "obstacles.0.start.y": {"uniform": {"low": -3.0, "high": 3.0}},
            },
            "trials": z.trials,
        },
    }
    out = {}
    for i, fam in enumerate(FAMILIES):
        if fam in z.families:
            out[fam] = {"name": f"{suite}-{fam}", **specs[fam], "seed": seed + i}
    return out


def _pursuer_base(base: dict) -> dict:
    ob = dict(base["obstacles"][0])
    ob.pop("velocity")
    ob.update(kind="pursuit", speed=0.5 * ROBOT_SPEED)
    return {**base, "obstacles": [ob]}


def write_suite(suite: str, methods: list[str], folder: str | Path) -> dict[tuple[str, str], Path]:
    """Write ``folder/base-<method>.yaml`` and ``folder/<family>--<method>.yaml`` sweep files.

    Returns ``{(family, method): sweep file}``. Files are written atomically.
    """
    from losavoid.atomic import write_text

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for method in methods:
        base = base_scenario(method)
        for fam, spec in family_specs(suite).items():
            b = _pursuer_base(base) if fam == "pursuer" else base
            base_name = f"base-{fam}-{method}.yaml" if fam == "pursuer" else f"base-{method}.yaml"
            write_text(folder / base_name, yaml.safe_dump(b, sort_keys=False))
            data = {"name": f"{spec['name']}-{method}", "base": base_name, **spec}
            path = folder / f"{fam}--{method}.yaml"
            write_text(path, yaml.safe_dump(data, sort_keys=False))
            out[(fam, method)] = path
    return out


__all__ = [
    "FAMILIES",
    "SUITES",
    "SuiteSize",
    "base_scenario",
    "crossing_headings",
    "encounter_label",
    "family_specs",
    "write_suite",
]
