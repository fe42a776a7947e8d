"""Warnings for values that are legal but look like a unit mistake (docs/scenarios.md, "Warnings").

Every file is in SI units and radians. A value that is far more plausible in degrees (a heading
of 90, a bearing noise of 3) or far outside the encounter's own scale (a detection radius of
200 m for a robot that travels 10 m) is run as given, with one line naming the field, the value
and what it would be in the unit the file expects.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # scenario.py imports this module
    from losavoid.scenario import Scenario

FULL_TURN = 2.0 * math.pi
"""An angle (rad) above this in magnitude is more than a full turn: likely degrees."""

NOISE_RAD = 0.35
"""A bearing-noise standard deviation (rad, about 20 degrees) above which a camera is useless."""

TURN_RATE_RAD_S = 4.0 * math.pi
"""A turn rate (rad/s, two turns a second) above which a ground robot's limit is likely deg/s."""

SCALE_FACTOR = 10.0
"""A length more than this many times the encounter's scale (m) is likely in the wrong unit."""


def _deg_hint(value: float, unit: str = "rad") -> str:
    return f"{value:g} degrees is {math.radians(value):.4g} {unit}"


def encounter_scale(sc: Scenario) -> float:
    """The encounter's length scale (m): how far the robot can go plus how far away things start.

    ``robot.speed * duration`` (the cruise) plus the largest distance from the robot's start to
    an obstacle's start (1 m at least).
    """
    s = sc.robot.start
    far = max((math.hypot(o.start.x - s.x, o.start.y - s.y) for o in sc.obstacles), default=0.0)
    return max(sc.robot.speed * sc.duration + far, 1.0)


def unit_warnings(sc: Scenario) -> list[str]:
    """One line per value that looks like degrees for radians or a length far off the scale."""
    out: list[str] = []
    angles = [("robot.start.heading", sc.robot.start.heading)]
    if sc.path.kind == "line":
        angles.append(("path.heading", sc.path.heading))
    for field, value in angles:
        if abs(value) > FULL_TURN:
            out.append(
                f"{field}: {value:g} rad is more than a full turn (2 pi = 6.283 rad); angles are "
                f"in radians: {_deg_hint(value)}"
            )
    noise = sc.sensor.bearing_noise
    if noise > NOISE_RAD:
        out.append(
            f"sensor.bearing_noise: {noise:g} rad ({math.degrees(noise):.0f} degrees, standard "
            f"deviation) leaves the bearing almost random; angles are in radians: "
            f"{_deg_hint(noise)}"
        )
    rates = [("robot.turn_rate_limit", sc.robot.turn_rate_limit)]
    if sc.follower.turn_rate_limit is not None:
        rates.append(("follower.turn_rate_limit", sc.follower.turn_rate_limit))
    for field, value in rates:
        if value > TURN_RATE_RAD_S:
            out.append(
                f"{field}: {value:g} rad/s is more than two turns a second; turn rates are in "
                f"rad/s: {_deg_hint(value, 'rad/s').replace('degrees', 'degrees/s')}"
            )
    scale = encounter_scale(sc)
    lengths = [("safety_distance", sc.safety_distance)]
    for key in ("detection_radius", "release_radius"):
        value = getattr(sc.avoidance, key, None)
        if value is not None:
            lengths.append((f"avoidance.{key}", value))
    lengths += [(f"obstacles.{i}.radius", o.radius) for i, o in enumerate(sc.obstacles)]
    for field, value in lengths:
        if value > SCALE_FACTOR * scale:
            out.append(
                f"{field}: {value:g} m is more than {SCALE_FACTOR:g} times this encounter's scale "
                f"({scale:.3g} m: the robot's cruise over {sc.duration:g} s plus the farthest "
                "obstacle's start); lengths are in metres"
            )
    radius = getattr(sc.avoidance, "detection_radius", None)
    if radius is not None and radius <= sc.safety_distance:
        out.append(
            f"avoidance.detection_radius: {radius:g} m is not beyond safety_distance "
            f"{sc.safety_distance:g} m: avoidance starts only once the safety distance is lost"
        )
    return out
