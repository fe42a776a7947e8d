"""Warnings for encounters the law is known to lose: a stored result, never a computation per run.

Two quick checks of a scenario's obstacles against what losavoid has measured and certified
(docs/scenarios.md, "Warnings"); both read numbers stored here, so a run costs nothing more:

* **the benchmark**: each obstacle's encounter is classified as the encounter benchmark
  classifies its suite (docs/compare.md: crossing from the left or the right at the nearest
  measured crossing angle, 30, 90 or 150 deg, head-on, overtaking, overtaken, pursuer) at the
  nearest measured speed ratio (obstacle speed / ``robot.speed``), and the share of the
  benchmark's trials of that one cell that ended under the safety distance is quoted when it is
  above zero. The fixed-side laws keep the obstacle on their left, so they turn
  right, into an obstacle crossing from the left.
* **the certificate**: an obstacle at least as fast as the robot's cruise speed is outside every
  worst-case certificate (one this fast can close in whatever the robot does; the reachability
  certificate never covers ``Vo >= Vr_min``); the line quotes the fastest certified speed in the
  docs (:data:`CERTIFIED_SPEED_MAX`).

An obstacle whose straight-line closest approach stays beyond the detection radius (the robot
holding its course at ``robot.speed``) never triggers the law and gets no line.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from losavoid.scenario import Obstacle, Scenario

BENCHMARK_COMMANDS = (
    "losavoid compare --suite standard",
    "losavoid compare --suite standard --methods los-ahead,los-near,los-size",
)
"""The commands whose ``results.parquet`` gave :data:`BENCHMARK_CELLS` (``python
docs/make_compare.py standard standard-variants``; tables docs/compare/standard.md and
standard-variants.md, which ``tests/test_encounter_cells.py`` checks cell for cell): robot
0.5 m/s, R = 2 m, dsf = 0.3 m, 2 deg of bearing noise, acceleration limits, 200 trials per cell;
the position-based ORCA lost at most 9 trials in 200 in any encounter cell of the same suite."""

# method -> the suite's encounter -> [(speed ratio, trials, under dsf, in contact), ...]
BENCHMARK_CELLS = {
    "los": {
        "static": [(0.0, 200, 0, 0)],
        "head-on": [(0.25, 200, 0, 0), (0.5, 200, 0, 0), (0.75, 200, 1, 0), (1.0, 200, 42, 0)],
        "crossing-left-30": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 162, 0),
            (1.0, 200, 163, 125),
        ],
        "crossing-left-90": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 126, 0),
            (1.0, 200, 152, 57),
        ],
        "crossing-left-150": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 13, 0),
            (1.0, 200, 100, 0),
        ],
        "crossing-right-30": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 0, 0),
        ],
        "crossing-right-90": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 0, 0),
        ],
        "crossing-right-150": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 35, 0),
        ],
        "overtaking": [(0.25, 200, 0, 0), (0.5, 200, 0, 0), (0.75, 200, 102, 0)],
        "overtaken": [(1.25, 200, 0, 0), (1.5, 200, 0, 0), (1.75, 200, 16, 0), (2.0, 200, 38, 10)],
        "pursuer": [(0.25, 200, 0, 0), (0.5, 200, 0, 0), (0.75, 200, 200, 0), (1.0, 200, 200, 77)],
    },
    "los-ahead": {
        "static": [(0.0, 200, 0, 0)],
        "head-on": [(0.25, 200, 0, 0), (0.5, 200, 0, 0), (0.75, 200, 0, 0), (1.0, 200, 42, 0)],
        "crossing-left-30": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 154, 0),
            (1.0, 200, 145, 123),
        ],
        "crossing-left-90": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 124, 0),
            (1.0, 200, 147, 51),
        ],
        "crossing-left-150": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 6, 0),
            (1.0, 200, 96, 0),
        ],
        "crossing-right-30": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 0, 0),
        ],
        "crossing-right-90": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 0, 0),
        ],
        "crossing-right-150": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 35, 0),
        ],
        "overtaking": [(0.25, 200, 0, 0), (0.5, 200, 0, 0), (0.75, 200, 90, 0)],
        "overtaken": [
            (1.25, 200, 122, 54),
            (1.5, 200, 96, 39),
            (1.75, 200, 105, 43),
            (2.0, 200, 95, 34),
        ],
        "pursuer": [(0.25, 200, 0, 0), (0.5, 200, 0, 0), (0.75, 200, 135, 0), (1.0, 200, 200, 0)],
    },
    "los-side": {
        "static": [(0.0, 200, 0, 0)],
        "head-on": [(0.25, 200, 0, 0), (0.5, 200, 0, 0), (0.75, 200, 1, 0), (1.0, 200, 42, 0)],
        "crossing-left-30": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 162, 0),
            (1.0, 200, 163, 125),
        ],
        "crossing-left-90": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 126, 0),
            (1.0, 200, 152, 57),
        ],
        "crossing-left-150": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 13, 0),
            (1.0, 200, 100, 0),
        ],
        "crossing-right-30": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 0, 0),
        ],
        "crossing-right-90": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 0, 0),
        ],
        "crossing-right-150": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 35, 0),
        ],
        "overtaking": [(0.25, 200, 0, 0), (0.5, 200, 0, 0), (0.75, 200, 102, 0)],
        "overtaken": [(1.25, 200, 0, 0), (1.5, 200, 0, 0), (1.75, 200, 16, 0), (2.0, 200, 38, 10)],
        "pursuer": [(0.25, 200, 0, 0), (0.5, 200, 0, 0), (0.75, 200, 200, 0), (1.0, 200, 200, 77)],
    },
    "los-near": {
        "static": [(0.0, 200, 0, 0)],
        "head-on": [(0.25, 200, 0, 0), (0.5, 200, 0, 0), (0.75, 200, 0, 0), (1.0, 200, 0, 0)],
        "crossing-left-30": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 162, 0),
            (1.0, 200, 163, 125),
        ],
        "crossing-left-90": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 126, 0),
            (1.0, 200, 152, 57),
        ],
        "crossing-left-150": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 50, 0),
        ],
        "crossing-right-30": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 158, 0),
            (1.0, 200, 163, 126),
        ],
        "crossing-right-90": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 129, 0),
            (1.0, 200, 127, 56),
        ],
        "crossing-right-150": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 42, 0),
        ],
        "overtaking": [(0.25, 200, 0, 0), (0.5, 200, 0, 0), (0.75, 200, 10, 0)],
        "overtaken": [(1.25, 200, 0, 0), (1.5, 200, 0, 0), (1.75, 200, 28, 0), (2.0, 200, 73, 25)],
        "pursuer": [(0.25, 200, 0, 0), (0.5, 200, 0, 0), (0.75, 200, 200, 0), (1.0, 200, 200, 147)],
    },
    "los-size": {
        "static": [(0.0, 200, 0, 0)],
        "head-on": [(0.25, 200, 0, 0), (0.5, 200, 2, 0), (0.75, 200, 39, 0), (1.0, 200, 64, 8)],
        "crossing-left-30": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 180, 48),
            (1.0, 200, 163, 125),
        ],
        "crossing-left-90": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 128, 0),
            (1.0, 200, 151, 58),
        ],
        "crossing-left-150": [
            (0.25, 200, 0, 0),
            (0.5, 200, 1, 0),
            (0.75, 200, 54, 0),
            (1.0, 200, 105, 10),
        ],
        "crossing-right-30": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 0, 0),
        ],
        "crossing-right-90": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 4, 0),
            (1.0, 200, 28, 1),
        ],
        "crossing-right-150": [
            (0.25, 200, 0, 0),
            (0.5, 200, 2, 0),
            (0.75, 200, 28, 0),
            (1.0, 200, 57, 7),
        ],
        "overtaking": [(0.25, 200, 0, 0), (0.5, 200, 0, 0), (0.75, 200, 124, 0)],
        "overtaken": [(1.25, 200, 0, 0), (1.5, 200, 0, 0), (1.75, 200, 16, 3), (2.0, 200, 43, 17)],
        "pursuer": [
            (0.25, 200, 0, 0),
            (0.5, 200, 30, 0),
            (0.75, 200, 200, 0),
            (1.0, 200, 200, 105),
        ],
    },
    "los-ttc": {
        "static": [(0.0, 200, 0, 0)],
        "head-on": [(0.25, 200, 0, 0), (0.5, 200, 0, 0), (0.75, 200, 0, 0), (1.0, 200, 0, 0)],
        "crossing-left-30": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 0, 0),
        ],
        "crossing-left-90": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 0, 0),
        ],
        "crossing-left-150": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 0, 0),
        ],
        "crossing-right-30": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 0, 0),
        ],
        "crossing-right-90": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 0, 0),
        ],
        "crossing-right-150": [
            (0.25, 200, 0, 0),
            (0.5, 200, 0, 0),
            (0.75, 200, 0, 0),
            (1.0, 200, 1, 0),
        ],
        "overtaking": [(0.25, 200, 0, 0), (0.5, 200, 0, 0), (0.75, 200, 0, 0)],
        "overtaken": [(1.25, 200, 0, 0), (1.5, 200, 1, 0), (1.75, 200, 0, 0), (2.0, 200, 1, 0)],
        "pursuer": [(0.25, 200, 0, 0), (0.5, 200, 0, 0), (0.75, 200, 0, 0), (1.0, 200, 0, 0)],
    },
}


CERTIFIED_METHODS = ("los", "los-ahead", "los-side", "los-near", "los-size")
"""The thesis's law and its variants: the methods the worst-case certificates speak of (the
certificate line below); ``los-ttc`` has no certificate at all (docs/certify.md)."""

CERTIFIED_SPEED_MAX = 0.0559
"""m/s: the fastest obstacle any certificate in losavoid's docs covers for every entry angle
(``losavoid certify examples/certify-small-robot.yaml --reach``: 0.05586 m/s by the barrier
curve, 0.03438 m/s by the 400 x 720 cells, docs/certify.md). Certified speeds scale with the
robot; none reaches ``Vr_min``."""

SAME_COURSE_DEG = 15.0  # |angle between the velocities| below this: overtaking / overtaken
HEAD_ON_DEG = 165.0  # above this: head-on


def _course(sc: Scenario) -> float:
    """The robot's initial course (rad): the line path's heading, else the start heading."""
    return sc.path.heading if sc.path.kind == "line" else sc.robot.start.heading


def _velocity(o: Obstacle) -> tuple[float, float] | None:
    """The obstacle's initial velocity (m/s), None for pursuers (and schedules' first leg)."""
    if o.kind == "constant":
        return (o.velocity.x, o.velocity.y)
    if o.kind == "schedule":
        return tuple(o.schedule_velocities[0])
    if o.kind == "waypoints":
        wx, wy = o.waypoints[0]
        dx, dy = wx - o.start.x, wy - o.start.y
        n = math.hypot(dx, dy)
        return (0.0, 0.0) if n == 0.0 else (o.speed * dx / n, o.speed * dy / n)
    return None


def _meets(sc: Scenario, o: Obstacle, v: tuple[float, float]) -> bool:
    """True when, both moving straight (robot on its course at cruise speed), the obstacle's
    surface comes within the detection radius during the run."""
    radius = getattr(sc.avoidance, "detection_radius", math.inf)
    psi = _course(sc)
    rx, ry = sc.robot.start.x, sc.robot.start.y
    px, py = o.start.x - rx, o.start.y - ry
    vx, vy = v[0] - sc.robot.speed * math.cos(psi), v[1] - sc.robot.speed * math.sin(psi)
    vv = vx * vx + vy * vy
    t = 0.0 if vv == 0.0 else min(max(-(px * vx + py * vy) / vv, 0.0), sc.duration)
    return math.hypot(px + vx * t, py + vy * t) - o.radius <= radius


def encounter_group(sc: Scenario, o: Obstacle) -> tuple[str, float, float | None] | None:
    """The benchmark's group of this obstacle's encounter, its speed ratio and crossing angle.

    The angle (deg, between the two courses) for crossings, else None. None when the
    obstacle is static or never comes within the detection radius.
    """
    ratio_of = 1.0 / sc.robot.speed
    v = _velocity(o)
    if v is None:  # pursuit, intercept: the benchmark's pursuers
        return ("pursuer", o.speed * ratio_of, None)
    speed = math.hypot(*v)
    if speed == 0.0 or not _meets(sc, o, v):
        return None
    psi = _course(sc)
    rel = math.atan2(v[1], v[0]) - psi
    rel = (rel + math.pi) % (2.0 * math.pi) - math.pi  # obstacle course relative to the robot's
    angle = math.degrees(abs(rel))
    ratio = speed * ratio_of
    if angle < SAME_COURSE_DEG:
        ahead = (o.start.x - sc.robot.start.x) * math.cos(psi) + (
            o.start.y - sc.robot.start.y
        ) * math.sin(psi)
        return ("overtaking" if ahead > 0.0 else "overtaken", ratio, None)
    if angle > HEAD_ON_DEG:
        return ("head-on", ratio, None)
    side = "crossing-left" if rel < 0.0 else "crossing-right"  # moving to our right: from the left
    return (side, ratio, angle)


def _cell(
    method: str, group: str, ratio: float, angle: float | None
) -> tuple[str, float, int, int, int, bool] | None:
    """The benchmark cell nearest in crossing angle, then in speed ratio, and its name.

    Returns ``(encounter, ratio, trials, under dsf, in contact, beyond)``, ``beyond`` when
    the ratio is past the fastest the benchmark measured for that encounter.
    """
    table = BENCHMARK_CELLS.get(method, {})
    if angle is None:
        encounter = group
    else:
        angles = [int(e.rsplit("-", 1)[1]) for e in table if e.startswith(group + "-")]
        if not angles:
            return None
        encounter = f"{group}-{min(angles, key=lambda a: abs(a - angle))}"
    cells = table.get(encounter)
    if not cells:
        return None
    best = min(cells, key=lambda c: abs(c[0] - ratio))
    return (encounter, *best, ratio > cells[-1][0] * 1.1)


_WORDS = {
    "crossing-left": "crosses from the left",
    "crossing-right": "crosses from the right",
    "head-on": "comes head-on",
    "overtaking": "is overtaken by the robot",
    "overtaken": "overtakes the robot",
    "pursuer": "pursues the robot",
}


def encounter_warnings(sc: Scenario) -> list[str]:
    """One line per obstacle whose encounter the benchmark or the certificates say is lost."""
    method = sc.avoidance.method
    out: list[str] = []
    for i, o in enumerate(sc.obstacles):
        found = encounter_group(sc, o)
        if found is None:
            continue
        group, ratio, angle = found
        speed = ratio * sc.robot.speed
        cell = _cell(method, group, ratio, angle)
        if cell is not None and cell[3] > 0:
            encounter, r, n, lost, contact, beyond = cell
            cell_name = f"{encounter} @ {r:g}" + (", the fastest it measured" if beyond else "")
            turn = (
                f" ({method} keeps the obstacle on its left: it turns right, into this one)"
                if group == "crossing-left" and method in ("los", "los-ahead", "los-size")
                else ""
            )
            out.append(
                f"obstacles.{i}: {_WORDS[group]} at {ratio:.3g} times the robot's speed{turn}; "
                f"the encounter benchmark measured {lost} of {n} such trials "
                f"({100.0 * lost / n:.0f} %) under the safety distance, {contact} in contact "
                f"({method}, standard suite, {cell_name}; docs/compare.md)"
            )
        if method in CERTIFIED_METHODS and speed >= sc.robot.speed:
            out.append(
                f"obstacles.{i}: speed {speed:.3g} m/s is not below the robot's "
                f"{sc.robot.speed:g} m/s: no worst-case certificate covers it (an obstacle this "
                "fast can close in whatever the robot does; the fastest certified in "
                f"docs/certify.md is {CERTIFIED_SPEED_MAX:g} m/s)"
            )
    return out
