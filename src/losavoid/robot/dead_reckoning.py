"""The robot's own pose without motion capture: wheel odometry and the gyro.

:class:`DeadReckoning` integrates TELEM's encoder counts (``ticks_left``,
``ticks_right``: forward positive after the firmware's sign correction, i32 that may wrap)
for the distance and the gyro for the heading (the wheels' difference when there is no
gyro). It starts at the scenario's start pose, so the path follower's reference and the
pose share one frame: the pose is relative to where the robot was put down, and wrong by
as much as it was put down wrong. Each step moves along the chord at the mean heading
(exact for a constant turn rate).

Drift: the distance has the encoders' scale error (the wheel radius as measured: 1 % of the
distance driven for 1 % of radius) and the heading the gyro's (its bias left after the
rest updates times the time, plus its scale error times the angle turned); docs/camera.md
gives the drift measured with ``bench/bench_perception.py`` (:func:`drift_trial`).

It is a pose source: ``latest(name)`` returns a
:class:`~losavoid.robot.mocap.BodyPose` of the robot (``None`` before the first TELEM),
with the receive time of the TELEM frame it integrated last.
"""

from __future__ import annotations

import math

import numpy as np

from losavoid.robot.mocap import BodyPose


def wheel_geometry() -> tuple[float, float]:
    """``(metres per encoder count, wheel base m)`` from the firmware's configuration."""
    from losavoid_fw.config import ROBOT

    return 2.0 * math.pi * ROBOT["wheel_radius"] / ROBOT["ticks_per_rev"], ROBOT["wheel_base"]


def _tick_delta(new: int, old: int) -> int:
    """``new - old`` of two i32 counters, across a wrap."""
    d = (int(new) - int(old)) & 0xFFFFFFFF
    return d - (1 << 32) if d >= 1 << 31 else d


class DeadReckoning:
    """Pose from encoder counts and gyro rate, from a start pose (m, m, rad)."""

    def __init__(
        self,
        start: tuple[float, float, float],
        m_per_tick: float,
        wheel_base: float,
        body: str = "robot",
    ):
        self.x, self.y, self.heading = (float(v) for v in start)
        self.m_per_tick = float(m_per_tick)
        self.wheel_base = float(wheel_base)
        self.body = body
        self._ticks: tuple[int, int] | None = None
        self._t: float | None = None
        self.receive_time: float | None = None
        self.distance = 0.0  # m driven (for the drift figures)

    def update(self, ticks_left: int, ticks_right: int, t: float, gyro_rate: float | None):
        """Fold in a TELEM's counts at time ``t`` (s); ``gyro_rate`` (rad/s) or None."""
        if self._ticks is None:
            self._ticks, self._t, self.receive_time = (ticks_left, ticks_right), t, t
            return
        dl = _tick_delta(ticks_left, self._ticks[0]) * self.m_per_tick
        dr = _tick_delta(ticks_right, self._ticks[1]) * self.m_per_tick
        dt = max(t - self._t, 0.0)
        ds = 0.5 * (dl + dr)
        dpsi = gyro_rate * dt if gyro_rate is not None else (dr - dl) / self.wheel_base
        mid = self.heading + 0.5 * dpsi
        half = 0.5 * dpsi
        chord = ds * (math.sin(half) / half if abs(half) > 1e-9 else 1.0)
        self.x += chord * math.cos(mid)
        self.y += chord * math.sin(mid)
        self.heading += dpsi
        self.distance += abs(ds)
        self._ticks, self._t, self.receive_time = (ticks_left, ticks_right), t, t

    def latest(self, name: str) -> BodyPose | None:
        """The robot's pose (the pose-source interface); None for any other body or before TELEM."""
        if name != self.body or self.receive_time is None:
            return None
        wrapped = math.remainder(self.heading, 2.0 * math.pi)
        return BodyPose(name, self.x, self.y, 0.0, wrapped, True, self.receive_time,
                        self.receive_time)  # fmt: skip

    def close(self) -> None:
        """Nothing to release (the pose-source interface)."""


def drift_trial(
    scenario: str = "thesis-2",
    use_gyro: bool = True,
    radius_error: float = 0.01,
    mismatch: float = 0.005,
    rest: float = 5.0,
    telem_period: float = 0.02,
    seed: int = 0,
) -> dict:
    """Dead reckoning's drift on a simulated run of ``scenario`` (the engine's trajectory).

    The wheels' true travel between TELEM frames comes from the recorded poses; the
    encoders count it with the firmware's resolution on wheels ``radius_error`` larger
    than configured, the right one ``mismatch`` larger than the left; the gyro is an
    MPU-6050 whose bias the filter learnt in ``rest`` s
    standing still. Returns the distance driven (m) and the end errors (m, rad).
    """
    from losavoid.perception.imu import MPU6050, LosFilter
    from losavoid.runs import run_scenario
    from losavoid.scenario import load_scenario

    sc = load_scenario(scenario)
    traj = run_scenario(sc).trajectory
    m_per_tick, base = wheel_geometry()
    dt = sc.dt
    every = max(round(telem_period / dt), 1)
    x, y = traj["x"].to_numpy(), traj["y"].to_numpy()
    psi = np.unwrap(traj["heading"].to_numpy())
    ds = np.hypot(np.diff(x), np.diff(y))
    dpsi = np.diff(psi)
    wheel_l = np.concatenate(([0.0], np.cumsum(ds - 0.5 * base * dpsi)))
    wheel_r = np.concatenate(([0.0], np.cumsum(ds + 0.5 * base * dpsi)))
    # each count is longer than configured; the right wheel's a little more than the left's
    count_l = m_per_tick * (1.0 + radius_error - 0.5 * mismatch)
    count_r = m_per_tick * (1.0 + radius_error + 0.5 * mismatch)
    f = LosFilter(MPU6050)
    still = MPU6050.measure(np.zeros(round(rest / dt)), dt, seed=seed)
    for w in still:
        f.gyro_sample(w, dt, still=True)
    gyro = MPU6050.measure(np.diff(psi) / dt, dt, seed=seed + 1)
    dr = DeadReckoning((x[0], y[0], psi[0]), m_per_tick, base)
    for k in range(0, len(x), every):
        rate = None
        if use_gyro and k > 0:
            rate = float(np.mean(gyro[k - every : k])) - f.bias
        dr.update(int(np.floor(wheel_l[k] / count_l)), int(np.floor(wheel_r[k] / count_r)),
                  k * dt, rate)  # fmt: skip
    p = dr.latest("robot")
    k = (len(x) - 1) // every * every
    return {
        "distance": dr.distance,
        "position_error": math.hypot(p.x - x[k], p.y - y[k]),
        "heading_error": math.remainder(dr.heading - psi[k], 2 * math.pi),
        "bias_error": f.bias - MPU6050.offset,
    }


__all__ = ["DeadReckoning", "drift_trial", "wheel_geometry"]
