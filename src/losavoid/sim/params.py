"""The engine's per-trial records and array bundles (shared by ``sim.engine`` and its kernels).

Record types (``typing.NamedTuple``, see ``losavoid.laws.records``), the constants of
the trajectory layout and the size noise, and two compiled helpers both closed loops
(the engine's kernel and the baselines' ``harness_kernel``) inline: a trial's records
(:func:`load_trial`) and its trajectory row (:func:`trajectory_row`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba.extending import register_jitable

from losavoid.geometry import eta_from_los, los_angle
from losavoid.laws.records import load
from losavoid.laws.supervisor import Limits
from losavoid.laws.tracking import FollowerGains
from losavoid.paths import PathParams
from losavoid.sim.metrics import MetricParams
from losavoid.sim.models import Actuator
from losavoid.sim.sensors import SensorParams


class RobotStart(NamedTuple):
    """A trial's start pose (read by the kernel): x, y (m), heading (rad)."""

    x: float
    y: float
    heading: float


class RunParams(NamedTuple):
    """A trial's time grid (read by the kernel): step ``dt`` (s) and number of steps."""

    dt: float
    steps: int


class TrialRecords(NamedTuple):
    """The kernel's per-trial parameters: one (B,) structured array per record."""

    robot: np.ndarray  # RobotStart
    method: np.ndarray  # the method unit's record (methods.MethodUnit.record)
    limits: np.ndarray  # laws.supervisor.Limits
    follower: np.ndarray  # laws.tracking.FollowerGains
    path: np.ndarray  # paths.PathParams
    actuator: np.ndarray  # sim.models.Actuator
    sensor: np.ndarray  # sim.sensors.SensorParams
    run: np.ndarray  # RunParams
    metric: np.ndarray  # sim.metrics.MetricParams


class Polylines(NamedTuple):
    """Path polylines, padded: x, y [B, S] (m) and the number of points [B]."""

    wx: np.ndarray
    wy: np.ndarray
    n_points: np.ndarray


class Obstacles(NamedTuple):
    """Obstacles, padded to M per trial (and K schedule segments), struct of arrays."""

    n_obs: np.ndarray  # [B] int64
    start: np.ndarray  # [B, M, 2] (m)
    radius: np.ndarray  # [B, M] (m)
    kind: np.ndarray  # [B, M] int64 models.OBST_* code
    velocity: np.ndarray  # [B, M, 2] constant velocity (m/s)
    speed: np.ndarray  # [B, M] pursuit/intercept speed (m/s)
    sched_t: np.ndarray  # [B, M, K] schedule segment start times (s)
    sched_v: np.ndarray  # [B, M, K, 2] schedule velocities (m/s)
    n_sched: np.ndarray  # [B, M] int64


RECORDS = {
    "robot": RobotStart,
    "limits": Limits,
    "follower": FollowerGains,
    "path": PathParams,
    "actuator": Actuator,
    "sensor": SensorParams,
    "run": RunParams,
    "metric": MetricParams,
}  # and "method": the unit's record (per batch)

SIZE_SALT = np.uint64(0x5A17E5A17E5A17E5)  # los-size's noise: a key space of its own
SQRT2 = np.sqrt(2.0)
# recorded trajectory columns (then obstacle j's x, y for every j)
TRAJ_COLUMNS = (
    "t",
    "x",
    "y",
    "heading",
    "speed",
    "turn_rate",
    "d",
    "lambda",
    "eta",
    "active",
    "path_deviation",
    "nearest",
)
N_TRAJ = len(TRAJ_COLUMNS)
# Noise counters: uniform() draws 2 k and 2 k + 1 are step k's speed and turn-rate errors;
# normal() draw k M + j is step k's bearing noise for obstacle j (M = the trial's obstacle
# count, so a trial's draws do not depend on the other trials' padding).


@register_jitable(inline="always")
def load_trial(trials, i):
    """Trial ``i``'s records of a :class:`TrialRecords` but the method's: ``(run, sensor,
    actuator, start, limits, follower, path, metric)`` (``RunParams``, ``SensorParams``,
    ``Actuator``, ``RobotStart``, ``Limits``, ``FollowerGains``, ``PathParams``,
    ``MetricParams``)."""
    return (
        load(RunParams, trials.run, i),
        load(SensorParams, trials.sensor, i),
        load(Actuator, trials.actuator, i),
        load(RobotStart, trials.robot, i),
        load(Limits, trials.limits, i),
        load(FollowerGains, trials.follower, i),
        load(PathParams, trials.path, i),
        load(MetricParams, trials.metric, i),
    )


@register_jitable(inline="always")
def trajectory_row(row, t, x, y, heading, speed, turn, separation, active, deviation, near, ox,
                   oy):  # fmt: skip
    """Write one step into ``row`` (``N_TRAJ + 2 M``,), in :data:`TRAJ_COLUMNS` order.

    ``t`` (s), the pose ``x, y`` (m), ``heading`` (rad), the limited command ``speed``
    (m/s) and ``turn`` (rad/s), the true ``separation`` to the nearest surface (m),
    whether avoidance is ``active``, the path ``deviation`` (m), the ``near``-est
    obstacle's index (its line of sight and eta are computed here) and every obstacle's
    position ``ox, oy`` (M,) (m).
    """
    los = los_angle(x, y, ox[near], oy[near])
    row[0], row[1], row[2], row[3] = t, x, y, heading
    row[4], row[5] = speed, turn
    row[6], row[7], row[8] = separation, los, eta_from_los(heading, los)
    row[9], row[10], row[11] = active, deviation, near
    for j in range(ox.shape[0]):
        row[N_TRAJ + 2 * j] = ox[j]
        row[N_TRAJ + 2 * j + 1] = oy[j]
