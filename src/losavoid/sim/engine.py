"""The simulation engine: one batched, fixed-step loop for any number of scenarios.

A batch is a struct of arrays (``Batch``) built from validated scenarios; a
single run is a batch of one. ``simulate_batch`` runs a numba-compiled kernel:
a parallel loop over trials (``prange``) whose body is the whole closed loop for
one trial over every step, calling the very functions in ``losavoid.laws``,
``losavoid.paths``, ``losavoid.geometry``, ``losavoid.sim.{models,sensors,
metrics,noise}`` (they are ``register_jitable``: plain numpy functions that
numba compiles where the kernel references them). There is no second copy of
any law.

Step k at time ``t_k = k dt``: the sensor reads the true geometry (bearing
with noise, then a delay ring buffer), the supervisor turns the delayed
reading and the path errors into a command, metrics fold in the true
separation, and the robot and obstacles advance by one exact step under a
zero-order hold (see ``losavoid.sim.models``). Trial i's noise is a pure
function of its key, so results do not depend on batch size, order or
threads.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

import losavoid.sim.jitcache  # noqa: F401  (numba cache stamped with all of losavoid's sources)
from losavoid import scenario_records
from losavoid.geometry import wrap_angle
from losavoid.laws.records import record_array, record_dtype
from losavoid.laws.supervisor import Limits
from losavoid.laws.tracking import FollowerGains
from losavoid.methods import MethodUnit, get_method
from losavoid.paths import PathParams
from losavoid.scenario import Scenario
from losavoid.sim.metrics import Accumulators, MetricParams, finish_metrics, steps_to_seconds
from losavoid.sim.models import OBSTACLE_KINDS, Actuator, waypoints_to_schedule
from losavoid.sim.noise import trial_keys
from losavoid.sim.params import (
    N_TRAJ,
    RECORDS,
    SIZE_SALT,
    SQRT2,
    TRAJ_COLUMNS,
    Obstacles,
    Polylines,
    RobotStart,
    RunParams,
    TrialRecords,
)
from losavoid.sim.sensors import SensorParams

if TYPE_CHECKING:  # pandas is imported where a trajectory is made: a sweep never needs it
    import pandas as pd


def engine_methods() -> tuple[str, ...]:
    """The registered methods this engine runs (those with a compiled unit)."""
    return scenario_records.engine_methods()


# Noise counters: uniform() draws 2 k and 2 k + 1 are step k's speed and turn-rate errors;
# normal() draw k M + j is step k's bearing noise for obstacle j (M = the trial's obstacle
# count, so a trial's draws do not depend on the other trials' padding).


@dataclass
class Batch:
    """B scenarios as arrays (struct of arrays). Shapes in brackets; SI units.

    The parameters are one (B,) structured array per record (``RECORDS``, and
    ``method``, the record of the method unit every trial runs:
    ``batch.method["gain"]`` is every line-of-sight trial's gain k); obstacles
    and polylines are padded arrays. Every array may be edited in place before
    ``simulate_batch`` (a sweep sets its parameters column by column that way).
    """

    robot: np.ndarray  # [B] RobotStart
    method: np.ndarray  # [B] the unit's record (e.g. laws.los_family.LosRecord)
    limits: np.ndarray  # [B] Limits
    follower: np.ndarray  # [B] FollowerGains
    path: np.ndarray  # [B] PathParams
    actuator: np.ndarray  # [B] Actuator
    sensor: np.ndarray  # [B] SensorParams
    run: np.ndarray  # [B] RunParams
    metric: np.ndarray  # [B] MetricParams
    wx: np.ndarray  # [B, S] path polyline x (m), padded
    wy: np.ndarray  # [B, S]
    n_wp: np.ndarray  # [B] int64
    n_obs: np.ndarray  # [B] int64
    obs0: np.ndarray  # [B, M, 2] obstacle start (m)
    obs_radius: np.ndarray  # [B, M] (m)
    obs_kind: np.ndarray  # [B, M] int64 models.OBST_* code
    obs_vel: np.ndarray  # [B, M, 2] constant velocity (m/s)
    obs_speed: np.ndarray  # [B, M] pursuit/intercept speed (m/s)
    sched_t: np.ndarray  # [B, M, K] schedule segment start times (s)
    sched_v: np.ndarray  # [B, M, K, 2] schedule velocities (m/s)
    n_sched: np.ndarray  # [B, M] int64
    names: list[str] = field(default_factory=list)
    unit: str = "los"  # the method unit every trial runs (methods.MethodUnit.name; "": harness)

    @property
    def size(self) -> int:
        """Number of trials B."""
        return len(self.run)

    @property
    def dt(self) -> np.ndarray:
        """Every trial's step (s), a view of ``run["dt"]``."""
        return self.run["dt"]

    @property
    def steps(self) -> np.ndarray:
        """Every trial's number of steps, a view of ``run["steps"]``."""
        return self.run["steps"]

    def obstacles(self) -> Obstacles:
        """The obstacle arrays as the kernel and ``sim.world`` take them (views)."""
        return Obstacles(
            self.n_obs,
            self.obs0,
            self.obs_radius,
            self.obs_kind,
            self.obs_vel,
            self.obs_speed,
            self.sched_t,
            self.sched_v,
            self.n_sched,
        )

    def records(self) -> TrialRecords:
        """The kernel's per-trial records (views, not copies)."""
        return TrialRecords(*(getattr(self, f) for f in TrialRecords._fields))

    @classmethod
    def from_scenarios(cls, scenarios: Sequence[Scenario]) -> Batch:
        """Unpack validated scenarios into arrays (padding obstacles, schedules, polylines).

        Column by column: one array per field from a list of every trial's
        values, not one numpy element assignment per value (a sweep builds a
        batch of drawn scenarios for every chunk).
        """
        if not scenarios:
            raise ValueError("scenarios: need at least one")
        b = len(scenarios)
        m = max(len(s.obstacles) for s in scenarios)
        polys = [
            np.asarray(s.path.points, float) if s.path.kind == "waypoints" else np.zeros((0, 2))
            for s in scenarios
        ]
        n_s = max(1, max(len(p) for p in polys))

        def column(values, dtype=float) -> np.ndarray:
            return np.array(values, dtype=dtype).reshape(b)

        wx, wy = np.zeros((b, n_s)), np.zeros((b, n_s))
        for i, poly in enumerate(polys):
            wx[i, : len(poly)], wy[i, : len(poly)] = poly[:, 0], poly[:, 1]
        return cls(
            **_record_arrays(scenarios),
            unit=getattr(_batch_unit(scenarios), "name", ""),
            wx=wx,
            wy=wy,
            n_wp=column([len(p) for p in polys], np.int64),
            n_obs=column([len(s.obstacles) for s in scenarios], np.int64),
            **_obstacle_arrays(scenarios, m),
            names=[s.name for s in scenarios],
        )

    @classmethod
    def tile(cls, scenario: Scenario, n: int) -> Batch:
        """n copies of one scenario, built by broadcasting (cheap for n = 1e6)."""
        one = cls.from_scenarios([scenario])
        kw = {}
        for f in fields(cls):
            v = getattr(one, f.name)
            if f.name == "names":
                kw[f.name] = [v[0]] * n
            elif isinstance(v, str):
                kw[f.name] = v
            else:
                kw[f.name] = np.broadcast_to(v, (n, *v.shape[1:])).copy()
        return cls(**kw)

    def subset(self, index: np.ndarray) -> Batch:
        """The trials at ``index`` as a new batch."""
        kw = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "names":
                kw[f.name] = [self.names[i] for i in np.atleast_1d(index)]
            else:
                kw[f.name] = v if isinstance(v, str) else v[index]
        return Batch(**kw)


class HarnessRecord(NamedTuple):
    """``Batch.method`` of a batch of harness methods (baselines): the sensing range only."""

    detection_radius: float  # m


def _batch_unit(scenarios: Sequence[Scenario]) -> MethodUnit | None:
    """The one method unit of a batch's trials; None for harness methods (ValueError if mixed)."""
    units = {}
    for s in scenarios:
        unit = get_method(s.avoidance.method).unit
        units[unit.name if unit is not None else ""] = unit
    if len(units) != 1:
        raise ValueError(f"a batch runs one method unit, got {sorted(units)}")
    return next(iter(units.values()))


def _supervisor_records(s: Scenario, unit: MethodUnit | None) -> tuple:
    """The supervisor's records of a scenario (``laws.scenario_records``): method, limits,
    follower, path."""
    r = scenario_records
    method = r.method_record(s) if unit is not None else (s.avoidance.detection_radius,)
    return (method, r.limits(s), r.follower_gains(s), r.path_params(s))


def _record_arrays(scenarios: Sequence[Scenario]) -> dict[str, np.ndarray]:
    """The ``Batch`` record fields, one structured array per record.

    Trials built from one base (a sweep's) share their path, follower and robot
    objects; the supervisor's records of each distinct combination are made
    once. The avoidance settings are compared by value, the whole frozen model
    (every field of every method, so a parameter cannot be left out of the key:
    a sweep's axis makes a new object per trial); the path, follower and robot
    by identity (the list of scenarios keeps them alive, so an id is not reused).
    """
    unit = _batch_unit(scenarios)
    packed: dict[tuple, tuple] = {}
    sup = []
    for s in scenarios:
        key = (id(s.path), id(s.follower), id(s.robot), s.avoidance)
        if key not in packed:
            packed[key] = _supervisor_records(s, unit)
        sup.append(packed[key])
    method, lim, fol, path = zip(*sup, strict=True)
    robots = [s.robot for s in scenarios]
    errors = [r.tracking_error for r in robots]
    return {
        "robot": record_array(
            RobotStart, [(r.start.x, r.start.y, r.start.heading) for r in robots]
        ),
        "method": record_array(unit.record if unit is not None else HarnessRecord, method),
        "limits": record_array(Limits, lim),
        "follower": record_array(FollowerGains, fol),
        "path": record_array(PathParams, path),
        "actuator": record_array(
            Actuator,
            [
                (
                    e.speed,
                    e.turn_rate,
                    e.kind == "bias",
                    r.accel_limit or 0.0,
                    r.turn_accel_limit or 0.0,
                )
                for e, r in zip(errors, robots, strict=True)
            ],
        ),
        "sensor": record_array(
            SensorParams,
            [
                (s.sensor.bearing_noise, int(round(s.sensor.delay / s.dt)), s.sensor.field_of_view)
                for s in scenarios
            ],
        ),
        "run": record_array(RunParams, [(s.dt, s.steps) for s in scenarios]),
        "metric": record_array(
            MetricParams, [(s.safety_distance, s.rejoin_tolerance) for s in scenarios]
        ),
    }


def _obstacle_arrays(scenarios: Sequence[Scenario], m: int) -> dict[str, np.ndarray]:
    """The ``Batch`` obstacle fields, padded to ``m`` obstacles and the longest schedule."""
    b = len(scenarios)
    sched = [[_obstacle_schedule(o) for o in s.obstacles] for s in scenarios]
    k = max(len(t) for row in sched for t, _ in row)
    f = {
        "obs0": np.zeros((b, m, 2)),
        "obs_vel": np.zeros((b, m, 2)),
        "obs_radius": np.zeros((b, m)),
        "obs_speed": np.zeros((b, m)),
        "obs_kind": np.zeros((b, m), np.int64),
        "n_sched": np.ones((b, m), np.int64),
        "sched_t": np.zeros((b, m, k)),
        "sched_v": np.zeros((b, m, k, 2)),
    }
    at = [(i, j) for i, s in enumerate(scenarios) for j in range(len(s.obstacles))]
    if not at:
        return f
    ii, jj = np.array(at).T
    obs = [scenarios[i].obstacles[j] for i, j in at]
    f["obs0"][ii, jj] = [(o.start.x, o.start.y) for o in obs]
    f["obs_vel"][ii, jj] = [(o.velocity.x, o.velocity.y) for o in obs]
    f["obs_radius"][ii, jj] = [o.radius for o in obs]
    f["obs_speed"][ii, jj] = [o.speed or 0.0 for o in obs]
    f["obs_kind"][ii, jj] = [OBSTACLE_KINDS[o.kind] for o in obs]
    for i, j in at:
        times, vels = sched[i][j]
        f["n_sched"][i, j] = len(times)
        f["sched_t"][i, j, : len(times)] = times
        f["sched_v"][i, j, : len(vels)] = vels
    return f


def _obstacle_schedule(o) -> tuple[list[float], list[tuple[float, float]]]:
    if o.kind == "schedule":
        return list(o.schedule_times), [tuple(v) for v in o.schedule_velocities]
    if o.kind == "waypoints":
        return waypoints_to_schedule((o.start.x, o.start.y), o.waypoints, o.speed)
    return [0.0], [(0.0, 0.0)]


@dataclass
class SimResult:
    """What a batch run returns: per-trial metrics, and trajectories of recorded trials.

    ``metrics[name]`` is a (B,) array (see ``losavoid.sim.metrics``);
    ``trajectory(i)`` is a DataFrame with one row per step (``TRAJ_COLUMNS``
    plus ``obstacle{j}_x, obstacle{j}_y`` for obstacle j = 0, 1, ...); ``d``
    (m, to the nearest surface), ``lambda`` and ``eta`` (rad) are the true values
    for the nearest obstacle.
    """

    batch: Batch
    metrics: dict[str, np.ndarray]
    recorded: np.ndarray  # trial indices with trajectories
    traj: np.ndarray  # [R, steps_max + 1, columns]

    def trajectory(self, i: int = 0) -> pd.DataFrame:
        """Trajectory of trial i (it must have been recorded)."""
        where = np.flatnonzero(self.recorded == i)
        if not len(where):
            raise KeyError(f"trial {i} was not recorded (recorded: {self.recorded.tolist()})")
        n = int(self.batch.steps[i]) + 1
        data = self.traj[where[0], :n]
        cols = {c: data[:, j] for j, c in enumerate(TRAJ_COLUMNS)}
        for j in range(int(self.batch.n_obs[i])):
            tag = f"obstacle{j}"
            cols[f"{tag}_x"] = data[:, N_TRAJ + 2 * j]
            cols[f"{tag}_y"] = data[:, N_TRAJ + 2 * j + 1]
        import pandas as pd

        df = pd.DataFrame(cols)
        df["active"] = df["active"] > 0.5
        df["nearest"] = df["nearest"].astype(np.int64)
        df["heading"] = wrap_angle(df["heading"].to_numpy())
        df["t"] = steps_to_seconds(np.arange(n), self.batch.dt[i])  # k dt, as metrics do
        return df

    def summary(self, i: int = 0) -> dict:
        """Trial i's metrics as plain Python numbers (nan becomes None)."""
        out = {}
        for k, v in self.metrics.items():
            x = v[i].item()
            out[k] = None if isinstance(x, float) and np.isnan(x) else x
        return out


def simulate_batch(
    batch: Batch, keys: np.ndarray | None = None, record: bool | Sequence[int] = False
) -> SimResult:
    """Run every trial of ``batch``; ``keys`` are uint64 noise keys (see ``sim.noise``).

    ``record``: True for all trials, False for none, or a list of trial indices.
    """
    if not batch.unit:
        raise ValueError(
            "these trials' method runs in the baselines' harness, not the compiled engine "
            "(losavoid.experiments.baselines.harness.simulate_harness)"
        )
    b = batch.size
    keys = trial_keys(keys if keys is not None else 0, b)
    if record is True:
        rec = np.arange(b)
    elif record is False:
        rec = np.zeros(0, np.int64)
    else:
        rec = np.asarray(record, np.int64)
    # a plain C-contiguous array whatever B: numba types a stride-0 view of B > 1 as layout
    # 'A' but of B = 1 as 'C', so a one-trial warm-up would not serve a sweep's kernel
    rec_index = np.full(b, -1, np.int64)
    rec_index[rec] = np.arange(len(rec))
    m = batch.obs0.shape[1]
    n_rows = int(batch.steps[rec].max()) + 1 if len(rec) else 1
    # no recording: traj is None, and the kernel is compiled without the recording code
    traj = np.zeros((len(rec), n_rows, N_TRAJ + 2 * m)) if len(rec) else None
    acc = np.empty(b, record_dtype(Accumulators))
    polylines = Polylines(batch.wx, batch.wy, batch.n_wp)
    obstacles = batch.obstacles()
    from losavoid.sim.kernels import kernel_for

    kernel_for(get_method_unit(batch.unit))(
        batch.records(), polylines, obstacles, keys, acc, rec_index, traj
    )
    metric = batch.metric
    metrics = finish_metrics(acc, metric["safety_distance"], batch.dt, metric["rejoin_tolerance"])
    if traj is None:
        traj = np.zeros((0, n_rows, N_TRAJ + 2 * m))
    return SimResult(batch=batch, metrics=metrics, recorded=rec, traj=traj)


def simulate(
    scenarios: Scenario | Sequence[Scenario], seeds=0, record: bool | Sequence[int] = True
) -> SimResult:
    """Simulate one scenario or a list of them (one batch).

    ``seeds``: an int or ``SeedSequence`` (trial i gets child i; a single
    scenario gets the seed itself), a sequence of one seed per scenario, or raw
    uint64 keys (see ``losavoid.sim.noise.trial_keys``).
    """
    if isinstance(scenarios, Scenario):
        scenarios = [scenarios]
    batch = Batch.from_scenarios(list(scenarios))
    return simulate_batch(batch, trial_keys(seeds, batch.size), record=record)


def get_method_unit(name: str) -> MethodUnit:
    """The registered method unit called ``name`` (``Batch.unit``)."""
    from losavoid.methods import unit_named

    return unit_named(name)


__all__ = [
    "N_TRAJ",
    "RECORDS",
    "SIZE_SALT",
    "SQRT2",
    "TRAJ_COLUMNS",
    "Batch",
    "FollowerGains",
    "Limits",
    "MetricParams",
    "Obstacles",
    "PathParams",
    "Polylines",
    "RobotStart",
    "RunParams",
    "SensorParams",
    "SimResult",
    "TrialRecords",
    "engine_methods",
    "simulate",
    "simulate_batch",
]
