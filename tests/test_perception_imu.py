"""Gyro model and the heading/bias/LOS filter: the MPU-6050 trial, rest updates, late frames."""

from __future__ import annotations

import math

import numpy as np
import pytest

from losavoid.perception.imu import MPU6050, GyroModel, LosFilter
from losavoid.perception.imu_trial import gyro_trial


def test_gyro_model_noise_density_and_offset():
    dt = 0.01
    g = GyroModel(noise_density=0.001, offset=0.02, scale_error=0.01)
    w = g.measure(np.full(20000, 0.5), dt, seed=3)
    assert np.mean(w) == pytest.approx(0.5 * 1.01 + 0.02, abs=1e-4)
    assert np.std(w) == pytest.approx(0.001 / math.sqrt(dt), rel=0.03)


def test_bias_random_walk_grows_with_the_square_root_of_time():
    g = GyroModel(noise_density=0.0, bias_random_walk=0.01)
    ends = [g.measure(np.zeros(1001), 0.01, seed=s)[-1] for s in range(300)]
    assert np.std(ends) == pytest.approx(0.01 * math.sqrt(10.0), rel=0.15)


def test_mpu6050_trial_keeps_the_heading_where_raw_integration_drifts():
    r = gyro_trial(MPU6050, dt=0.01, seed=0)
    assert abs(r["raw_end_error"]) > math.radians(30)  # the 0.8 deg/s offset, 70 s
    assert abs(r["end_heading_error"]) < math.radians(0.5)
    assert abs(r["bias_error"]) < math.radians(0.01)
    assert r["los_rate_rms"] < math.radians(2.0)
    assert r["los_rate_samples"] > 1000


def test_rest_updates_estimate_the_bias():
    f = LosFilter(MPU6050)
    w = MPU6050.measure(np.zeros(500), 0.01, seed=1)
    for x in w:
        f.gyro_sample(x, 0.01, still=True)
    assert f.bias == pytest.approx(MPU6050.offset, abs=math.radians(0.01))
    # without rest updates the bias stays unknown
    g = LosFilter(MPU6050)
    for x in w:
        g.gyro_sample(x, 0.01)
    assert g.bias == 0.0


def _turning_static_obstacle(latency: float, at_capture: bool) -> float:
    """LOS-angle error (rad) turning at 0.8 rad/s before an obstacle that does not move."""
    gyro = GyroModel(noise_density=0.0)
    f = LosFilter(gyro, bias0=1e-6)
    dt, rate, lam = 0.005, 0.8, 0.3
    late = round(latency / dt)
    psi = [0.0]
    for k in range(400):
        f.gyro_sample(rate, dt)
        psi.append(psi[-1] + rate * dt)
        if k % 7 == 0 and k >= late:
            kc = k + 1 - late
            f.bearing(lam - psi[kc], t_capture=kc * dt if at_capture else None)
    return f.los - lam


def test_a_late_frame_applied_at_its_capture_time_costs_nothing():
    assert abs(_turning_static_obstacle(0.1, at_capture=True)) < 1e-3
    # applied when it arrives, the LOS is off by the turn made during the latency (0.08 rad)
    assert _turning_static_obstacle(0.1, at_capture=False) == pytest.approx(0.08, abs=0.01)


def test_a_frame_older_than_the_history_is_refused():
    f = LosFilter(history=0.2)
    for _ in range(100):
        f.gyro_sample(0.0, 0.01)
    assert f.bearing(0.1, t_capture=0.95)
    assert not f.bearing(0.1, t_capture=0.5)


def test_non_finite_inputs_are_refused():
    f = LosFilter()
    with pytest.raises(ValueError, match="gyro sample"):
        f.gyro_sample(float("nan"), 0.01)
    with pytest.raises(ValueError, match="bearing"):
        f.bearing(float("inf"))
