"""The harness that steps position-based baselines exactly as the engine steps the LOS laws.

Same robot, same loop: the batch arrays of ``losavoid.sim.engine.Batch`` (built
from the same scenarios), the path follower ``laws.supervisor.track_path``,
the limits of ``laws.supervisor.apply_limits`` (turn rate clipped to
``+-turn_rate_limit``, speed to ``[speed_min, speed_max]``), the world step
``sim.world.World`` (the engine's actuator and tracking-error draws, obstacle
motions and exact unicycle step, compiled, for every trial at once), the
counter-based noise of ``sim.noise`` and the metrics of ``sim.metrics``.

A method with a compiled step (``none``, ``apf``, ``vo``, ``cbf`` in closed form)
runs in the compiled loop of ``harness_kernel`` (every step of every trial in
compiled code). The others (``orca`` through pyrvo, ``cbf`` with OSQP, the
camera-fed ones) are Python callbacks of this module's loop, whose sensing and
follower are numpy arithmetic on arrays of every trial of the batch at once (one
numpy operation per step for all trials). ``tests/test_harness_kernel.py``
checks that both loops step a compiled method alike.

Sensor model: each obstacle within the detection radius (``d - radius <= R``,
the same sensing range as the LOS laws) and in the field of view (``sensor.field_of_view``,
the engine's test ``sim.sensors.in_view``) is seen; the direction to it carries
the same Gaussian bearing noise as the LOS laws' bearing (the engine's normal
draw for that step and obstacle), and its range and velocity are true. A
method receives an :class:`Observation` holding only what it declares it
senses. A sensor delay of ``n`` steps (one per batch) hands the method the
reading of step ``k - n`` (its offsets, velocities, visibility, size noise and
the body-frame bearing in the heading of then), as the engine's delay line
does; before the first delayed reading exists nothing is seen.

The actuator is the engine's (``sim.world.actuate``): the robot's optional
acceleration limits on the command (``robot.accel_limit``,
``robot.turn_accel_limit``), then the tracking errors.

Step k at ``t = k dt`` in the engine's order: sense, follower, method, limits,
metrics (and trajectory row), then actuators and motion.
"""

from __future__ import annotations

import collections
import time
from dataclasses import dataclass, field

import numba
import numpy as np

from losavoid.experiments.baselines.harness_kernel import compiled_form, harness_kernel
from losavoid.geometry import eta_from_los, wrap_angle
from losavoid.laws.los_size import apparent_size
from losavoid.laws.records import record_dtype, store
from losavoid.laws.supervisor import Limits, track_path
from losavoid.laws.tracking import FollowerGains
from losavoid.methods import MethodParams, get_method
from losavoid.paths import PATH_WAYPOINTS, PathParams
from losavoid.sim.engine import N_TRAJ, SIZE_SALT, SQRT2, Batch, Polylines, SimResult
from losavoid.sim.metrics import Accumulators, finish_metrics, init_metrics, update_metrics
from losavoid.sim.noise import normal, trial_keys
from losavoid.sim.sensors import in_view
from losavoid.sim.world import World


@numba.vectorize(["float64(uint64, uint64)"], cache=True)
def _normal(key, counter):  # the engine's normal(key, counter), element-wise
    return normal(key, counter)


@numba.njit(cache=True)
def _fold_metrics(t, sep, active, deviation, tolerance, acc_out):
    """The engine's streaming metrics (``sim.metrics.update_metrics``) over recorded steps."""
    for i in range(sep.shape[0]):
        acc = init_metrics()
        for k in range(sep.shape[1]):
            acc = update_metrics(
                acc, t[i, k], sep[i, k], active[i, k], deviation[i, k], tolerance[i]
            )
        store(acc_out, i, acc)


@dataclass
class Setup:
    """What a baseline may know before the run: sizes, limits and its own parameters.

    Arrays are (B,) per trial; ``safety`` is dsf (m); ``heading_gain`` the
    follower's heading gain (1/s), used to map a desired velocity to a turn rate.
    """

    n: int
    n_obs: int
    dt: float
    speed_min: np.ndarray
    speed_max: np.ndarray
    turn_limit: np.ndarray
    heading_gain: np.ndarray
    safety: np.ndarray
    params: MethodParams


@dataclass
class Observation:
    """One step's observation, holding only the fields the method senses (others None).

    Always: own pose ``x, y, heading`` (m, rad), own ``speed`` (m/s) and the
    follower's commands ``speed_nominal`` (m/s), ``turn_nominal`` (rad/s), all (B,).
    ``position+velocity``: ``rel_pos`` (B, M, 2) obstacle centre minus robot (m),
    ``obs_vel`` (B, M, 2) m/s, ``radius`` (B, M) m, ``visible`` (B, M) bool.
    ``bearing``: body-frame ``bearing`` (B,) rad of the nearest seen obstacle
    (nan when none). ``bearing+size``: also its apparent angular ``size`` (B,) rad
    (nan when none), with the engine's size noise (``sim.engine.SIZE_SALT``).
    """

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    speed_nominal: np.ndarray
    turn_nominal: np.ndarray
    rel_pos: np.ndarray | None = None
    obs_vel: np.ndarray | None = None
    radius: np.ndarray | None = None
    visible: np.ndarray | None = None
    bearing: np.ndarray | None = None
    size: np.ndarray | None = None
    extra: dict = field(default_factory=dict)


def _observation(
    senses, x, y, heading, speed, v_nom, w_nom, dx, dy, ovx, ovy, radius, vis, size_noise=None,
    sense_heading=None,
):  # fmt: skip
    """The observation of one step; ``sense_heading`` (rad): the heading the reading was
    taken in (a delayed reading's), for its body-frame bearing (default ``heading``)."""
    obs = Observation(x, y, heading, speed, v_nom, w_nom)
    sense_heading = heading if sense_heading is None else sense_heading
    if senses == "position+velocity":
        obs.rel_pos = np.stack([dx, dy], axis=-1)
        obs.obs_vel = np.stack([ovx, ovy], axis=-1)
        obs.radius, obs.visible = radius, vis
    elif senses in ("bearing", "bearing+size"):
        rng = np.where(vis, np.hypot(dx, dy) - radius, np.inf)
        j = np.argmin(rng, axis=1)
        rows = np.arange(len(x))
        lam = np.arctan2(dy[rows, j], dx[rows, j])
        obs.bearing = np.where(np.isfinite(rng[rows, j]), wrap_angle(lam - sense_heading), np.nan)
        if senses == "bearing+size":
            size = apparent_size(rng[rows, j], radius[rows, j])
            if size_noise is not None:
                size = size + size_noise[rows, j]
            obs.size = np.where(np.isfinite(rng[rows, j]), size, np.nan)
    return obs


def simulate_harness(
    batch: Batch,
    params: MethodParams,
    keys=0,
    record: bool = True,
    timing: dict | None = None,
    compiled: bool = True,
) -> SimResult:
    """Run every trial of ``batch`` with the harness method ``params`` (one of its methods).

    Returns the engine's :class:`~losavoid.sim.engine.SimResult` (metrics and,
    with ``record``, every trial's trajectory). ``timing``, if given, receives
    ``method_seconds`` (time inside the method's step), ``loop_seconds`` (the
    whole stepping loop) and ``robot_steps``. A method with a compiled step
    (``harness_kernel.compiled_form``) runs in the compiled loop
    (``harness_kernel.harness_kernel``) unless ``compiled`` is False, which
    steps the same compiled step from this module's Python loop.
    """
    entry = get_method(params.method)
    if entry.runs_in != "harness":
        raise ValueError(f"method {params.method!r} runs in the engine, not in the harness")
    delays = np.unique(batch.sensor["delay_steps"])
    if len(delays) != 1:
        raise ValueError("sensor.delay: the baseline harness needs one delay per batch")
    history: collections.deque = collections.deque(maxlen=int(delays[0]) + 1)
    if np.any(batch.path["kind"] == PATH_WAYPOINTS):
        raise ValueError("path: the baseline harness follows line, circle or none paths")
    dts = np.unique(batch.dt)
    kinds = np.unique(batch.path["kind"])
    if len(dts) != 1 or len(kinds) != 1:
        raise ValueError("the baseline harness needs one dt and one path kind per batch")
    dt, pk = float(dts[0]), int(kinds[0])
    b, m = batch.size, batch.obs0.shape[1]
    keys = trial_keys(keys, b)
    form = compiled_form(params) if compiled and entry.senses in ("nothing", "position+velocity")\
        else None  # fmt: skip
    if form is not None:
        return _simulate_compiled(batch, params, form, keys, record, timing)
    steps = int(batch.steps.max())
    # the records with one array per field (the functions broadcast); the path kind a scalar
    path = PathParams(pk, *(batch.path[f].copy() for f in PathParams._fields[1:]))
    gains = FollowerGains(*(batch.follower[f].copy() for f in FollowerGains._fields))
    limits = Limits(*(batch.limits[f].copy() for f in Limits._fields))
    noise = batch.sensor["bearing_noise"]
    fov = batch.sensor["field_of_view"]  # sim.sensors.in_view: the engine's field of view
    safety = batch.metric["safety_distance"].copy()
    setup = Setup(
        n=b,
        n_obs=m,
        dt=dt,
        speed_min=limits.speed_min,
        speed_max=limits.speed_max,
        turn_limit=limits.turn_rate_limit,
        heading_gain=gains.heading_p,
        safety=safety,
        params=params,
    )
    from losavoid.experiments.baselines import make_controller

    controller = make_controller(params, setup)
    rows = np.arange(b)
    exists = np.arange(m)[None, :] < batch.n_obs[:, None]  # (B, M) padding mask
    radius = batch.obs_radius
    reach = np.full(b, params.detection_radius)
    world = World.from_batch(batch, keys)  # sim.world: actuator, obstacles, unicycle
    int_along, int_cross = np.zeros(b), np.zeros(b)
    active = np.zeros(b, bool)
    speed_act = path.cruise.copy()
    ovx, ovy = batch.obs_vel[:, :, 0].copy(), batch.obs_vel[:, :, 1].copy()
    traj = np.zeros((b, steps + 1, N_TRAJ + 2 * m))
    seconds = 0.0
    n_o = np.maximum(batch.n_obs, 1).astype(np.uint64)
    t_loop = time.perf_counter()
    for k in range(steps + 1):
        t = k * dt
        x, y, heading = world.pose[:, 0].copy(), world.pose[:, 1].copy(), world.pose[:, 2].copy()
        ox, oy = world.obs[:, :, 0].copy(), world.obs[:, :, 1].copy()
        dx, dy = ox - x[:, None], oy - y[:, None]
        dist = np.hypot(dx, dy)
        sep = np.where(exists, dist - radius, np.inf)
        near = np.argmin(sep, axis=1)
        sep_min = sep[rows, near]
        vis = exists & (sep <= reach[:, None]) & in_view(dx, dy, heading[:, None], fov[:, None])
        if np.any(noise > 0.0):
            c = np.uint64(k) * n_o[:, None] + np.arange(m, dtype=np.uint64)[None, :]
            nz = noise[:, None] * _normal(keys[:, None], c)
            lam = np.arctan2(dy, dx) + nz
            mdx, mdy = dist * np.cos(lam), dist * np.sin(lam)
        else:
            mdx, mdy = dx, dy
        v_tr, w_tr, int_along, int_cross, deviation = track_path(
            path, batch.wx, batch.wy, batch.n_wp, x, y, heading, t,
            int_along, int_cross, gains, limits, dt, active,
        )  # fmt: skip
        v_tr, w_tr = np.broadcast_to(v_tr, (b,)), np.broadcast_to(w_tr, (b,))
        size_nz = None
        if entry.senses == "bearing+size" and np.any(noise > 0.0):
            c = np.uint64(k) * n_o[:, None] + np.arange(m, dtype=np.uint64)[None, :]
            size_nz = SQRT2 * noise[:, None] * _normal(keys[:, None] ^ SIZE_SALT, c)
        history.append((mdx, mdy, ovx, ovy, vis, size_nz, heading))
        if len(history) == history.maxlen:  # the reading of step k - delay
            s_dx, s_dy, s_vx, s_vy, s_vis, s_nz, s_heading = history[0]
        else:  # before the first delayed reading: nothing seen
            s_dx, s_dy, s_vx, s_vy, s_nz, s_heading = mdx, mdy, ovx, ovy, size_nz, heading
            s_vis = np.zeros_like(vis)
        obs = _observation(
            entry.senses, x, y, heading, speed_act, v_tr, w_tr, s_dx, s_dy, s_vx, s_vy, radius,
            s_vis, s_nz, s_heading,
        )  # fmt: skip
        t0 = time.perf_counter()
        v_cmd, w_cmd, active = controller.step(obs)
        seconds += time.perf_counter() - t0
        active = np.asarray(active, bool) & np.ones(b, bool)
        w_cmd = np.clip(w_cmd, -limits.turn_rate_limit, limits.turn_rate_limit)
        v_cmd = np.clip(v_cmd, limits.speed_min, limits.speed_max)
        if record:
            lam_true = np.arctan2(dy[rows, near], dx[rows, near])
            row = traj[:, k]
            row[:, 0], row[:, 1], row[:, 2], row[:, 3] = t, x, y, heading
            row[:, 4], row[:, 5], row[:, 6] = v_cmd, w_cmd, sep_min
            row[:, 7], row[:, 8] = lam_true, eta_from_los(heading, lam_true)
            row[:, 9], row[:, 10], row[:, 11] = active, deviation, near
            row[:, N_TRAJ::2], row[:, N_TRAJ + 1 :: 2] = ox, oy
        else:  # the metrics still need these columns
            row = traj[:, k]
            row[:, 0], row[:, 6], row[:, 9], row[:, 10] = t, sep_min, active, deviation
        if k == steps:
            break
        world.step(np.stack([v_cmd, w_cmd], axis=1))
        speed_act = world.achieved[:, 0].copy()
        ovx, ovy = world.vel[:, :, 0].copy(), world.vel[:, :, 1].copy()
    if timing is not None:
        timing["method_seconds"] = seconds
        timing["loop_seconds"] = time.perf_counter() - t_loop
        timing["robot_steps"] = b * (steps + 1)
    acc = np.empty(b, dtype=record_dtype(Accumulators))
    tol = batch.metric["rejoin_tolerance"].copy()
    _fold_metrics(traj[:, :, 0], traj[:, :, 6], traj[:, :, 9] > 0.5, traj[:, :, 10], tol, acc)
    metrics = finish_metrics(acc, safety, batch.dt, tol)
    recorded = np.arange(b) if record else np.zeros(0, np.int64)
    return SimResult(batch=batch, metrics=metrics, recorded=recorded, traj=traj if record else
                     traj[:0])  # fmt: skip


def _simulate_compiled(batch, params, form, keys, record, timing) -> SimResult:
    """``simulate_harness`` in the compiled loop (``harness_kernel.harness_kernel``)."""
    b, m = batch.size, batch.obs0.shape[1]
    steps = int(batch.steps.max())
    rec = np.arange(b) if record else np.zeros(0, np.int64)
    rec_index = np.arange(b) if record else np.full(b, -1, np.int64)
    traj = np.zeros((len(rec), steps + 1 if record else 1, N_TRAJ + 2 * m))
    acc = np.empty(b, dtype=record_dtype(Accumulators))
    code, cp, fan = form
    any_noise = bool(np.any(batch.sensor["bearing_noise"] > 0.0))
    t0 = time.perf_counter()
    harness_kernel(
        code, cp, fan, any_noise, float(params.detection_radius), batch.records(),
        Polylines(batch.wx, batch.wy, batch.n_wp), batch.obstacles(), keys, acc, rec_index, traj,
    )  # fmt: skip
    if timing is not None:  # the method's step runs inside the loop: its time is the loop's
        timing["method_seconds"] = timing["loop_seconds"] = time.perf_counter() - t0
        timing["robot_steps"] = int(np.sum(batch.steps + 1))
    metric = batch.metric
    metrics = finish_metrics(acc, metric["safety_distance"], batch.dt, metric["rejoin_tolerance"])
    return SimResult(batch=batch, metrics=metrics, recorded=rec, traj=traj)


def harness_batch(scenarios) -> Batch:
    """The engine's batch arrays for scenarios whose method is a harness baseline.

    Its ``method`` record is the sensing range only (``sim.engine.HarnessRecord``).
    """
    return Batch.from_scenarios(list(scenarios))


def simulate_scenarios(
    scenarios, seeds=0, record: bool = True, timing: dict | None = None, compiled: bool = True
):
    """Simulate scenarios of one method, in the engine or the harness as the method says.

    ``seeds`` as for ``losavoid.sim.engine.simulate``; ``compiled`` as for
    :func:`simulate_harness`. Returns a ``SimResult``.
    """
    from losavoid.sim.engine import simulate_batch

    scenarios = list(scenarios)
    methods = {s.avoidance.method for s in scenarios}
    if len(methods) != 1:
        raise ValueError(f"one method per call, got {sorted(methods)}")
    params = scenarios[0].avoidance
    if get_method(params.method).runs_in == "engine":
        batch = Batch.from_scenarios(scenarios)
        keys = trial_keys(seeds, batch.size)
        if timing is not None:  # compile (or load) the kernel first: time the steps only
            simulate_batch(batch.subset(np.array([0])), keys[:1], record=record)
        t0 = time.perf_counter()
        res = simulate_batch(batch, keys, record=record)
        if timing is not None:
            timing["method_seconds"] = timing["loop_seconds"] = time.perf_counter() - t0
            timing["robot_steps"] = int(np.sum(batch.steps + 1))
        return res
    if len({s.avoidance for s in scenarios}) != 1:
        raise ValueError("harness: every scenario of a batch needs the same method parameters")
    batch = harness_batch(scenarios)
    return simulate_harness(batch, params, trial_keys(seeds, batch.size), record, timing, compiled)


__all__ = ["Observation", "Setup", "harness_batch", "simulate_harness", "simulate_scenarios"]
