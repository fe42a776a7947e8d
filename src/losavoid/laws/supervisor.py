"""Supervisor: path following + LOS avoidance + limits -> Command.

``track_path`` (the follower's commands) and ``supervisor_step`` (trigger,
law, limits) are the functions both the simulator's compiled kernel and the
robot runtime call, in that order. ``Supervisor`` is their object face
(docs/architecture.md, "The Supervisor contract"):
``step(own_pose, measurement, t, state)`` returns ``(Command, state)`` with
the state an explicit value. The follower's integrators freeze while the
previous step's avoidance was on.

Turn-rate command: ``psi_c' = clip(psi_tr' + active * (-k eta), +-turn_rate_limit)``;
speed command: the follower's, clipped to ``[speed_min, speed_max]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba.extending import register_jitable

from losavoid.geometry import eta_from_bearing
from losavoid.laws.avoidance import LosLaw, los_avoidance_turn_rate, orbit_eta, orbit_side
from losavoid.laws.los_side import los_rate_filter
from losavoid.laws.los_size import range_from_size
from losavoid.laws.tracking import FollowerGains, path_follower
from losavoid.laws.triggers import TRIGGER_SIZE, Trigger, trigger_on
from losavoid.paths import PATH_NONE, PathParams, path_errors


class Limits(NamedTuple):
    """Actuator limits (read by :func:`track_path` and :func:`supervisor_step`)."""

    speed_min: float  # m/s
    speed_max: float  # m/s
    turn_rate_limit: float  # rad/s


@register_jitable(inline="always")
def track_path(
    path, wx, wy, n_wp, x, y, heading, t, int_along, int_cross, gains, limits, dt, freeze
):
    """The path follower's commands for pose ``(x, y, heading)`` (m, m, rad) at ``t`` (s).

    ``path`` is a :class:`~losavoid.paths.PathParams`, ``gains`` a
    :class:`~losavoid.laws.tracking.FollowerGains`, ``limits`` a
    :class:`Limits`; ``path: none`` (hold course) gives the cruise speed and
    zero turn rate. Integrators are frozen while ``freeze`` (avoidance on).
    Returns ``(speed, turn_rate, int_along, int_cross, path_deviation)`` in
    m/s, rad/s, -, -, m.
    """
    if path.kind == PATH_NONE:
        return path.cruise + 0.0 * heading, 0.0 * heading, int_along, int_cross, 0.0 * heading
    e_along, e_cross, p_heading, curv, ff = path_errors(path, wx, wy, n_wp, x, y, heading, t)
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


@register_jitable(inline="always")  # inlined in the engine: no call per step
def supervisor_step(
    speed_tr, turn_tr, meas_range, meas_bearing, active_prev, law, trigger, limits, side_prev,
    lam_rate,
):  # fmt: skip
    """Tracking commands + the LOS law while triggered + limits -> the command.

    The law (a :class:`~losavoid.laws.avoidance.LosLaw`) sees only
    ``meas_bearing`` (rad, body frame); ``meas_range`` (m, ``inf`` when
    nothing is seen) feeds only the trigger (a
    :class:`~losavoid.laws.triggers.Trigger`). The orbit side (+1: obstacle on
    the left, the thesis; -1: on the right) is ``side_prev`` unless avoidance
    switches on now, when ``law.side_mode`` chooses it (``lam_rate``, rad/s, is
    the filtered LOS rate ``los-side`` uses). All arguments but the records are
    floats or arrays that broadcast. Returns ``(speed, turn_rate, active, eta,
    side)`` in m/s, rad/s, bool, rad, +-1.
    """
    active = trigger_on(trigger, meas_range, meas_bearing, active_prev)
    eta_left = eta_from_bearing(meas_bearing)
    side = orbit_side(law.side_mode, active > active_prev, side_prev, eta_left, lam_rate)
    eta = orbit_eta(eta_left, side)
    turn = turn_tr + active * los_avoidance_turn_rate(eta, law.gain)
    limit = limits.turn_rate_limit
    turn = np.minimum(np.maximum(turn, -limit), limit)
    speed = np.minimum(np.maximum(speed_tr, limits.speed_min), limits.speed_max)
    return speed, turn, active, eta, side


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
    """Explicit supervisor state: trigger latch, follower integrators, orbit side, LOS filter.

    ``side`` is +1 (obstacle kept on the left) or -1; ``lam``, ``lam_rate`` (rad,
    rad/s) the LOS-angle filter of ``los-side``, ``tracking`` whether it runs.
    """

    active: bool = False
    int_along: float = 0.0
    int_cross: float = 0.0
    eta: float = 0.0
    side: float = 1.0
    lam: float = 0.0
    lam_rate: float = 0.0
    tracking: bool = False


class Supervisor:
    """The supervisor: ``step(own_pose, measurement, t, state) -> (Command, state)``.

    Built from parameter records (or from a scenario with :meth:`from_scenario`);
    it keeps them private and calls the same functions as the compiled engine.
    """

    def __init__(
        self,
        path: PathParams,
        follower: FollowerGains,
        law: LosLaw,
        trigger: Trigger,
        limits: Limits,
        dt: float,
        waypoints: np.ndarray | None = None,
    ):
        self._path = PathParams(*path)
        self._follower = FollowerGains(*follower)
        self._law = LosLaw(*law)
        self._trigger = Trigger(*trigger)
        self._limits = Limits(*limits)
        wp = np.zeros((0, 2)) if waypoints is None else np.asarray(waypoints, float)
        wp = wp.reshape(-1, 2)
        self._wx, self._wy, self._n_points = wp[:, 0].copy(), wp[:, 1].copy(), len(wp)
        self.dt = float(dt)

    @classmethod
    def from_scenario(cls, scenario) -> Supervisor:
        """The supervisor of a scenario's robot, path, follower and avoidance settings."""
        from losavoid.laws import scenario_records as rec

        return cls(
            rec.path_params(scenario),
            rec.follower_gains(scenario),
            rec.los_law(scenario),
            rec.trigger(scenario),
            rec.limits(scenario),
            scenario.dt,
            rec.waypoints(scenario),
        )

    def step(
        self, own_pose: Pose, measurement: Measurement, t: float, state: SupervisorState
    ) -> tuple[Command, SupervisorState]:
        """Commands for one control period of ``dt`` seconds at time ``t`` (s)."""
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
        law, trig = self._law, self._trigger
        meas_range = measurement.range
        if trig.kind == TRIGGER_SIZE:  # a camera: the range the known-size obstacle would be at
            size = measurement.size
            meas_range = np.inf if not np.isfinite(size) else range_from_size(size, trig.diameter)
        seen = meas_range <= max(trig.detection_radius, trig.release_radius) + law.lookout
        lam, rate, tracking = state.lam, state.lam_rate, False
        if seen and np.isfinite(measurement.bearing):
            lam, rate = los_rate_filter(
                lam, rate, state.tracking, own_pose.heading + measurement.bearing, self.dt,
                law.rate_window,
            )  # fmt: skip
            tracking = True
        speed, turn, active, eta, side = supervisor_step(
            speed_tr, turn_tr, meas_range, measurement.bearing, state.active, law, trig,
            self._limits, state.side, rate,
        )  # fmt: skip
        return (
            Command(float(speed), float(turn)),
            SupervisorState(
                bool(active),
                float(ia),
                float(ic),
                float(eta),
                float(side),
                float(lam),
                float(rate),
                tracking,
            ),
        )
