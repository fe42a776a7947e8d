"""A scenario's parameter records: what the supervisor (and the engine) read from it.

One function per record; ``Supervisor.from_scenario`` and the engine's batch
packing both call these, so a scenario becomes the same numbers in a robot
process and in a simulated trial. Importing this module imports neither the
simulator nor pandas.
"""

from __future__ import annotations

import numpy as np

from losavoid.laws.avoidance import LosLaw
from losavoid.laws.supervisor import Limits
from losavoid.laws.tracking import FollowerGains
from losavoid.laws.triggers import TRIGGER_KINDS, Trigger
from losavoid.paths import PATH_KINDS, PathParams
from losavoid.scenario import Scenario


def los_law(s: Scenario) -> LosLaw:
    """The LOS law's gain k (1/s)."""
    return LosLaw(s.avoidance.gain)


def trigger(s: Scenario) -> Trigger:
    """Trigger kind and radii (m); no release radius means release at R."""
    a = s.avoidance
    release = a.release_radius if a.release_radius is not None else a.detection_radius
    return Trigger(TRIGGER_KINDS[a.trigger], a.detection_radius, release)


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
