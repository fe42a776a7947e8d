"""Supervisor: path following + LOS avoidance + limits -> Command.

``track_path`` (the follower's commands) and ``supervisor_step`` (trigger,
law, limits) are the functions both the simulator's compiled kernel and the
robot runtime call, in that order. ``Supervisor`` is their object face
(docs/architecture.md, "The Supervisor contract"): ``step(own_pose, measurement, t, state)``
returns ``(Command, state)`` with the state an explicit value. The follower's
integrators freeze while the previous step's avoidance was on.

Turn-rate command: ``psi_c' = clip(psi_tr' + active * (-k eta), +-turn_rate_limit)``;
speed command: the follower's, clipped to ``[speed_min, speed_max]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba.extending import register_jitable

from losavoid.geometry import eta_from_bearing
from losavoid.laws.avoidance import los_avoidance_turn_rate
from losavoid.laws.tracking import N_FOLLOWER_PARAMS, path_follower
from losavoid.laws.triggers import TRIGGER_KINDS, avoidance_trigger
from losavoid.paths import PATH_KINDS, PATH_NONE, path_errors

# control parameter vector layout
C_GAIN = 0  # k, 1/s
C_TRIGGER = 1  # trigger kind code
C_DETECTION = 2  # R, m
C_RELEASE = 3  # release radius, m (>= R)
C_TURN_LIMIT = 4  # rad/s
C_SPEED_MIN = 5  # m/s
C_SPEED_MAX = 6  # m/s
C_CRUISE = 7  # m/s
N_CONTROL_PARAMS = 8


@register_jitable(inline="always")
def track_path(
    path_kind, path_params, wx, wy, n_wp, x, y, heading, t, int_along, int_cross, cp, fp, dt, freeze
):
    """The path follower's commands for pose ``(x, y, heading)`` (m, m, rad) at ``t`` (s).

    ``path_kind`` is a scalar ``losavoid.paths`` code; ``path: none`` (hold
    course) gives the cruise speed and zero turn rate. Integrators are frozen
    while ``freeze`` (avoidance on). Returns ``(speed, turn_rate, int_along,
    int_cross, path_deviation)`` in m/s, rad/s, -, -, m.
    """
    if path_kind == PATH_NONE:
        return cp[C_CRUISE] + 0.0 * heading, 0.0 * heading, int_along, int_cross, 0.0 * heading
    e_along, e_cross, p_heading, curv, ff = path_errors(
        path_kind, path_params, wx, wy, n_wp, x, y, heading, t, cp[C_CRUISE]
    )
    speed, turn, int_along, int_cross = path_follower(
        e_along,
        e_cross,
        p_heading,
        curv,
        ff,
        heading,
        int_along,
        int_cross,
        fp,
        cp[C_SPEED_MIN],
        cp[C_SPEED_MAX],
        dt,
        freeze,
    )
    return speed, turn, int_along, int_cross, np.abs(e_cross)


@register_jitable
def supervisor_step(speed_tr, turn_tr, meas_range, meas_bearing, active_prev, cp):
    """Tracking commands + the LOS law while triggered + limits -> the command.

    The law sees only ``meas_bearing`` (rad, body frame); ``meas_range`` (m,
    ``inf`` when nothing is seen) feeds only the trigger. All arguments but the
    parameter vector ``cp`` are floats or arrays that broadcast. Returns
    ``(speed, turn_rate, active, eta)`` in m/s, rad/s, bool, rad.
    """
    active = avoidance_trigger(
        cp[C_TRIGGER], meas_range, meas_bearing, active_prev, cp[C_DETECTION], cp[C_RELEASE]
    )
    eta = eta_from_bearing(meas_bearing)
    turn = turn_tr + active * los_avoidance_turn_rate(eta, cp[C_GAIN])
    limit = cp[C_TURN_LIMIT]
    turn = np.minimum(np.maximum(turn, -limit), limit)
    speed = np.minimum(np.maximum(speed_tr, cp[C_SPEED_MIN]), cp[C_SPEED_MAX])
    return speed, turn, active, eta


@dataclass(frozen=True)
class Pose:
    """Planar pose: x, y (m), heading (rad, CCW from the x-axis)."""

    x: float
    y: float
    heading: float


@dataclass(frozen=True)
class Measurement:
    """What the law may see: body-frame bearing beta (rad) and, for the trigger, range (m)."""

    bearing: float
    range: float = np.inf


@dataclass(frozen=True)
class Command:
    """Velocity command: speed (m/s) and turn rate (rad/s, CCW positive)."""

    speed: float
    turn_rate: float


@dataclass(frozen=True)
class SupervisorState:
    """Explicit supervisor state: trigger latch and follower integrators."""

    active: bool = False
    int_along: float = 0.0
    int_cross: float = 0.0
    eta: float = 0.0


@dataclass(frozen=True)
class PathTracker:
    """A path (kind name, parameter vector, polyline) and follower gains (see laws.tracking)."""

    kind: str
    params: np.ndarray
    follower: np.ndarray
    waypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


@dataclass(frozen=True)
class Limits:
    """Actuator limits: speed range (m/s) and turn-rate bound (rad/s)."""

    speed_min: float
    speed_max: float
    turn_rate_limit: float


@dataclass(frozen=True)
class TriggerSpec:
    """Trigger kind (``range`` or ``range_ahead``) and radii (m)."""

    kind: str
    detection_radius: float
    release_radius: float


class Supervisor:
    """The supervisor (docs/architecture.md): ``step(own_pose, measurement, t, state)``.

    Returns ``(Command, state)``.
    """

    def __init__(
        self,
        tracker: PathTracker,
        avoidance_gain: float,
        trigger: TriggerSpec,
        limits: Limits,
        cruise_speed: float,
        dt: float,
    ):
        if len(tracker.follower) != N_FOLLOWER_PARAMS:
            raise ValueError(f"tracker.follower: expected {N_FOLLOWER_PARAMS} gains")
        self.path_kind = PATH_KINDS[tracker.kind]
        self.path_params = np.asarray(tracker.params, dtype=float)
        self.fp = np.asarray(tracker.follower, dtype=float)
        wp = np.asarray(tracker.waypoints, dtype=float).reshape(-1, 2)
        self.wx, self.wy, self.n_points = wp[:, 0].copy(), wp[:, 1].copy(), len(wp)
        self.dt = dt
        cp = np.zeros(N_CONTROL_PARAMS)
        cp[C_GAIN] = avoidance_gain
        cp[C_TRIGGER] = TRIGGER_KINDS[trigger.kind]
        cp[C_DETECTION] = trigger.detection_radius
        cp[C_RELEASE] = trigger.release_radius
        cp[C_TURN_LIMIT] = limits.turn_rate_limit
        cp[C_SPEED_MIN] = limits.speed_min
        cp[C_SPEED_MAX] = limits.speed_max
        cp[C_CRUISE] = cruise_speed
        self.cp = cp

    def step(
        self, own_pose: Pose, measurement: Measurement, t: float, state: SupervisorState
    ) -> tuple[Command, SupervisorState]:
        """Commands for one control period of ``dt`` seconds at time ``t`` (s)."""
        speed_tr, turn_tr, ia, ic, _deviation = track_path(
            self.path_kind,
            self.path_params,
            self.wx,
            self.wy,
            self.n_points,
            own_pose.x,
            own_pose.y,
            own_pose.heading,
            t,
            state.int_along,
            state.int_cross,
            self.cp,
            self.fp,
            self.dt,
            state.active,
        )
        speed, turn, active, eta = supervisor_step(
            speed_tr, turn_tr, measurement.range, measurement.bearing, state.active, self.cp
        )
        return (
            Command(float(speed), float(turn)),
            SupervisorState(bool(active), float(ia), float(ic), float(eta)),
        )
