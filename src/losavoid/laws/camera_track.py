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

:func:`track_one` is the step of one robot, compiled (numba ``register_jitable``):
the engine's kernel and a robot's ``Supervisor`` call it inside ``los-ttc``
(``laws.ttc_unit``); :class:`CameraTracker` steps a batch of them (the
camera-fed baselines' harness). A track starts at the first reading (position
from the reading, no farther than the camera's detection range ``max_range``,
velocity 0 with a standard deviation of ``init_speed_sigma``; the size's noise
is taken at most that far) and is dropped after
``lost_after`` seconds without one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numba.extending import register_jitable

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


def range_from_apparent_size(theta, radius):
    """Distance (m) to the centre of a disc of ``radius`` (m) that looks ``theta`` (rad) wide."""
    half = np.clip(0.5 * np.asarray(theta, float), 1e-9, 0.5 * np.pi)
    return radius / np.sin(half)


@register_jitable
def _log_range_sigma(theta, sigma):
    half = min(max(0.5 * theta, 1e-6), 0.5 * np.pi - 1e-6)
    return np.sqrt(2.0) * sigma / (2.0 * np.tan(half))


@register_jitable
def _range_from_size(theta, r0):
    half = min(max(0.5 * theta, 1e-9), 0.5 * np.pi)
    return r0 / np.sin(half)


@register_jitable
def track_one(r0, sigma, accel_noise, init_speed_sigma, lost_after, max_range, x, P, alive,
              age, readings, ux, uy, seen, lam, size, dt):  # fmt: skip
    """One EKF step of one robot: predict over ``dt`` (s) with its own velocity ``(ux, uy)``
    over the step just ended, then start a track or fold in the reading ``(lam, size)``.

    ``x`` (4,) ``(px, py, vx, vy)`` and ``P`` (4, 4) are the track's state and
    covariance; returns ``(x, P, alive, age, readings)`` (new arrays).
    """
    x = x.copy()
    x[0] += (x[2] - ux) * dt
    x[1] += (x[3] - uy) * dt
    q = accel_noise
    F = np.eye(4)
    F[0, 2] = dt
    F[1, 3] = dt
    Q = np.zeros((4, 4))
    Q[0, 0] = Q[1, 1] = q * dt**3 / 3.0
    Q[0, 2] = Q[2, 0] = Q[1, 3] = Q[3, 1] = q * dt**2 / 2.0
    Q[2, 2] = Q[3, 3] = q * dt
    P = F @ P @ F.T + Q
    was_alive = alive
    age = age + dt if alive else 0.0
    if seen and not was_alive and size > 1e-6:  # start a track
        rho = min(max(_range_from_size(size, r0), 1.05 * r0), max_range)
        c, sn = np.cos(lam), np.sin(lam)
        x[0], x[1], x[2], x[3] = rho * c, rho * sn, 0.0, 0.0
        sd_r = rho * min(_log_range_sigma(size, sigma), 1.0)
        sd_t = rho * sigma
        P = np.zeros((4, 4))
        P[0, 0] = (sd_r * c) ** 2 + (sd_t * sn) ** 2
        P[1, 1] = (sd_r * sn) ** 2 + (sd_t * c) ** 2
        P[0, 1] = P[1, 0] = (sd_r**2 - sd_t**2) * c * sn
        P[2, 2] = P[3, 3] = init_speed_sigma**2
        alive, age, readings = True, 0.0, 1
    elif seen and was_alive:  # the bearing and the size read as a log-range
        rho2 = max(x[0] * x[0] + x[1] * x[1], 1e-6)
        H = np.zeros((2, 4))
        H[0, 0], H[0, 1] = -x[1] / rho2, x[0] / rho2
        H[1, 0], H[1, 1] = x[0] / rho2, x[1] / rho2
        zl, zr = np.arctan2(x[1], x[0]), 0.5 * np.log(rho2)
        has_size = size > 1e-6
        innov = np.zeros(2)
        innov[0] = wrap_angle(lam - zl)
        if has_size:
            innov[1] = np.log(_range_from_size(size, r0)) - zr
        rho_hat = min(max(np.exp(zr), 1.05 * r0), max_range)
        th_hat = 2.0 * np.arcsin(r0 / rho_hat)
        R = np.zeros((2, 2))
        R[0, 0] = sigma**2
        R[1, 1] = _log_range_sigma(th_hat, sigma) ** 2 if has_size else 1e12
        S = H @ P @ H.T + R
        K = P @ H.T @ np.linalg.inv(S)
        x = x + K @ innov
        IKH = np.eye(4) - K @ H
        P = IKH @ P @ IKH.T + K @ R @ K.T
        age, readings = 0.0, readings + 1
    if alive and not seen and age > lost_after:
        alive = False
    return x, P, alive, age, readings


@numba.njit(cache=True)
def _track_batch(p, X, PP, alive, age, readings, U, seen, lam, size, dt):
    for i in range(X.shape[0]):
        x, P, a, g, n = track_one(
            p[0], p[1], p[2], p[3], p[4], p[5], X[i], PP[i], alive[i], age[i], readings[i],
            U[i, 0], U[i, 1], seen[i], lam[i], size[i], dt,
        )  # fmt: skip
        X[i], PP[i], alive[i], age[i], readings[i] = x, P, a, g, n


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


class CameraTracker:
    """A batch of ``n`` tracks fed step by step with a camera's readings and odometry.

    :meth:`step` takes the robot's own heading (rad) and speed (m/s), this
    step's body-frame ``bearing`` (rad) and apparent ``size`` (rad), nan where
    nothing is seen, and returns the updated :class:`Track` (:func:`track_one`
    for every robot). The robot's own velocity over the step just ended is the
    one read at the previous step.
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
        p = self.params
        pv = np.array([p.radius_prior, p.bearing_sigma, p.accel_noise, p.init_speed_sigma,
                       p.lost_after, p.max_range])  # fmt: skip
        t = self.track
        _track_batch(
            pv, t.x, t.P, t.alive, t.age, t.readings, self._last_velocity, seen, lam,
            np.where(seen, size, 0.0), self.dt if dt is None else float(dt),
        )  # fmt: skip
        self._last_velocity = np.stack([speed * np.cos(heading), speed * np.sin(heading)], -1)
        return t


__all__ = ["CameraTracker", "Track", "TrackerParams", "range_from_apparent_size", "track_one"]
