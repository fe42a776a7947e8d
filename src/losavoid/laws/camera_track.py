"""A camera's obstacle tracker: an extended Kalman filter on bearing and apparent size.

What a camera gives is the line-of-sight angle ``lambda`` (the body-frame
bearing plus the robot's own heading, from odometry or a gyro) and the
obstacle's apparent angular size ``theta = 2 asin(r / rho)`` (rad), never the
range ``rho``. With a prior on the obstacle's radius ``r0`` the size is a
range, ``rho = r0 / sin(theta / 2)``; an obstacle ``c`` times larger than the
prior is seen ``c`` times farther than it is, and its whole relative motion
scaled by ``1/c`` (the time to contact, the miss in obstacle sizes and the
line-of-sight rate are the same either way: only absolute distances carry the
prior's error).

State (world frame, per robot): the obstacle centre relative to the robot
``p = (px, py)`` (m) and the obstacle's velocity ``v = (vx, vy)`` (m/s).
Prediction over ``dt`` with the robot's own velocity ``u`` (odometry):
``p += (v - u) dt``, ``v`` constant, white acceleration noise of spectral
density ``accel_noise`` ((m/s^2)^2 s). Measurement
``z = (lambda, log rho_theta)``: the size is read as the log-range the prior
gives, ``rho_theta = r0 / sin(theta / 2)``, which is nearly linear in the
state where ``theta`` is not; ``h(p) = (atan2(py, px), log |p|)``. Noise
standard deviations: ``sigma`` and ``sqrt(2) sigma / (2 tan(theta / 2))``
(each of the two edges of the apparent size carries the bearing noise
``sigma``; ``theta`` the size the prediction expects). The innovation of
``lambda`` is wrapped to ``(-pi, pi]``. A size at or below zero (noise) is no
size reading: that step updates the bearing only.

Every function works on a batch of ``B`` robots at once (arrays ``(B, ...)``):
the simulator's harness steps a whole batch, a robot steps a batch of one. A
track starts at the first reading (position from the reading, no farther than
the camera's detection range ``max_range``, velocity 0 with a standard deviation
of ``init_speed_sigma``; the size's noise is taken at most that far) and is dropped after
``lost_after`` seconds without one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from losavoid.geometry import wrap_angle


@dataclass(frozen=True)
class TrackerParams:
    """The tracker's assumptions (SI units)."""

    radius_prior: float = 0.2  # m: the obstacle radius the camera assumes
    bearing_sigma: float = np.radians(2.0)  # rad: the camera's bearing noise (std)
    accel_noise: float = 0.05  # (m/s^2)^2 s: white acceleration of the obstacle
    init_speed_sigma: float = 1.0  # m/s: the obstacle's speed before it is measured
    lost_after: float = 1.0  # s without a reading before the track is dropped
    max_range: float = 5.0  # m: the farthest the camera detects an obstacle (centre)


@dataclass
class Track:
    """Tracks of a batch of ``B`` robots: state ``x`` (B, 4), covariance ``P`` (B, 4, 4).

    ``alive`` (B,) whether a track exists; ``age`` (B,) seconds since the last
    reading (s); ``readings`` (B,) readings folded in since the track started.
    """

    x: np.ndarray
    P: np.ndarray
    alive: np.ndarray
    age: np.ndarray
    readings: np.ndarray

    @classmethod
    def empty(cls, n: int) -> Track:
        """No track for any of ``n`` robots."""
        return cls(
            np.zeros((n, 4)), np.tile(np.eye(4), (n, 1, 1)), np.zeros(n, bool), np.zeros(n),
            np.zeros(n, np.int64),
        )  # fmt: skip

    @property
    def rel_pos(self) -> np.ndarray:
        """Estimated obstacle centre relative to the robot (B, 2), m, world frame."""
        return self.x[:, :2]

    @property
    def velocity(self) -> np.ndarray:
        """Estimated obstacle velocity (B, 2), m/s, world frame."""
        return self.x[:, 2:]


def range_from_apparent_size(theta, radius):
    """Distance (m) to the centre of a disc of ``radius`` (m) that looks ``theta`` (rad) wide."""
    half = np.clip(0.5 * np.asarray(theta, float), 1e-9, 0.5 * np.pi)
    return radius / np.sin(half)


def _h(x):
    """Predicted ``(lambda, log rho)`` and their Jacobian (B, 2, 4) at states ``x``."""
    px, py = x[:, 0], x[:, 1]
    rho2 = np.maximum(px * px + py * py, 1e-6)
    H = np.zeros((len(x), 2, 4))
    H[:, 0, 0], H[:, 0, 1] = -py / rho2, px / rho2
    H[:, 1, 0], H[:, 1, 1] = px / rho2, py / rho2
    return np.stack([np.arctan2(py, px), 0.5 * np.log(rho2)], axis=1), H


def log_range_sigma(theta, sigma):
    """Standard deviation of ``log rho`` read from an apparent size ``theta`` (rad).

    ``rho = r0 / sin(theta / 2)`` so ``d log rho / d theta = -1 / (2 tan(theta / 2))``;
    ``theta`` carries ``sqrt(2) sigma`` (two edges).
    """
    half = np.clip(0.5 * np.asarray(theta, float), 1e-6, 0.5 * np.pi - 1e-6)
    return np.sqrt(2.0) * sigma / (2.0 * np.tan(half))


def track_step(
    track: Track,
    own_velocity: np.ndarray,
    los_angle: np.ndarray,
    size: np.ndarray,
    seen: np.ndarray,
    dt: float,
    params: TrackerParams,
) -> Track:
    """Predict every track over ``dt`` (s), then fold in this step's readings.

    ``own_velocity`` (B, 2) m/s world frame over the step just ended;
    ``los_angle`` (B,) rad (heading + body bearing), ``size`` (B,) rad,
    ``seen`` (B,) bool whether this step has a reading. Returns the new tracks.
    """
    p = params
    x, P = track.x.copy(), track.P.copy()
    alive = track.alive.copy()
    # predict
    x[:, 0:2] += (x[:, 2:4] - own_velocity) * dt
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    q = p.accel_noise
    Q = np.zeros((4, 4))
    Q[0, 0] = Q[1, 1] = q * dt**3 / 3.0
    Q[0, 2] = Q[2, 0] = Q[1, 3] = Q[3, 1] = q * dt**2 / 2.0
    Q[2, 2] = Q[3, 3] = q * dt
    P = F @ P @ F.T + Q
    age = np.where(alive, track.age + dt, 0.0)
    readings = track.readings.copy()
    # start new tracks
    new = seen & ~alive & (size > 1e-6)
    if np.any(new):
        rho = range_from_apparent_size(size[new], p.radius_prior)
        rho = np.clip(rho, 1.05 * p.radius_prior, p.max_range)
        lam = los_angle[new]
        c, s = np.cos(lam), np.sin(lam)
        x[new] = np.stack([rho * c, rho * s, np.zeros_like(rho), np.zeros_like(rho)], axis=1)
        # radial sd from the size's noise (d rho / d theta), tangential from the bearing's
        sd_r = rho * np.minimum(log_range_sigma(size[new], p.bearing_sigma), 1.0)
        sd_t = rho * p.bearing_sigma
        P0 = np.zeros((int(new.sum()), 4, 4))
        P0[:, 0, 0] = (sd_r * c) ** 2 + (sd_t * s) ** 2
        P0[:, 1, 1] = (sd_r * s) ** 2 + (sd_t * c) ** 2
        P0[:, 0, 1] = P0[:, 1, 0] = (sd_r**2 - sd_t**2) * c * s
        P0[:, 2, 2] = P0[:, 3, 3] = p.init_speed_sigma**2
        P[new] = P0
        alive = alive | new
        age[new] = 0.0
        readings[new] = 1
    # update the tracks that were already alive and have a reading. The size is read as
    # log-range (nearly linear in the state, where the size itself is far from it), with the
    # noise the predicted size implies; a size at or below 0 (noise) is no size reading.
    upd = seen & track.alive
    if np.any(upd):
        xu, Pu = x[upd], P[upd]
        zhat, H = _h(xu)
        th = size[upd]
        has_size = th > 1e-6
        log_rho = np.log(range_from_apparent_size(np.where(has_size, th, 1.0), p.radius_prior))
        innov = np.stack([los_angle[upd] - zhat[:, 0], log_rho - zhat[:, 1]], axis=1)
        innov[:, 0] = wrap_angle(innov[:, 0])
        innov[:, 1] = np.where(has_size, innov[:, 1], 0.0)
        rho_hat = np.clip(np.exp(zhat[:, 1]), 1.05 * p.radius_prior, p.max_range)
        th_hat = 2.0 * np.arcsin(p.radius_prior / rho_hat)
        var_size = np.where(has_size, log_range_sigma(th_hat, p.bearing_sigma) ** 2, 1e12)
        R = np.zeros((len(xu), 2, 2))
        R[:, 0, 0], R[:, 1, 1] = p.bearing_sigma**2, var_size
        HT = np.transpose(H, (0, 2, 1))
        S = H @ Pu @ HT + R
        K = Pu @ HT @ np.linalg.inv(S)
        xu = xu + (K @ innov[:, :, None])[:, :, 0]
        IKH = np.eye(4) - K @ H
        Pu = IKH @ Pu @ np.transpose(IKH, (0, 2, 1)) + K @ R @ np.transpose(K, (0, 2, 1))
        x[upd], P[upd] = xu, Pu
        age[upd] = 0.0
        readings[upd] += 1
    lost = alive & ~seen & (age > p.lost_after)
    alive = alive & ~lost
    return Track(x, P, alive, age, readings)


class CameraTracker:
    """A batch of ``n`` tracks fed step by step with a camera's readings and odometry.

    :meth:`step` takes the robot's own heading (rad) and speed (m/s), this
    step's body-frame ``bearing`` (rad) and apparent ``size`` (rad), nan where
    nothing is seen, and returns the updated :class:`Track`. The robot's own
    velocity over the step just ended is the one read at the previous step.
    """

    def __init__(self, n: int, dt: float, params: TrackerParams):
        self.params, self.dt = params, float(dt)
        self.track = Track.empty(n)
        self._last_velocity = np.zeros((n, 2))

    def step(self, heading, speed, bearing, size, dt: float | None = None) -> Track:
        """One step of ``dt`` seconds (default: the tracker's ``dt``)."""
        heading = np.asarray(heading, float)
        bearing, size = np.asarray(bearing, float), np.asarray(size, float)
        seen = np.isfinite(bearing) & np.isfinite(size)
        lam = heading + np.where(seen, bearing, 0.0)
        self.track = track_step(
            self.track, self._last_velocity, lam, np.where(seen, size, 0.0), seen,
            self.dt if dt is None else dt, self.params,
        )  # fmt: skip
        self._last_velocity = np.stack([speed * np.cos(heading), speed * np.sin(heading)], -1)
        return self.track


__all__ = ["CameraTracker", "Track", "TrackerParams", "range_from_apparent_size", "track_step"]
