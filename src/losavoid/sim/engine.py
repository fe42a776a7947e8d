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

import numba
import numpy as np

import losavoid.jitcache  # noqa: F401  (numba cache stamped with all of losavoid's sources)
from losavoid.geometry import eta_from_los, los_angle, wrap_angle
from losavoid.laws import scenario_records
from losavoid.laws.avoidance import SIDE_LOS_RATE, LosLaw
from losavoid.laws.los_side import los_rate_filter
from losavoid.laws.los_size import apparent_size, range_from_size
from losavoid.laws.supervisor import Limits, supervisor_step, track_path
from losavoid.laws.tracking import FollowerGains
from losavoid.laws.triggers import TRIGGER_SIZE, Trigger
from losavoid.paths import PATH_NONE, PathParams
from losavoid.records import load, record_array, record_dtype, store
from losavoid.scenario import Scenario
from losavoid.sim.metrics import (
    Accumulators,
    MetricParams,
    finish_metrics,
    fold_pending,
    fold_separation,
    init_metrics,
    steps_to_seconds,
    update_metrics,
)
from losavoid.sim.models import (
    OBST_CONSTANT,
    OBST_INTERCEPT,
    OBST_PURSUIT,
    OBST_SCHEDULE,
    OBSTACLE_KINDS,
    Actuator,
    actual_commands,
    intercept_velocity,
    pursuit_velocity,
    schedule_velocity,
    unicycle_step,
    waypoints_to_schedule,
)
from losavoid.sim.noise import normal, normal_pair, trial_keys, uniform
from losavoid.sim.sensors import SensorParams, measured_bearing, range_to_surface

if TYPE_CHECKING:  # pandas is imported where a trajectory is made: a sweep never needs it
    import pandas as pd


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
    law: np.ndarray  # laws.avoidance.LosLaw
    trigger: np.ndarray  # laws.triggers.Trigger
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
    f: cls
    for f, cls in zip(
        TrialRecords._fields,
        (
            RobotStart,
            LosLaw,
            Trigger,
            Limits,
            FollowerGains,
            PathParams,
            Actuator,
            SensorParams,
            RunParams,
            MetricParams,
        ),
        strict=True,
    )
}

# the avoidance methods this kernel runs (see losavoid.methods)
ENGINE_METHODS = scenario_records.ENGINE_METHODS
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


@dataclass
class Batch:
    """B scenarios as arrays (struct of arrays). Shapes in brackets; SI units.

    The parameters are one (B,) structured array per record (``RECORDS``:
    ``batch.law["gain"]`` is every trial's gain k); obstacles and polylines
    are padded arrays. Every array may be edited in place before
    ``simulate_batch`` (a sweep sets its parameters column by column that way).
    """

    robot: np.ndarray  # [B] RobotStart
    law: np.ndarray  # [B] LosLaw
    trigger: np.ndarray  # [B] Trigger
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
            kw[f.name] = (
                [v[0]] * n if f.name == "names" else np.broadcast_to(v, (n, *v.shape[1:])).copy()
            )
        return cls(**kw)

    def subset(self, index: np.ndarray) -> Batch:
        """The trials at ``index`` as a new batch."""
        kw = {
            f.name: (
                getattr(self, f.name)[index]
                if f.name != "names"
                else [self.names[i] for i in np.atleast_1d(index)]
            )
            for f in fields(self)
        }
        return Batch(**kw)


def _supervisor_records(s: Scenario) -> tuple:
    """The supervisor's records of a scenario (``laws.scenario_records``), in ``RECORDS`` order."""
    r = scenario_records
    return (r.los_law(s), r.trigger(s), r.limits(s), r.follower_gains(s), r.path_params(s))


def _record_arrays(scenarios: Sequence[Scenario]) -> dict[str, np.ndarray]:
    """The ``Batch`` record fields, one structured array per record.

    Trials built from one base (a sweep's) share their path, follower and robot
    objects; the supervisor's records of each distinct combination are made
    once. The avoidance settings are compared by value, the whole frozen model
    (every field of every method, so a parameter cannot be left out of the key:
    a sweep's axis makes a new object per trial); the path, follower and robot
    by identity (the list of scenarios keeps them alive, so an id is not reused).
    """
    packed: dict[tuple, tuple] = {}
    sup = []
    for s in scenarios:
        key = (id(s.path), id(s.follower), id(s.robot), s.avoidance)
        if key not in packed:
            packed[key] = _supervisor_records(s)
        sup.append(packed[key])
    law, trig, lim, fol, path = zip(*sup, strict=True)
    robots = [s.robot for s in scenarios]
    errors = [r.tracking_error for r in robots]
    return {
        "robot": record_array(
            RobotStart, [(r.start.x, r.start.y, r.start.heading) for r in robots]
        ),
        "law": record_array(LosLaw, law),
        "trigger": record_array(Trigger, trig),
        "limits": record_array(Limits, lim),
        "follower": record_array(FollowerGains, fol),
        "path": record_array(PathParams, path),
        "actuator": record_array(
            Actuator, [(e.speed, e.turn_rate, e.kind == "bias") for e in errors]
        ),
        "sensor": record_array(
            SensorParams,
            [(s.sensor.bearing_noise, int(round(s.sensor.delay / s.dt))) for s in scenarios],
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


@numba.njit(
    parallel=True,
    cache=True,
    error_model="numpy",
    fastmath=False,
    nogil=True,  # a sweep sets up and writes other chunks meanwhile
)
def _kernel(trials, polylines, obstacles, keys, acc_out, rec_index, traj):
    """Run every trial; ``trials`` a TrialRecords, ``acc_out`` (B,) Accumulators rows."""
    n_trials = trials.run.shape[0]
    obs0, obs_speed = obstacles.start, obstacles.speed
    sched_t, sched_v, n_sched = obstacles.sched_t, obstacles.sched_v, obstacles.n_sched
    m_max = obs0.shape[1]
    for i in numba.prange(n_trials):
        # this trial's records, loaded once into registers (read by field name below)
        run = load(RunParams, trials.run, i)
        sensor = load(SensorParams, trials.sensor, i)
        act = load(Actuator, trials.actuator, i)
        start = load(RobotStart, trials.robot, i)
        law = load(LosLaw, trials.law, i)
        trigger = load(Trigger, trials.trigger, i)
        limits = load(Limits, trials.limits, i)
        gains = load(FollowerGains, trials.follower, i)
        path = load(PathParams, trials.path, i)
        tol = load(MetricParams, trials.metric, i).rejoin_tolerance
        dt, steps = run.dt, run.steps
        key = keys[i]
        sigma = sensor.bearing_noise
        n_o = obstacles.n_obs[i]
        ring = sensor.delay_steps + 1
        # delay line of readings: range to surface, and the geometry to take a bearing from
        rb_range = np.full((m_max, ring), np.inf)
        rb_dx = np.zeros((m_max, ring))
        rb_dy = np.zeros((m_max, ring))
        rb_heading = np.zeros(ring)
        rb_step = np.zeros(ring, np.int64)
        ox = obs0[i, :, 0].copy()
        oy = obs0[i, :, 1].copy()
        # this trial's constants in locals, read once (not reloaded from the batch every step)
        o_radius = obstacles.radius[i].copy()
        o_kind = obstacles.kind[i].copy()
        o_vx = obstacles.velocity[i, :, 0].copy()
        o_vy = obstacles.velocity[i, :, 1].copy()
        biased, dv, dw = act.bias, act.speed_error, act.turn_error
        x, y, heading = start.x, start.y, start.heading
        cos_h, sin_h = np.cos(heading), np.sin(heading)
        pk = path.kind
        # polyline views made once, not every step
        wxi, wyi, nwp = polylines.wx[i], polylines.wy[i], polylines.n_points[i]
        # beyond reach the trigger cannot fire (and los-side's LOS filter reads nothing)
        trig_reach = max(trigger.detection_radius, trigger.release_radius)
        reach = trig_reach + law.lookout
        by_size = trigger.kind == TRIGGER_SIZE
        side, lam_f, lam_rate, tracking = 1.0, 0.0, 0.0, False
        active = False
        int_along = 0.0
        int_cross = 0.0
        acc = init_metrics()
        rec = rec_index[i] if traj is not None else -1
        pair_cached = -1
        z0 = 0.0
        z1 = 0.0
        write = 0  # ring slot written at this step; the oldest slot is the next one
        # Lazy range: with one obstacle, no delay line, no size trigger and nothing recorded,
        # the range feeds only comparisons (with R, R_release and the reach) and the running
        # minimum. A cheap enclosure [lo, hi] of it (sqrt, within a few ulp of np.hypot, a
        # libm call) decides the comparisons unless a threshold lies inside it; then its
        # centre stands in for the range. Of such steps, the one that may be a new minimum
        # is held pending, evaluated exactly when a later step cannot be told apart from it
        # (or at the end) and folded in at its own time: the same bits as evaluating every
        # step (fold_separation, update_metrics).
        lazy = traj is None and n_o == 1 and ring == 1 and not by_size
        det, rel = trigger.detection_radius, trigger.release_radius
        r0 = o_radius[0] if n_o > 0 else 0.0
        pend = (False, 0.0, 0.0, 0.0, 0.0, 0.0)  # (has, lo, hi, dx, dy, t): fold_pending
        # Coasting: on a lazy trial that holds course with constant actuator errors and a
        # constant-velocity obstacle, a step beyond every radius with avoidance off changes
        # nothing but the poses and the running minimum: the supervisor's inputs are "nothing
        # seen", its outputs and the other metrics are those of the step before. After such a
        # step, the coast loop runs the following ones with only that work, while the range is
        # surely beyond, then hands the step back to the full body.
        coast_ok = (
            lazy
            and pk == PATH_NONE
            and dw == 0.0
            and (biased or dv == 0.0)
            and (n_o == 1 and o_kind[0] == OBST_CONSTANT)
            and not tol < 0.0
        )
        far = max(det, rel, reach)
        coast = False
        v_act, w_act = 0.0, 0.0
        k = 0
        while True:
            if coast:  # steps k, k + 1, ... (never the last) while surely beyond `far`
                while k < steps:
                    dx, dy = ox[0] - x, oy[0] - y
                    q = np.sqrt(dx * dx + dy * dy)  # the lazy range's enclosure, as below
                    e = q - r0
                    slack = 1e-12 * (q + abs(r0)) + 1e-150
                    lo = e - slack
                    if not lo > far:
                        break
                    acc, pend = fold_pending(acc, pend, lo, e + slack, dx, dy, k * dt, r0)
                    ox[0] += o_vx[0] * dt
                    oy[0] += o_vy[0] * dt
                    x, y, heading, cos_h, sin_h = unicycle_step(
                        x, y, heading, cos_h, sin_h, v_act, w_act, dt
                    )
                    k += 1
                coast = False
            t = k * dt
            # sensor: true ranges now; with a delay, into the delay line
            sep_min = np.inf
            near = 0
            near_dx = 0.0
            near_dy = 0.0
            decided = False
            e, dx, dy = 0.0, 0.0, 0.0
            if lazy:
                dx, dy = ox[0] - x, oy[0] - y
                q = np.sqrt(dx * dx + dy * dy)  # within a few ulp of hypot (or inf / nan)
                e = q - r0
                slack = 1e-12 * (q + abs(r0)) + 1e-150
                lo, hi = e - slack, e + slack  # the exact range is inside [lo, hi]
                decided = (
                    (lo > det or hi < det) and (lo > rel or hi < rel) and (lo > reach or hi < reach)
                )
                if decided:
                    acc, pend = fold_pending(acc, pend, lo, hi, dx, dy, t, r0)
                elif pend[0]:  # this step is evaluated exactly: the pending one first
                    acc = fold_separation(acc, pend[5], range_to_surface(pend[3], pend[4], r0))
                    pend = (False, lo, hi, dx, dy, t)
            for j in range(0 if decided else n_o):
                dx, dy = ox[j] - x, oy[j] - y
                rng = range_to_surface(dx, dy, o_radius[j])
                if rng < sep_min:
                    sep_min, near, near_dx, near_dy = rng, j, dx, dy
                if ring > 1:
                    rb_range[j, write] = rng
                    rb_dx[j, write] = dx
                    rb_dy[j, write] = dy
            if decided:  # the enclosure's centre: every comparison of the range as the exact one
                meas_range, seen, read_step = e, 0, k
                read_dx, read_dy, read_heading = dx, dy, heading
            elif ring == 1:  # no delay: the nearest obstacle, now
                meas_range, seen, read_step = sep_min, near, k
                read_dx, read_dy, read_heading = near_dx, near_dy, heading
            else:
                rb_heading[write] = heading
                rb_step[write] = k
                read = write + 1 if write + 1 < ring else 0  # the oldest reading
                write = read
                meas_range, seen, read_step = np.inf, 0, 0
                if k >= ring - 1:
                    for j in range(n_o):
                        if rb_range[j, read] < meas_range:
                            meas_range = rb_range[j, read]
                            seen = j
                read_step = rb_step[read]
                read_dx, read_dy = rb_dx[seen, read], rb_dy[seen, read]
                read_heading = rb_heading[read]
            if by_size and meas_range < np.inf:  # los-size: apparent size, not range
                size = apparent_size(meas_range, o_radius[seen])
                if sigma > 0.0:  # each of the two edges carries the bearing noise
                    size += (
                        SQRT2 * sigma * normal(key ^ SIZE_SALT, np.uint64(read_step * n_o + seen))
                    )
                meas_range = range_from_size(size, trigger.diameter)
            meas_bearing = 0.0
            if meas_range > reach:
                tracking = False
            else:  # only then can the law use the bearing
                nz = 0.0
                if sigma > 0.0:  # normal(key, c) of the reading's step, Box-Muller pairs reused
                    c = read_step * n_o + seen  # the trial's own count, not the padding
                    pair = c >> 1
                    if pair != pair_cached:
                        z0, z1 = normal_pair(key, np.uint64(pair))
                        pair_cached = pair
                    nz = z1 if c & 1 else z0
                meas_bearing = measured_bearing(read_dx, read_dy, read_heading, sigma, nz)
                if law.side_mode == SIDE_LOS_RATE:
                    lam_f, lam_rate = los_rate_filter(
                        lam_f, lam_rate, tracking, read_heading + meas_bearing, dt, law.rate_window
                    )
                    tracking = True
            # supervisor: the same functions the robot runtime calls. Hold course is
            # track_path's first branch, taken here without the call: a call that takes
            # the polyline arrays costs their reference counting at every step.
            if pk == PATH_NONE:
                speed_tr, turn_tr, deviation = path.cruise, 0.0, 0.0
            else:
                speed_tr, turn_tr, int_along, int_cross, deviation = track_path(
                    path,
                    wxi,
                    wyi,
                    nwp,
                    x,
                    y,
                    heading,
                    t,
                    int_along,
                    int_cross,
                    gains,
                    limits,
                    dt,
                    active,
                )
            # Beyond reach the trigger cannot fire, so the same call with "nothing seen" gives
            # the same command; with constant inputs the compiler folds the trigger away, and
            # the command waits on a predicted branch instead of on the range's square root.
            if meas_range > trig_reach:
                speed, turn, active, _eta, side = supervisor_step(
                    speed_tr, turn_tr, np.inf, 0.0, False, law, trigger, limits, side, lam_rate
                )
            else:
                speed, turn, active, _eta, side = supervisor_step(
                    speed_tr, turn_tr, meas_range, meas_bearing, active, law, trigger, limits,
                    side, lam_rate,
                )  # fmt: skip
            acc = update_metrics(acc, t, sep_min, active, deviation, tol)
            if traj is not None and rec >= 0:  # compiled out when nothing is recorded
                los = los_angle(x, y, ox[near], oy[near])
                row = traj[rec, k]
                row[0], row[1], row[2], row[3] = t, x, y, heading
                row[4], row[5] = speed, turn
                row[6], row[7], row[8] = sep_min, los, eta_from_los(heading, los)
                row[9], row[10], row[11] = active, deviation, near
                for j in range(m_max):
                    row[N_TRAJ + 2 * j] = ox[j]
                    row[N_TRAJ + 2 * j + 1] = oy[j]
            if k == steps:
                if pend[0]:
                    acc = fold_separation(acc, pend[5], range_to_surface(pend[3], pend[4], r0))
                store(acc_out, i, acc)
                break
            # actuators: bounded tracking errors
            if biased:
                u_v, u_w = 1.0, 1.0
            else:
                c = np.uint64(2 * k)
                u_v = 2.0 * uniform(key, c) - 1.0 if dv > 0.0 else 0.0
                u_w = 2.0 * uniform(key, c + np.uint64(1)) - 1.0 if dw > 0.0 else 0.0
            v_act, w_act = actual_commands(speed, turn, u_v, u_w, dv, dw)
            # beyond every radius and off: the next steps can coast (see coast_ok)
            coast = coast_ok and not active and meas_range > far and w_act == 0.0
            for j in range(n_o):
                kind = o_kind[j]
                if kind == OBST_PURSUIT:
                    vx, vy = pursuit_velocity(ox[j], oy[j], x, y, obs_speed[i, j])
                elif kind == OBST_INTERCEPT:
                    vx, vy = intercept_velocity(
                        ox[j], oy[j], x, y, v_act * cos_h, v_act * sin_h, obs_speed[i, j]
                    )
                elif kind == OBST_SCHEDULE:
                    vx, vy = schedule_velocity(
                        sched_t[i, j], sched_v[i, j, :, 0], sched_v[i, j, :, 1], n_sched[i, j], t
                    )
                else:
                    vx, vy = o_vx[j], o_vy[j]
                ox[j] += vx * dt
                oy[j] += vy * dt
            x, y, heading, cos_h, sin_h = unicycle_step(
                x, y, heading, cos_h, sin_h, v_act, w_act, dt
            )
            k += 1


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
    b = batch.size
    keys = trial_keys(keys if keys is not None else 0, b)
    if record is True:
        rec = np.arange(b)
    elif record is False:
        rec = np.zeros(0, np.int64)
    else:
        rec = np.asarray(record, np.int64)
    if len(rec):
        rec_index = np.full(b, -1, np.int64)
        rec_index[rec] = np.arange(len(rec))
    else:  # nothing recorded: every trial -1, without B entries in memory
        rec_index = np.broadcast_to(np.int64(-1), (b,))
    m = batch.obs0.shape[1]
    n_rows = int(batch.steps[rec].max()) + 1 if len(rec) else 1
    # no recording: traj is None, and the kernel is compiled without the recording code
    traj = np.zeros((len(rec), n_rows, N_TRAJ + 2 * m)) if len(rec) else None
    acc = np.empty(b, record_dtype(Accumulators))
    polylines = Polylines(batch.wx, batch.wy, batch.n_wp)
    obstacles = Obstacles(
        batch.n_obs,
        batch.obs0,
        batch.obs_radius,
        batch.obs_kind,
        batch.obs_vel,
        batch.obs_speed,
        batch.sched_t,
        batch.sched_v,
        batch.n_sched,
    )
    _kernel(batch.records(), polylines, obstacles, keys, acc, rec_index, traj)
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


__all__ = ["TRAJ_COLUMNS", "Batch", "SimResult", "simulate", "simulate_batch"]
