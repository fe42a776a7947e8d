"""The gyro filter's standard trial: still, then turning back and forth past an obstacle.

The robot stands ``rest`` s, then turns in place for ``turning`` s along
``psi(t) = 1.0 sin(2 pi t / 10) + 0.44 sin(2 pi t / 7.5)`` (rad; at most 81 deg either way
and 1.0 rad/s; a whole number of both periods in 60 s, so it ends facing where it
started). An obstacle 2.5 m away crosses at 0.05 m/s. The camera sees it at ``fps`` with
``latency`` s, while its bearing is within ``+-half_fov``, with Gaussian bearing noise.
:func:`gyro_trial` runs :class:`~losavoid.perception.imu.LosFilter` on it and returns the
errors.
"""

from __future__ import annotations

import math

import numpy as np

from losavoid.perception.imu import MPU6050, GyroModel, LosFilter


def turning_profile(t: np.ndarray, rest: float) -> tuple[np.ndarray, np.ndarray]:
    """True heading (rad) and turn rate (rad/s) at times ``t`` (s)."""
    s = np.maximum(t - rest, 0.0)
    a, b = 2 * np.pi / 10.0, 2 * np.pi / 7.5
    psi = np.where(t < rest, 0.0, np.sin(a * s) + 0.44 * np.sin(b * s))
    rate = np.where(t < rest, 0.0, a * np.cos(a * s) + 0.44 * b * np.cos(b * s))
    return psi, rate


def gyro_trial(
    gyro: GyroModel = MPU6050,
    dt: float = 0.005,
    rest: float = 10.0,
    turning: float = 60.0,
    fps: float = 30.0,
    latency: float = 0.06,
    half_fov: float = math.radians(60.0),
    bearing_noise: float = math.radians(0.1),
    seed: int = 0,
    los_accel: float = 0.2,
) -> dict:
    """Run the trial; errors in rad and rad/s (``raw_end_error``: the gyro integrated raw)."""
    t = np.arange(0.0, rest + turning + 0.5 * dt, dt)
    psi, rate = turning_profile(t, rest)
    psi = np.concatenate(([0.0], np.cumsum(rate[:-1] * dt)))  # the heading a held rate gives
    ox, oy = 2.0 + 0.0 * t, -1.5 + 0.05 * t
    lam = np.arctan2(oy, ox)
    lam_rate = 2.0 * 0.05 / (ox * ox + oy * oy)
    w = gyro.measure(rate, dt, seed=seed)
    rng = np.random.default_rng(seed + 1)
    f = LosFilter(gyro, bearing_noise=bearing_noise, los_accel=los_accel)
    every, late = max(round(1.0 / (fps * dt)), 1), round(latency / dt)
    heading_err, rate_err = np.zeros(len(t) - 1), []
    last = -math.inf
    for k in range(len(t) - 1):
        f.gyro_sample(w[k], dt, still=t[k] < rest)
        if k % every == 0 and k >= late:
            kc = k - late
            beta = math.remainder(lam[kc] - psi[kc], 2 * math.pi)
            if abs(beta) < half_fov:
                f.bearing(beta + bearing_noise * rng.standard_normal(), t_capture=t[kc])
                last = t[k]
        heading_err[k] = f.heading - psi[k + 1]
        if t[k] > rest and t[k + 1] - last < 0.1:
            rate_err.append(f.los_rate - lam_rate[k + 1])
    raw = np.concatenate(([0.0], np.cumsum(w[:-1] * dt)))
    rate_err = np.asarray(rate_err)
    return {
        "end_heading_error": float(heading_err[-1]),
        "max_heading_error": float(np.max(np.abs(heading_err))),
        "raw_end_error": float(raw[-1] - psi[-1]),
        "bias_error": f.bias - gyro.offset,
        "los_rate_rms": float(np.sqrt(np.mean(rate_err**2))),
        "los_rate_samples": len(rate_err),
    }


__all__ = ["gyro_trial", "turning_profile"]
