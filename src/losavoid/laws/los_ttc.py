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

0. **Every likely obstacle velocity.** A young track knows the obstacle's
   velocity poorly (it starts at rest with 1 m/s of spread and the looming
   takes about a second to show an approach): each prediction below is made
   for the tracker's velocity estimate and for it moved ``velocity_margin``
   standard deviations both ways along each principal axis of its
   covariance (five velocities), and the smallest miss counts.
1. **Trigger** on the predicted miss of the path follower's own command: on
   when, within ``horizon`` seconds, the robot moving at the follower's
   nominal velocity would come closer than ``clearance`` (m, centre to centre,
   in the prior's units) to the obstacle's centre for any likely velocity; off again when that
   prediction clears ``release_clearance``: the robot releases on a predicted
   clear miss and never escorts an obstacle.
2. **Side**, latched at the switch-on: the side on which the obstacle already
   passes (the sign of ``p x w``, the LOS rate with the robot's own rotation
   removed) when every likely velocity gives the same sign, else the side the
   obstacle is seen on (``sign(sin 2 beta)``: one seen on the left passes
   counter-clockwise if it is ahead, clockwise if it comes from behind);
   unless the predicted miss is within ``side_band`` of
   zero (a collision course, where the sign is noise); then, for an obstacle
   moving across the robot's course faster than ``crossing_speed`` by
   ``velocity_margin`` standard deviations, the side that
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
   the largest predicted miss on the latched side (a side kept, not flipped
   by a noisy track). Slowing down, turning, or both: whichever opens
   the miss with the least change. "Nearest" is ``|u_c - u_nom|^2 +
   linger_weight / |w_c|``: a velocity that matches the obstacle's (a relative
   velocity near 0) would keep the miss for ever by escorting it, so it costs
   more, and so does a change from the last step's choice
   (``switch_weight |u_c - u_last|^2``). A candidate's prediction counts the time
   the robot needs to turn to it (the robot keeps its velocity for
   ``|psi_c - psi| / turn_rate_limit + 0.5 / k_a`` seconds first). The
   velocity is followed with the law's heading gain ``k_a``:
   ``w = k_a wrap(psi_c - psi)``, ``v = |u_c| max(cos(psi_c - psi), 0)``.

Senses LOS angle + size. A compiled method unit (``laws.ttc_unit.TTC_UNIT``):
the engine's kernel and a robot's ``Supervisor`` call the same functions.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from losavoid.laws.camera_track import TrackerParams
from losavoid.laws.ttc_unit import SIDE_BEHIND, SIDE_LOS_RATE, TTC_UNIT, TtcRecord
from losavoid.methods import MethodParams, register_method


@register_method("los-ttc", senses="bearing+size", runs_in="engine", unit=TTC_UNIT)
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
    velocity_margin: Annotated[
        float,
        Field(ge=0.0, le=5.0, description="obstacle-velocity standard deviations to clear"),
    ] = 1.0
    switch_weight: Annotated[
        float, Field(ge=0.0, description="cost of changing the chosen velocity (per the nominal's)")
    ] = 1.0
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

    def to_record(self, scenario=None):
        """The compiled unit's record (``laws.ttc_unit``), with the scenario's robot limits."""
        t = self.tracker()
        speed_max, turn_limit, k_h = 0.7, 2.0, 2.0
        if scenario is not None:
            speed_max = scenario.robot.speed_limits[1]
            turn_limit = scenario.robot.turn_rate_limit
            k_h = scenario.follower.heading_p
        return TtcRecord(
            self.detection_radius, t.radius_prior, t.bearing_sigma, t.accel_noise,
            t.init_speed_sigma, t.lost_after, t.max_range, self.clearance,
            self.release_clearance, self.horizon, self.side_band, self.crossing_speed,
            self.side_memory, SIDE_BEHIND if self.side_rule == "behind" else SIDE_LOS_RATE,
            self.linger_weight, self.heading_gain, self.min_readings, self.n_headings,
            self.n_speeds, speed_max, turn_limit, k_h, self.velocity_margin,
            self.switch_weight,
        )  # fmt: skip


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


__all__ = ["LosTtcParams", "encounter_cues", "predicted_miss"]
