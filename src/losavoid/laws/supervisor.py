"""Supervisor: path following + an avoidance method + limits -> Command.

``track_path`` (the follower's commands), the method unit's ``sense`` and
``command`` (``losavoid.methods.MethodUnit``) and ``apply_limits`` are the
functions both the simulator's compiled kernel and the robot runtime call, in
that order. ``Supervisor`` is their object face
(docs/architecture.md, "The Supervisor contract"):
``step(own_pose, measurement, t, state)`` returns ``(Command, state)`` with
the state an explicit value. The follower's integrators freeze while the
previous step's avoidance was on.

For the line-of-sight methods the turn-rate command is
``psi_c' = clip(psi_tr' + active * (-k eta), +-turn_rate_limit)`` and the speed
command the follower's, clipped to ``[speed_min, speed_max]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba.extending import register_jitable

from losavoid.laws.tracking import FollowerGains, Limits, path_follower
from losavoid.paths import PATH_NONE, PathParams, path_errors


@register_jitable(inline="always")
def track_path(path, wx, wy, n_wp, x, y, heading, t, int_along, int_cross, gains, limits, dt,
               freeze, segs=None):  # fmt: skip
    """The path follower's commands for pose ``(x, y, heading)`` (m, m, rad) at ``t`` (s).

    ``path`` is a :class:`~losavoid.paths.PathParams`, ``gains`` a
    :class:`~losavoid.laws.tracking.FollowerGains`, ``limits`` a
    :class:`Limits`; ``path: none`` (hold course) gives the cruise speed and
    zero turn rate. Integrators are frozen while ``freeze`` (avoidance on).
    ``segs`` the polyline's ``paths.segment_table`` (None: computed each step; the same
    result). Returns ``(speed, turn_rate, int_along, int_cross, path_deviation)`` in
    m/s, rad/s, -, -, m.
    """
    if path.kind == PATH_NONE:
        return path.cruise + 0.0 * heading, 0.0 * heading, int_along, int_cross, 0.0 * heading
    e_along, e_cross, p_heading, curv, ff = path_errors(path, wx, wy, n_wp, x, y, heading, t, segs)
    speed, turn, int_along, int_cross = path_follower(
        e_along,
        e_cross,
        p_heading,
        curv,
        ff,
        heading,
        int_along,
        int_cross,
        gains,
        limits.speed_min,
        limits.speed_max,
        dt,
        freeze,
    )
    return speed, turn, int_along, int_cross, np.abs(e_cross)


@register_jitable(inline="always")
def apply_limits(speed, turn, limits):
    """A method's command clipped to the robot's limits: speed to ``[speed_min, speed_max]``
    (m/s), turn rate to ``+-turn_rate_limit`` (rad/s). Broadcasts."""
    limit = limits.turn_rate_limit
    turn = np.minimum(np.maximum(turn, -limit), limit)
    speed = np.minimum(np.maximum(speed, limits.speed_min), limits.speed_max)
    return speed, turn


@dataclass(frozen=True)
class Pose:
    """Planar pose: x, y (m), heading (rad, CCW from the x-axis)."""

    x: float
    y: float
    heading: float


@dataclass(frozen=True)
class Measurement:
    """What the law may see: body-frame bearing beta (rad) and, for the trigger, range (m).

    ``size`` (rad) is the obstacle's apparent angular size, read instead of the
    range by the ``size`` trigger (``los-size``); nan when not measured.
    """

    bearing: float
    range: float = np.inf
    size: float = np.nan


@dataclass(frozen=True)
class Command:
    """Velocity command: speed (m/s) and turn rate (rad/s, CCW positive)."""

    speed: float
    turn_rate: float


@dataclass(frozen=True)
class SupervisorState:
    """Explicit supervisor state: the follower's integrators and the method's own state.

    ``active`` is whether avoidance was on at the last step (the follower's
    integrators freeze while it is); ``method`` the method unit's state (a
    ``NamedTuple``, e.g. ``laws.los_family.LosState``; None: the unit's initial
    state). ``eta`` and ``side`` read the method state's fields of that name
    (0 and +1 when it has none).
    """

    active: bool = False
    int_along: float = 0.0
    int_cross: float = 0.0
    method: tuple | None = None

    @property
    def eta(self) -> float:
        """The method's last eta (rad), 0 if it has none."""
        return float(getattr(self.method, "eta", 0.0))

    @property
    def side(self) -> float:
        """The method's orbit side (+1 left, -1 right), +1 if it has none."""
        return float(getattr(self.method, "side", 1.0))


def readings_of(measurements, t: float):
    """``Measurement`` (or a sequence of them) -> a ``methods.Readings`` of (M,) arrays.

    A measurement with a non-finite bearing is no detection (``valid`` False).
    """
    from losavoid.methods import Readings

    ms = [measurements] if isinstance(measurements, Measurement) else list(measurements)
    bearing = np.array([float(m.bearing) for m in ms], float).reshape(-1)
    return Readings(
        np.full(len(ms), float(t)),
        bearing,
        np.array([float(m.size) for m in ms], float).reshape(-1),
        np.array([float(m.range) for m in ms], float).reshape(-1),
        np.isfinite(bearing),
    )


class Supervisor:
    """The supervisor: ``step(own_pose, measurement, t, state) -> (Command, state)``.

    Built from parameter records and a method unit (or from a scenario with
    :meth:`from_scenario`); it keeps them private and calls the same functions
    as the compiled engine: ``track_path``, the unit's ``sense`` and
    ``command``, then ``apply_limits``.
    """

    def __init__(
        self,
        path: PathParams,
        follower: FollowerGains,
        method: tuple,
        limits: Limits,
        dt: float,
        waypoints: np.ndarray | None = None,
        unit=None,
    ):
        if unit is None:
            from losavoid.laws.los_family import LOS_UNIT

            unit = LOS_UNIT
        self._unit = unit
        self._path = PathParams(*path)
        self._follower = FollowerGains(*follower)
        self._method = unit.record(*method)
        self._limits = Limits(*limits)
        wp = np.zeros((0, 2)) if waypoints is None else np.asarray(waypoints, float)
        wp = wp.reshape(-1, 2)
        self._wx, self._wy, self._n_points = wp[:, 0].copy(), wp[:, 1].copy(), len(wp)
        self.dt = float(dt)

    def step(
        self,
        own_pose: Pose,
        measurement,
        t: float,
        state: SupervisorState,
        own_speed: float = np.nan,
        own_turn_rate: float = np.nan,
    ) -> tuple[Command, SupervisorState]:
        """Commands for one control period of ``dt`` seconds at time ``t`` (s).

        ``measurement``: a :class:`Measurement` or a sequence of them (several
        obstacles); ``own_speed`` (m/s) and ``own_turn_rate`` (rad/s) the robot's
        odometry and gyro, nan when not known.
        """
        from losavoid.methods import Own

        speed_tr, turn_tr, ia, ic, _deviation = track_path(
            self._path,
            self._wx,
            self._wy,
            self._n_points,
            own_pose.x,
            own_pose.y,
            own_pose.heading,
            t,
            state.int_along,
            state.int_cross,
            self._follower,
            self._limits,
            self.dt,
            state.active,
        )
        u, rec = self._unit, self._method
        mstate = state.method if state.method is not None else u.init_state(rec)
        readings = readings_of(measurement, t)
        own = Own(own_pose.heading, float(own_speed), float(own_turn_rate), self.dt)
        mstate = u.sense(rec, mstate, readings, own)
        speed, turn, active, mstate = u.command(rec, mstate, readings, own, speed_tr, turn_tr)
        speed, turn = apply_limits(speed, turn, self._limits)
        mstate = type(mstate)(*(_plain(v) for v in mstate))
        return (
            Command(float(speed), float(turn)),
            SupervisorState(bool(active), float(ia), float(ic), mstate),
        )


def _plain(v):
    """A numpy scalar as the Python bool or float it holds (a state prints and compares plainly)."""
    if isinstance(v, bool | np.bool_):
        return bool(v)
    return float(v) if isinstance(v, float | np.floating) else v
