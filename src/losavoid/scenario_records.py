"""A scenario's parameter records: what the supervisor (and the engine) read from it.

One function per record; :func:`supervisor_for` and the engine's batch
packing both call these, so a scenario becomes the same numbers in a robot
process and in a simulated trial. Importing this module imports neither the
simulator nor pandas.
"""

from __future__ import annotations

import numpy as np

from losavoid.laws.supervisor import Supervisor
from losavoid.laws.tracking import FollowerGains, Limits
from losavoid.methods import MethodUnit, get_method, method_names
from losavoid.paths import PATH_KINDS, PathParams
from losavoid.scenario import Scenario


def engine_methods() -> tuple[str, ...]:
    """The registered methods compiled in the engine (those with a unit), in registry order."""
    return tuple(n for n in method_names() if get_method(n).runs_in == "engine")


def check_engine_method(s: Scenario) -> None:
    """Raise ValueError unless the scenario's method is one the compiled engine runs."""
    m = s.avoidance.method
    if get_method(m).runs_in != "engine":
        raise ValueError(
            f"avoidance.method {m!r} is not compiled in the engine (engine methods: "
            f"{', '.join(engine_methods())}); baselines run in losavoid.experiments.baselines"
        )


def method_unit(s: Scenario) -> MethodUnit:
    """The compiled unit of the scenario's method (``losavoid.methods.MethodUnit``)."""
    check_engine_method(s)
    return get_method(s.avoidance.method).unit


def method_record(s: Scenario) -> tuple:
    """The method unit's record of the scenario's avoidance parameters (its ``to_record``)."""
    check_engine_method(s)
    return s.avoidance.to_record(s)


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


def supervisor_for(scenario: Scenario) -> Supervisor:
    """The supervisor of a scenario's robot, path, follower and avoidance settings: what a
    robot process and ``run --camera`` call, the records the engine packs for a trial."""
    return Supervisor(
        path_params(scenario),
        follower_gains(scenario),
        method_record(scenario),
        limits(scenario),
        scenario.dt,
        waypoints(scenario),
        unit=method_unit(scenario),
    )
