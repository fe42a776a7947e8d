"""Warnings for encounters the law is known to lose: a stored result, never a computation per run.

Two quick checks of a scenario's obstacles against what losavoid has measured and certified
(docs/scenarios.md, "Warnings"); both read numbers stored here, so a run costs nothing more:

* **the benchmark**: each obstacle's encounter is classified as the encounter benchmark
  classifies its suite (docs/compare.md: crossing from the left or the right, head-on,
  overtaking, overtaken, pursuer) at its speed ratio (obstacle speed / ``robot.speed``), and the
  share of the benchmark's trials of that cell that ended under the safety distance is quoted
  when it is above zero. The fixed-side laws keep the obstacle on their left, so they turn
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

BENCHMARK_COMMAND = (
    "losavoid compare --suite standard --methods los,los-ahead,los-side,los-near,los-size"
)
"""The command whose ``results.parquet`` gave :data:`BENCHMARK_CELLS` (30 s encounters, robot
0.5 m/s, R = 2 m, dsf = 0.3 m, bearing noise 0 and 2 deg; the position-based ORCA lost no
crossing of the same suite)."""

# method -> encounter group -> [(speed ratio, trials, under dsf, in contact), ...]
BENCHMARK_CELLS = {
    "los": {
        "crossing-left": [(0.25, 60, 0, 0), (0.5, 60, 0, 0), (0.75, 60, 24, 0), (1.0, 60, 39, 20)],
        "crossing-right": [(0.25, 60, 0, 0), (0.5, 60, 0, 0), (0.75, 60, 0, 0), (1.0, 60, 0, 0)],
        "head-on": [(0.25, 12, 0, 0), (0.5, 12, 0, 0), (0.75, 12, 0, 0), (1.0, 12, 2, 0)],
        "overtaken": [(1.25, 12, 0, 0), (1.5, 12, 0, 0), (1.75, 12, 0, 0), (2.0, 12, 2, 0)],
        "overtaking": [(0.25, 12, 0, 0), (0.5, 12, 0, 0), (0.75, 12, 9, 0)],
        "pursuer": [(0.25, 12, 0, 0), (0.5, 12, 0, 0), (0.75, 12, 12, 0), (1.0, 12, 12, 5)],
        "static": [(0.0, 24, 0, 0)],
    },
    "los-ahead": {
        "crossing-left": [(0.25, 60, 0, 0), (0.5, 60, 0, 0), (0.75, 60, 24, 0), (1.0, 60, 38, 16)],
        "crossing-right": [(0.25, 60, 0, 0), (0.5, 60, 0, 0), (0.75, 60, 0, 0), (1.0, 60, 0, 0)],
        "head-on": [(0.25, 12, 0, 0), (0.5, 12, 0, 0), (0.75, 12, 0, 0), (1.0, 12, 1, 0)],
        "overtaken": [(1.25, 12, 7, 2), (1.5, 12, 9, 4), (1.75, 12, 6, 3), (2.0, 12, 8, 4)],
        "overtaking": [(0.25, 12, 0, 0), (0.5, 12, 0, 0), (0.75, 12, 7, 0)],
        "pursuer": [(0.25, 12, 0, 0), (0.5, 12, 0, 0), (0.75, 12, 3, 0), (1.0, 12, 12, 0)],
        "static": [(0.0, 24, 0, 0)],
    },
    "los-near": {
        "crossing-left": [(0.25, 60, 0, 0), (0.5, 60, 0, 0), (0.75, 60, 24, 0), (1.0, 60, 37, 20)],
        "crossing-right": [(0.25, 60, 0, 0), (0.5, 60, 0, 0), (0.75, 60, 26, 0), (1.0, 60, 35, 15)],
        "head-on": [(0.25, 12, 0, 0), (0.5, 12, 0, 0), (0.75, 12, 0, 0), (1.0, 12, 0, 0)],
        "overtaken": [(1.25, 12, 0, 0), (1.5, 12, 0, 0), (1.75, 12, 0, 0), (2.0, 12, 3, 0)],
        "overtaking": [(0.25, 12, 0, 0), (0.5, 12, 0, 0), (0.75, 12, 2, 0)],
        "pursuer": [(0.25, 12, 0, 0), (0.5, 12, 0, 0), (0.75, 12, 12, 0), (1.0, 12, 12, 9)],
        "static": [(0.0, 24, 0, 0)],
    },
    "los-side": {
        "crossing-left": [(0.25, 60, 0, 0), (0.5, 60, 0, 0), (0.75, 60, 9, 0), (1.0, 60, 14, 7)],
        "crossing-right": [(0.25, 60, 0, 0), (0.5, 60, 0, 0), (0.75, 60, 4, 0), (1.0, 60, 14, 3)],
        "head-on": [(0.25, 12, 0, 0), (0.5, 12, 0, 0), (0.75, 12, 0, 0), (1.0, 12, 0, 0)],
        "overtaken": [(1.25, 12, 0, 0), (1.5, 12, 0, 0), (1.75, 12, 0, 0), (2.0, 12, 0, 0)],
        "overtaking": [(0.25, 12, 0, 0), (0.5, 12, 0, 0), (0.75, 12, 9, 0)],
        "pursuer": [(0.25, 12, 0, 0), (0.5, 12, 0, 0), (0.75, 12, 12, 0), (1.0, 12, 12, 8)],
        "static": [(0.0, 24, 0, 0)],
    },
    "los-size": {
        "crossing-left": [(0.25, 60, 0, 0), (0.5, 60, 0, 0), (0.75, 60, 24, 2), (1.0, 60, 39, 20)],
        "crossing-right": [(0.25, 60, 0, 0), (0.5, 60, 0, 0), (0.75, 60, 0, 0), (1.0, 60, 1, 0)],
        "head-on": [(0.25, 12, 0, 0), (0.5, 12, 0, 0), (0.75, 12, 0, 0), (1.0, 12, 2, 0)],
        "overtaken": [(1.25, 12, 0, 0), (1.5, 12, 0, 0), (1.75, 12, 0, 0), (2.0, 12, 2, 0)],
        "overtaking": [(0.25, 12, 0, 0), (0.5, 12, 0, 0), (0.75, 12, 9, 0)],
        "pursuer": [(0.25, 12, 0, 0), (0.5, 12, 0, 0), (0.75, 12, 12, 0), (1.0, 12, 12, 5)],
        "static": [(0.0, 24, 0, 0)],
    },
}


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


def encounter_group(sc: Scenario, o: Obstacle) -> tuple[str, float] | None:
    """The benchmark's group of this obstacle's encounter and its speed ratio, or None.

    None when the obstacle is static or never comes within the detection radius.
    """
    ratio_of = 1.0 / sc.robot.speed
    v = _velocity(o)
    if v is None:  # pursuit, intercept: the benchmark's pursuers
        return ("pursuer", o.speed * ratio_of)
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
        return ("overtaking" if ahead > 0.0 else "overtaken", ratio)
    if angle > HEAD_ON_DEG:
        return ("head-on", ratio)
    return ("crossing-left" if rel < 0.0 else "crossing-right", ratio)  # moving to our right


def _cell(method: str, group: str, ratio: float) -> tuple[float, int, int, int, bool] | None:
    """The benchmark cell nearest in speed ratio, and whether the ratio is beyond the table."""
    cells = BENCHMARK_CELLS.get(method, {}).get(group)
    if not cells:
        return None
    best = min(cells, key=lambda c: abs(c[0] - ratio))
    return (*best, ratio > cells[-1][0] * 1.1)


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
        group, ratio = found
        speed = ratio * sc.robot.speed
        cell = _cell(method, group, ratio)
        if cell is not None and cell[2] > 0:
            r, n, lost, contact, beyond = cell
            cell_name = f"speed ratio {r:g}" + (", the fastest it measured" if beyond else "")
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
        if method in BENCHMARK_CELLS and speed >= sc.robot.speed:
            out.append(
                f"obstacles.{i}: speed {speed:.3g} m/s is not below the robot's "
                f"{sc.robot.speed:g} m/s: no worst-case certificate covers it (an obstacle this "
                "fast can close in whatever the robot does; the fastest certified in "
                f"docs/certify.md is {CERTIFIED_SPEED_MAX:g} m/s)"
            )
    return out
