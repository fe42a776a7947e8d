"""A scenario's parameter records: what the supervisor (and the engine) read from it.

One function per record; ``Supervisor.from_scenario`` and the engine's batch
packing both call these, so a scenario becomes the same numbers in a robot
process and in a simulated trial. Importing this module imports neither the
simulator nor pandas.
"""

from __future__ import annotations

import numpy as np

from losavoid.laws.avoidance import SIDE_LEFT, SIDE_LOS_RATE, SIDE_NEAR, LosLaw
from losavoid.laws.supervisor import Limits
from losavoid.laws.tracking import FollowerGains
from losavoid.laws.triggers import TRIGGER_KINDS, Trigger
from losavoid.paths import PATH_KINDS, PathParams
from losavoid.scenario import Scenario

# the avoidance methods the compiled laws cover (see losavoid.methods)
ENGINE_METHODS = ("los", "los-ahead", "los-side", "los-near", "los-size")
SIDE_MODES = {"los-side": SIDE_LOS_RATE, "los-near": SIDE_NEAR}


def check_engine_method(s: Scenario) -> None:
    """Raise ValueError unless the scenario's method is one the compiled laws run."""
    m = s.avoidance.method
    if m not in ENGINE_METHODS:
        raise ValueError(
            f"avoidance.method {m!r} is not compiled in the engine (engine methods: "
            f"{', '.join(ENGINE_METHODS)}); baselines run in losavoid.experiments.baselines"
        )


def los_law(s: Scenario) -> LosLaw:
    """The LOS law's gain k (1/s) and orbit-side rule (``los-side``: its filter's settings)."""
    check_engine_method(s)
    a = s.avoidance
    mode = SIDE_MODES.get(a.method, SIDE_LEFT)
    if a.method == "los-side":
        return LosLaw(a.gain, mode, a.rate_window, a.lookout)
    return LosLaw(a.gain, mode)


def trigger(s: Scenario) -> Trigger:
    """Trigger kind and radii (m); no release radius means release at R."""
    a = s.avoidance
    release = a.release_radius if a.release_radius is not None else a.detection_radius
    diameter = a.diameter if a.method == "los-size" else 0.0
    return Trigger(TRIGGER_KINDS[a.trigger], a.detection_radius, release, diameter)


def limits(s: Scenario) -> Limits:
    """The robot's speed range (m/s) and turn-rate bound (rad/s)."""
    r = s.robot
    return Limits(r.speed_limits[0], r.speed_limits[1], r.turn_rate_limit)


def follower_gains(s: Scenario) -> FollowerGains:
    """The follower's gains; its turn-rate bound defaults to the robot's."""
    f = s.follower
    limit = f.turn_rate_limit if f.turn_rate_limit is not None else s.robot.turn_rate_limit
    return FollowerGains(
        f.speed_p, f.speed_i, f.heading_p, f.lookahead, f.cross_i, limit, f.integrator_limit
    )


def waypoints(s: Scenario) -> np.ndarray | None:
    """The polyline (N, 2) of a ``waypoints`` path (m), else None."""
    return np.asarray(s.path.points, float) if s.path.kind == "waypoints" else None


def path_params(s: Scenario) -> PathParams:
    """The path record for a scenario's path, cruise speed and robot start."""
    p, r = s.path, s.robot.start
    kind, cruise = PATH_KINDS[p.kind], s.robot.speed
    if p.kind == "line":
        s0 = (r.x - p.start.x) * np.cos(p.heading) + (r.y - p.start.y) * np.sin(p.heading)
        return PathParams(kind, cruise, x0=p.start.x, y0=p.start.y, heading=p.heading, s0=float(s0))
    if p.kind == "circle":
        return PathParams(
            kind,
            cruise,
            x0=p.center.x,
            y0=p.center.y,
            radius=p.radius,
            direction=1.0 if p.direction == "ccw" else -1.0,
            phase0=float(np.arctan2(r.y - p.center.y, r.x - p.center.x)),
        )
    if p.kind == "waypoints":
        pts = np.asarray(p.points, float)
        return PathParams(kind, cruise, length=float(np.hypot(*np.diff(pts, axis=0).T).sum()))
    return PathParams(kind, cruise)
