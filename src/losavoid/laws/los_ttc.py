"""Method ``los-ttc``: a camera-only law on the predicted miss, with a turn and a speed command.

What it may use: the body-frame bearing ``beta`` and the apparent angular size
``theta`` of the nearest obstacle, the robot's own speed and heading (odometry
or a gyro: the line-of-sight angle is ``lambda = psi + beta``, so its rate has
the robot's own rotation removed) and a prior ``r0`` on the obstacle's radius.
Never the obstacle's range or velocity. A tracker
(:mod:`losavoid.laws.camera_track`, an EKF on ``lambda`` and ``theta``) turns
the readings into the relative position ``p`` the prior implies and the
relative velocity ``w`` (both scaled by ``r0 / r`` when the prior is wrong,
so the time to contact and the miss in obstacle sizes do not depend on it).

From them, for a constant-velocity encounter (docs/theory.md, "The camera-only
law"):

* time to contact from looming: ``tau = theta / theta' = rho / (-rho')``;
* line-of-sight rate ``lambda' = (p x w) / |p|^2``;
* predicted miss ``m = |p x w| / |w|`` at the time of closest approach
  ``t* = -p.w / |w|^2``; in obstacle sizes
  ``m / (2 r0) = |lambda' tau| / (theta sqrt(1 + (lambda' tau)^2))`` for a
  small ``theta``, which needs no range.

The law (each step, every quantity from the tracker):

1. **Trigger** on the predicted miss of the path follower's own command: on
   when, within ``horizon`` seconds, the robot moving at the follower's
   nominal velocity would come closer than ``clearance`` (m, centre to centre,
   in the prior's units) to the obstacle's centre; off again when that
   prediction clears ``release_clearance``: the robot releases on a predicted
   clear miss and never escorts an obstacle.
2. **Side**, latched at the switch-on: the side on which the obstacle already
   passes (the sign of ``p x w``, the LOS rate with the robot's own rotation
   removed) unless the predicted miss is within ``side_band`` of zero (a
   collision course, where the sign is noise); then, for an obstacle moving
   across the robot's course faster than ``crossing_speed``, the side that
   passes behind it (the robot gives way: passing ahead of an obstacle that
   keeps crossing in the same direction can last as long as the robot's
   speed lead allows), else the side whose best command below is nearer the
   nominal one. A switch-on within ``side_memory`` seconds of a release keeps
   the previous side.
3. **Command**: among candidate velocities (``n_headings`` headings around the
   robot times speeds from 0 to the maximum in ``n_speeds`` steps, and the
   nominal velocity) the one nearest the nominal velocity whose predicted
   miss is at least ``clearance`` with the obstacle passing on the latched
   side; if none, the one with
   the largest predicted miss. Slowing down, turning, or both: whichever opens
   the miss with the least change. "Nearest" is ``|u_c - u_nom|^2 +
   linger_weight / |w_c|``: a velocity that matches the obstacle's (a relative
   velocity near 0) would keep the miss for ever by escorting it, so it costs
   more. A candidate's prediction counts the time
   the robot needs to turn to it (the robot keeps its velocity for
   ``|psi_c - psi| / turn_rate_limit + 0.5 / k_a`` seconds first). The
   velocity is followed with the law's heading gain ``k_a``:
   ``w = k_a wrap(psi_c - psi)``, ``v = |u_c| max(cos(psi_c - psi), 0)``.

Senses LOS angle + size. Runs in the baseline harness (a batch of robots
stepped with the engine's own follower, limits, motion, noise and metrics),
and on a robot through :class:`TtcSupervisor`.
"""

from __future__ import annotations

from typing import Annotated, Literal, NamedTuple

import numpy as np
from pydantic import Field

from losavoid.geometry import wrap_angle
from losavoid.laws.camera_track import CameraTracker, TrackerParams
from losavoid.methods import MethodParams, register_method


@register_method("los-ttc", senses="bearing+size", runs_in="harness")
class LosTtcParams(MethodParams):
    """Camera-only law on the predicted miss (EKF on bearing + size, turn and speed command)."""

    method: Literal["los-ttc"] = "los-ttc"
    diameter: Annotated[float, Field(gt=0.0, description="obstacle size prior D, m")] = 0.4
    bearing_sigma: Annotated[
        float, Field(gt=0.0, description="the camera's bearing noise the tracker assumes, rad")
    ] = float(np.radians(2.0))
    clearance: Annotated[
        float, Field(gt=0.0, description="predicted miss to keep, centre to centre, m")
    ] = 1.0
    release_clearance: Annotated[
        float, Field(gt=0.0, description="predicted miss of the nominal command that releases, m")
    ] = 1.1
    horizon: Annotated[float, Field(gt=0.0, description="look-ahead of the prediction, s")] = 8.0
    side_band: Annotated[
        float, Field(ge=0.0, description="|predicted miss| that counts as collision course, m")
    ] = 0.2
    side_rule: Literal["behind", "los-rate"] = "behind"
    side_memory: Annotated[
        float, Field(ge=0.0, description="s after a release within which the side is kept")
    ] = 2.0
    crossing_speed: Annotated[
        float, Field(ge=0.0, description="m/s across the course above which it passes behind")
    ] = 0.1
    accel_noise: Annotated[
        float, Field(gt=0.0, description="the tracker's obstacle acceleration noise, m^2/s^3")
    ] = 0.05
    linger_weight: Annotated[
        float, Field(ge=0.0, description="(m/s)^3: cost of a slow relative velocity (escorting)")
    ] = 0.01
    heading_gain: Annotated[
        float, Field(gt=0.0, description="k_a, 1/s: the heading loop to the chosen velocity")
    ] = 4.0
    min_readings: Annotated[int, Field(ge=1, description="readings before the law may act")] = 3
    n_headings: Annotated[int, Field(ge=4, le=72)] = 24
    n_speeds: Annotated[int, Field(ge=2, le=20)] = 5

    def tracker(self) -> TrackerParams:
        """The tracker's parameters this law implies."""
        return TrackerParams(
            radius_prior=0.5 * self.diameter,
            bearing_sigma=self.bearing_sigma,
            accel_noise=self.accel_noise,
            max_range=self.detection_radius + self.diameter,
        )

    def controller(self, setup):
        return TtcController(
            self, setup.n, setup.dt, setup.speed_max, setup.heading_gain, setup.turn_limit
        )


def predicted_miss(p, w, horizon):
    """Closest distance (m) within ``horizon`` (s) of a relative motion ``p + w t``; and its side.

    ``p`` (..., 2) relative position (m), ``w`` (..., 2) relative velocity
    (m/s). Returns ``(dmin, t_star, side)``: ``t_star`` in ``[0, horizon]``;
    ``side`` the sign of ``p x w`` (+1: the obstacle passes counter-clockwise
    around the robot, the LOS angle increasing).
    """
    ww = np.sum(w * w, axis=-1)
    t = np.clip(-np.sum(p * w, axis=-1) / np.maximum(ww, 1e-12), 0.0, horizon)
    q = p + w * t[..., None]
    cross = p[..., 0] * w[..., 1] - p[..., 1] * w[..., 0]
    return np.hypot(q[..., 0], q[..., 1]), t, np.where(cross >= 0.0, 1.0, -1.0)


def predicted_miss_after_turn(p, w_now, w_new, t_turn, horizon):
    """Closest distance (m) within ``horizon`` when the relative velocity changes at ``t_turn``.

    The robot keeps its current velocity (relative velocity ``w_now``) while it
    turns towards a new one, for ``t_turn`` seconds (>= 0, broadcast), then
    moves with ``w_new``: the closest distance of the two segments. Returns
    ``(dmin, t_star, side)`` of the second segment as :func:`predicted_miss`
    does (``t_star`` counted from the switch), with ``dmin`` the smaller of both.
    """
    t_turn = np.minimum(t_turn, horizon)
    ww = np.sum(w_now * w_now, axis=-1)
    t1 = np.clip(-np.sum(p * w_now, axis=-1) / np.maximum(ww, 1e-12), 0.0, t_turn)
    q1 = p + w_now * t1[..., None]
    d1 = np.hypot(q1[..., 0], q1[..., 1])
    p2 = p + w_now * t_turn[..., None]
    d2, t2, side = predicted_miss(p2, w_new, horizon - t_turn)
    return np.minimum(d1, d2), t2, side


def encounter_cues(p, w, r0):
    """The camera's cues of a relative motion: tau (s), LOS rate (rad/s), miss in sizes.

    ``tau = rho / (-rho')`` (``inf`` when receding), ``lambda' = (p x w) /
    |p|^2``, and the constant-velocity miss over the obstacle's size ``2 r0``.
    """
    rho2 = np.maximum(np.sum(p * p, axis=-1), 1e-12)
    rdot_rho = np.sum(p * w, axis=-1) / rho2  # rho' / rho
    lam_rate = (p[..., 0] * w[..., 1] - p[..., 1] * w[..., 0]) / rho2
    tau = np.where(rdot_rho < 0.0, -1.0 / np.minimum(rdot_rho, -1e-12), np.inf)
    theta = 2.0 * np.arcsin(np.minimum(r0 / np.sqrt(rho2), 1.0))
    lt = lam_rate * np.where(np.isfinite(tau), tau, 0.0)
    miss_sizes = np.abs(lt) / (theta * np.sqrt(1.0 + lt * lt))
    return tau, lam_rate, miss_sizes


class TtcController:
    """``los-ttc`` for a batch of ``n`` robots (the harness's controller interface)."""

    def __init__(self, p: LosTtcParams, n: int, dt: float, speed_max, heading_gain, turn_limit):
        self.p, self.dt = p, float(dt)
        self.w_max = np.broadcast_to(np.asarray(turn_limit, float), (n,))[:, None]
        self.trk = p.tracker()
        self.speed_max = np.broadcast_to(np.asarray(speed_max, float), (n,))
        self.k_h = np.broadcast_to(np.asarray(heading_gain, float), (n,))
        frac = np.linspace(0.0, 1.0, p.n_speeds)
        ang = np.linspace(-np.pi, np.pi, p.n_headings, endpoint=False)
        f, a = np.meshgrid(frac, ang, indexing="ij")
        self.frac, self.ang = f.ravel(), a.ravel()
        self.tracker = CameraTracker(n, dt, self.trk)
        self.active, self.side = np.zeros(n, bool), np.ones(n)
        self.off_time = np.full(n, np.inf)  # s since avoidance was last on
        self.diag: dict = {}

    def step(self, obs):
        """One step from an ``Observation`` with ``bearing`` and ``size`` (nan: nothing seen)."""
        cmd = self.command(
            obs.heading, obs.speed, obs.bearing, obs.size, obs.speed_nominal, obs.turn_nominal
        )
        return cmd

    def command(self, heading, speed, bearing, size, speed_nominal, turn_nominal, dt=None):
        """Speed (m/s), turn rate (rad/s) and whether avoidance is on, (B,) each.

        ``heading`` (rad) and ``speed`` (m/s) are the robot's own (odometry);
        ``bearing`` (rad, body frame) and ``size`` (rad) this step's reading,
        nan where nothing is seen; the follower's nominal commands in m/s, rad/s;
        ``dt`` (s) the time since the previous call (default: the batch's ``dt``).
        """
        p = self.p
        heading = np.asarray(heading, float)
        u_own = np.stack([speed * np.cos(heading), speed * np.sin(heading)], axis=-1)
        trk = self.tracker.step(heading, speed, bearing, size, dt)
        valid = trk.alive & (trk.readings >= p.min_readings)
        rel, vo = trk.rel_pos, trk.velocity
        # the nominal velocity: the direction the follower's heading loop turns towards
        aim = heading + turn_nominal / np.maximum(self.k_h, 1e-9)
        u_nom = np.stack([speed_nominal * np.cos(aim), speed_nominal * np.sin(aim)], axis=-1)
        d_nom, _t_nom, _side_nom = predicted_miss(rel, vo - u_nom, p.horizon)
        d_now, _t_now, side_now = predicted_miss(rel, vo - u_own, p.horizon)
        m_signed = side_now * d_now
        on = valid & (d_nom < p.clearance)
        keep = self.active & valid & (d_nom < p.release_clearance)
        active = on | keep
        # candidates (B, C, 2): the nominal velocity first, then the fan
        head = heading[:, None] + self.ang[None, :]
        spd = self.speed_max[:, None] * self.frac[None, :]
        cand = np.stack([spd * np.cos(head), spd * np.sin(head)], axis=-1)
        cand = np.concatenate([u_nom[:, None, :], cand], axis=1)
        # the robot reaches a candidate's heading only after turning to it (turn-rate limit)
        turn = np.abs(wrap_angle(np.arctan2(cand[..., 1], cand[..., 0]) - heading[:, None]))
        moving = np.hypot(cand[..., 0], cand[..., 1]) > 1e-9
        t_turn = np.where(moving, turn / self.w_max + 0.5 / p.heading_gain, 0.0)
        dmin, _t_c, side_c = predicted_miss_after_turn(
            rel[:, None, :], (vo - u_own)[:, None, :], vo[:, None, :] - cand, t_turn, p.horizon
        )
        diff = cand - u_nom[:, None, :]
        w_c = vo[:, None, :] - cand
        linger = p.linger_weight / np.maximum(np.hypot(w_c[..., 0], w_c[..., 1]), 1e-3)
        cost = np.sum(diff * diff, axis=-1) + linger
        ok = dmin >= p.clearance
        # the side: latched; at the switch-on from the LOS rate, or by cost on a collision course
        starting = active & ~self.active
        big = 1e9

        def best(mask):
            c = np.where(mask, cost, big)
            return np.min(c, axis=1)

        cost_l, cost_r = best(ok & (side_c > 0)), best(ok & (side_c < 0))
        by_cost = np.where(cost_l <= cost_r, 1.0, -1.0)
        by_rate = np.where(m_signed >= 0.0, 1.0, -1.0)
        # on a collision course, pass behind a crossing obstacle: one moving to the robot's
        # right passes ahead of it clockwise (side -1), one moving to its left
        # counter-clockwise; an obstacle with no speed across the robot's course: by cost
        lateral = -vo[:, 0] * np.sin(heading) + vo[:, 1] * np.cos(heading)
        behind = np.where(lateral < 0.0, -1.0, 1.0)
        crossing = np.abs(lateral) > p.crossing_speed
        if p.side_rule == "behind":
            side_pick = np.where(crossing, behind, np.where(np.abs(m_signed) < p.side_band,
                                                            by_cost, by_rate))  # fmt: skip
        else:
            tie = np.where(crossing, behind, by_cost)
            side_pick = np.where(np.abs(m_signed) < p.side_band, tie, by_rate)
        fresh = starting & (self.off_time > p.side_memory)
        side = np.where(fresh, side_pick, self.side)
        ok_side = ok & (side_c == side[:, None])
        score = np.where(ok_side, cost, big + 1e3 * (p.clearance - dmin))
        j = np.argmin(score, axis=1)
        rows = np.arange(len(j))
        u = cand[rows, j]
        e = wrap_angle(np.arctan2(u[:, 1], u[:, 0]) - heading)
        norm = np.hypot(u[:, 0], u[:, 1])
        e = np.where(norm > 1e-9, e, 0.0)
        v_cmd = np.where(active, norm * np.maximum(np.cos(e), 0.0), speed_nominal)
        w_cmd = np.where(active, p.heading_gain * e, turn_nominal)
        self.active, self.side = active, side
        self.off_time = np.where(active, 0.0, self.off_time + (self.dt if dt is None else dt))
        self.diag = {"d_nominal": d_nom, "miss_signed": m_signed, "valid": valid}
        return v_cmd, w_cmd, active


class TtcState(NamedTuple):
    """What a ``SupervisorState`` shows of ``los-ttc``: the latched side (+-1), no eta."""

    side: float
    eta: float = 0.0


class TtcSupervisor:
    """``los-ttc`` on one robot: ``step(own_pose, measurement, t, state) -> (Command, state)``.

    The path follower (``laws.supervisor.track_path``) and the robot's limits as
    in every other supervisor; the law is :class:`TtcController` on a batch of
    one, stepped by the time between calls (``t``), so a control rate other
    than ``1 / dt`` is followed. It reads the measurement's ``bearing`` and ``size`` only (never its
    ``range``); a size below what an obstacle of the prior's size shows at the
    sensing range ``detection_radius`` counts as nothing seen (the camera's
    detection range, as the simulator's). Its own speed is the last commanded
    one (until odometry reports it). Departure from the contract: the tracker's
    state lives in this object (the returned ``SupervisorState`` carries the
    follower's integrators, the latch and the side), so one object steps one
    robot in time order.
    """

    def __init__(self, params: LosTtcParams, path, follower, limits, dt, waypoints=None):
        from losavoid.laws.supervisor import Limits
        from losavoid.laws.tracking import FollowerGains
        from losavoid.paths import PathParams

        self.params = params
        self._path, self._follower = PathParams(*path), FollowerGains(*follower)
        self._limits = Limits(*limits)
        wp = np.zeros((0, 2)) if waypoints is None else np.asarray(waypoints, float).reshape(-1, 2)
        self._wx, self._wy, self._n_points = wp[:, 0].copy(), wp[:, 1].copy(), len(wp)
        self.dt = float(dt)
        self._ctl = TtcController(
            params, 1, dt, self._limits.speed_max, self._follower.heading_p,
            self._limits.turn_rate_limit,
        )  # fmt: skip
        r0 = 0.5 * params.diameter
        self._min_size = 2.0 * np.arcsin(r0 / (params.detection_radius + r0))
        self._speed = 0.0
        self._t_prev: float | None = None

    @classmethod
    def from_scenario(cls, scenario) -> TtcSupervisor:
        from losavoid.laws import scenario_records as rec

        return cls(
            scenario.avoidance, rec.path_params(scenario), rec.follower_gains(scenario),
            rec.limits(scenario), scenario.dt, rec.waypoints(scenario),
        )  # fmt: skip

    def step(self, own_pose, measurement, t, state):
        from losavoid.laws.supervisor import Command, SupervisorState, track_path

        speed_tr, turn_tr, ia, ic, _dev = track_path(
            self._path, self._wx, self._wy, self._n_points, own_pose.x, own_pose.y,
            own_pose.heading, t, state.int_along, state.int_cross, self._follower,
            self._limits, self.dt, state.active,
        )  # fmt: skip
        size = float(measurement.size)
        seen = np.isfinite(size) and size >= self._min_size and np.isfinite(measurement.bearing)
        one = np.ones(1)
        dt = self.dt if self._t_prev is None or not t > self._t_prev else t - self._t_prev
        self._t_prev = t
        v, w, active = self._ctl.command(
            own_pose.heading * one, self._speed * one,
            (measurement.bearing if seen else np.nan) * one, (size if seen else np.nan) * one,
            float(speed_tr) * one, float(turn_tr) * one, min(dt, 1.0),
        )  # fmt: skip
        lim = self._limits
        v = float(np.clip(v[0], lim.speed_min, lim.speed_max))
        w = float(np.clip(w[0], -lim.turn_rate_limit, lim.turn_rate_limit))
        self._speed = v
        new = SupervisorState(
            bool(active[0]), float(ia), float(ic), TtcState(float(self._ctl.side[0]))
        )
        return Command(v, w), new


__all__ = [
    "LosTtcParams",
    "TtcController",
    "TtcState",
    "TtcSupervisor",
    "encounter_cues",
    "predicted_miss",
    "predicted_miss_after_turn",
]
