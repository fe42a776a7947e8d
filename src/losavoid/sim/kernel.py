"""The engine's compiled kernel, for one method unit: the whole closed loop of every trial.

This module is the kernel of the line-of-sight unit (``laws.los_family.LOS_UNIT``)
and the template of every other unit's: ``losavoid.sim.kernels`` writes a copy of
this file with the block between the two ``method unit`` marker lines replaced
by the other unit's names, so numba compiles and caches it as a module-level
function of its own. Nothing but that block may name a unit.

Step k at ``t_k = k dt``: the sensor reads the true geometry of every obstacle
into its row of the unit's ``Readings`` (range; bearing with noise when within
the unit's reach; the apparent size for a unit that reads it; then a delay line
of whole steps), the unit's ``sense`` and ``command`` turn the readings and the
follower's commands into a command, the robot's limits clip it,
the metrics fold in the true separation, and ``sim.world`` advances the robot
and the obstacles one exact step.
"""

from __future__ import annotations

import importlib
import types

import numba
import numpy as np
from numba.core import cgutils
from numba.extending import intrinsic, register_jitable

import losavoid.sim.jitcache  # noqa: F401  (numba cache stamped with all of losavoid's sources)
from losavoid.geometry import apparent_size
from losavoid.laws.records import load, store
from losavoid.laws.supervisor import apply_limits, track_path
from losavoid.methods import Own, Readings
from losavoid.paths import PATH_NONE
from losavoid.sim.metrics import (
    fold_pending,
    fold_separation,
    init_metrics,
    update_metrics,
)
from losavoid.sim.models import OBST_CONSTANT, unicycle_step
from losavoid.sim.noise import NO_PAIR, normal, normal_reused
from losavoid.sim.params import SIZE_SALT, SQRT2, load_trial, trajectory_row
from losavoid.sim.sensors import (
    ALL_ROUND,
    in_view,
    measured_bearing,
    range_to_surface,
)
from losavoid.sim.world import actuate, move_obstacles

# --- method unit: begin (replaced in a generated kernel) ---
_unit = importlib.import_module("losavoid.laws.los_family")
unit_record = _unit.LosRecord
unit_command = _unit.los_command
unit_init = _unit.los_init
unit_perceived_range = _unit.los_perceived_range
unit_reach = _unit.los_reach
unit_sense = _unit.los_sense
unit_uses_size = _unit.los_uses_size
UNIT_QUIET_WHEN_BLIND = True
# --- method unit: end ---


def _inlined(fn):
    """A copy of the compiled function ``fn`` that numba inlines where it is called.

    A call that takes arrays (the unit's ``Readings``) counts their references at every
    step; inlined, the step has no such call. Same code, so the same bits.
    """
    f = getattr(fn, "py_func", fn)
    g = types.FunctionType(f.__code__, f.__globals__, f.__name__, f.__defaults__, f.__closure__)
    g.__qualname__ = f.__qualname__
    g.__module__ = f.__module__
    return register_jitable(inline="always")(g)


@intrinsic
def _unowned(typingctx, arr):
    """A view of the array ``arr`` that holds no reference to it (``arr`` must outlive it).

    Binding an array to a variable counts a reference (an atomic add, and a subtract
    when the variable dies); a ``Readings`` of 5 arrays, bound again in each function
    the unit's steps inline, paid about 30 of them a step. A view without a memory-info
    pointer pays none (numba's reference counting skips a null pointer).
    """

    def codegen(context, builder, signature, args):
        view = cgutils.create_struct_proxy(signature.return_type)(context, builder, value=args[0])
        view.meminfo = cgutils.get_null_value(view.meminfo.type)
        view.parent = cgutils.get_null_value(view.parent.type)
        return view._getvalue()

    return arr(arr), codegen


unit_sense = _inlined(unit_sense)
unit_command = _inlined(unit_command)


@numba.njit(error_model="numpy", fastmath=False, nogil=True)
def run_trial(i, trials, polylines, obstacles, keys, acc_out, rec_index, traj):
    """Trial ``i``'s closed loop over every step; its metrics into ``acc_out[i]``.

    A function of its own (not the parallel loop's body), so the unit's functions
    can be inlined into it: numba's parallel-loop analysis fails on them inlined.
    """
    obs0, obs_speed = obstacles.start, obstacles.speed
    sched_t, sched_v, n_sched = obstacles.sched_t, obstacles.sched_v, obstacles.n_sched
    m_max = obs0.shape[1]
    if True:
        # this trial's records, loaded once into registers (read by field name below)
        run, sensor, act, start, limits, gains, path, metric = load_trial(trials, i)
        rec = load(unit_record, trials.method, i)
        tol = metric.rejoin_tolerance
        dt, steps = run.dt, run.steps
        key = keys[i]
        sigma = sensor.bearing_noise
        fov = sensor.field_of_view
        narrow = fov < ALL_ROUND  # a field of view hides some obstacles (sim.sensors.in_view)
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
        o_speed = obs_speed[i].copy()
        o_sched_t, o_sched_v, o_n_sched = sched_t[i], sched_v[i], n_sched[i]
        o_ux, o_uy = np.zeros(m_max), np.zeros(m_max)  # their velocities over a step
        biased, dv, dw = act.bias, act.speed_error, act.turn_error
        x, y, heading = start.x, start.y, start.heading
        cos_h, sin_h = np.cos(heading), np.sin(heading)
        pk = path.kind
        # polyline views made once, not every step
        wxi, wyi, nwp = polylines.wx[i], polylines.wy[i], polylines.n_points[i]
        # the unit's ranges: beyond `reach` it ignores a reading (and no bearing is measured)
        det, rel, reach = unit_reach(rec)
        by_size = unit_uses_size(rec)
        state = unit_init(rec)
        # the readings handed to the unit: one row per obstacle (filled by the sensor below)
        rd_t = np.zeros(max(m_max, 1))
        rd_bearing = np.zeros(max(m_max, 1))
        rd_size = np.full(max(m_max, 1), np.nan)
        rd_range = np.full(max(m_max, 1), np.inf)
        rd_valid = np.zeros(max(m_max, 1), np.bool_)
        readings = Readings(  # views without references: rd_* stay alive through the loop
            _unowned(rd_t), _unowned(rd_bearing), _unowned(rd_size), _unowned(rd_range),
            _unowned(rd_valid),
        )  # fmt: skip
        active = False
        int_along = 0.0
        int_cross = 0.0
        acc = init_metrics()
        row_i = rec_index[i] if traj is not None else -1
        pairs = NO_PAIR  # the last Box-Muller pair drawn (sim.noise.normal_reused)
        write = 0  # ring slot written at this step; the oldest slot is the next one
        # Lazy range: with one obstacle, no delay line, no size reading and nothing recorded,
        # the range feeds only comparisons (with the unit's three ranges) and the running
        # minimum. A cheap enclosure [lo, hi] of it (sqrt, within a few ulp of np.hypot, a
        # libm call) decides the comparisons unless a threshold lies inside it; then its
        # centre stands in for the range. Of such steps, the one that may be a new minimum
        # is held pending, evaluated exactly when a later step cannot be told apart from it
        # (or at the end) and folded in at its own time: the same bits as evaluating every
        # step (fold_separation, update_metrics).
        lazy = traj is None and n_o == 1 and ring == 1 and not by_size
        r0 = o_radius[0] if n_o > 0 else 0.0
        pend = (False, 0.0, 0.0, 0.0, 0.0, 0.0)  # (has, lo, hi, dx, dy, t): fold_pending
        # Coasting: on a lazy trial that holds course with constant actuator errors and a
        # constant-velocity obstacle, a step beyond every range with avoidance off changes
        # nothing but the poses and the running minimum (a unit quiet when blind): the unit's
        # inputs are "nothing seen", its outputs and the other metrics are those of the step
        # before. After such a step, the coast loop runs the following ones with only that
        # work, while the range is surely beyond, then hands the step back to the full body.
        coast_ok = (
            UNIT_QUIET_WHEN_BLIND
            and lazy
            and pk == PATH_NONE
            and dw == 0.0
            and (biased or dv == 0.0)
            and (n_o == 1 and o_kind[0] == OBST_CONSTANT)
            and not tol < 0.0
            and act.accel_limit == 0.0
            and act.turn_accel_limit == 0.0
        )
        far = max(det, rel, reach)
        coast = False
        v_act, w_act = 0.0, 0.0
        v_lim, w_lim = path.cruise, 0.0  # the rate-limited command (sim.world.actuate)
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
                rb_range[j, write] = rng  # (without a delay the one slot: this step's)
                rb_dx[j, write] = dx
                rb_dy[j, write] = dy
            read = write
            if decided:  # the enclosure's centre: every comparison of the range as the exact one
                meas_range, seen, read_step = e, 0, k
                read_dx, read_dy, read_heading = dx, dy, heading
                if narrow and not in_view(dx, dy, heading, fov):
                    meas_range = np.inf
            elif ring == 1:  # no delay: the nearest obstacle, now
                meas_range, seen, read_step = sep_min, near, k
                read_dx, read_dy, read_heading = near_dx, near_dy, heading
                if narrow:  # the nearest obstacle in view
                    meas_range = np.inf
                    for j in range(n_o):
                        jdx, jdy = ox[j] - x, oy[j] - y
                        if in_view(jdx, jdy, heading, fov):
                            rng = range_to_surface(jdx, jdy, o_radius[j])
                            if rng < meas_range:
                                meas_range, seen, read_dx, read_dy = rng, j, jdx, jdy
            else:
                rb_heading[write] = heading
                rb_step[write] = k
                read = write + 1 if write + 1 < ring else 0  # the oldest reading
                write = read
                meas_range, seen, read_step = np.inf, 0, 0
                if k >= ring - 1:
                    for j in range(n_o):
                        if rb_range[j, read] < meas_range and (
                            not narrow
                            or in_view(rb_dx[j, read], rb_dy[j, read], rb_heading[read], fov)
                        ):
                            meas_range = rb_range[j, read]
                            seen = j
                read_step = rb_step[read]
                read_dx, read_dy = rb_dx[seen, read], rb_dy[seen, read]
                read_heading = rb_heading[read]
            # every obstacle's row of the readings: its range, its apparent size (for a unit
            # that reads it) and, within reach, its bearing
            n_rows = 1 if decided else n_o
            for j in range(n_rows):
                if j == seen:  # the nearest (the lazy step's one obstacle: its enclosure)
                    j_range, j_dx, j_dy = meas_range, read_dx, read_dy
                elif ring > 1 and k < ring - 1:  # before the first delayed reading: nothing
                    j_range, j_dx, j_dy = np.inf, 0.0, 0.0
                else:
                    j_range, j_dx, j_dy = rb_range[j, read], rb_dx[j, read], rb_dy[j, read]
                    if narrow and not in_view(j_dx, j_dy, read_heading, fov):
                        j_range = np.inf  # outside the field of view: not seen
                size = np.nan
                if by_size and j_range < np.inf:  # apparent size, for a unit that reads it
                    size = apparent_size(j_range, o_radius[j])
                    if sigma > 0.0:  # each of the two edges carries the bearing noise
                        size += (
                            SQRT2 * sigma * normal(key ^ SIZE_SALT, np.uint64(read_step * n_o + j))
                        )
                perceived = unit_perceived_range(rec, j_range, size)
                meas_bearing = 0.0
                valid = perceived <= reach
                if valid:  # only then can the unit use the bearing
                    nz = 0.0
                    if sigma > 0.0:  # normal(key, c) of the reading's step, Box-Muller pairs reused
                        c = np.uint64(read_step * n_o + j)  # the trial's own count, not padding
                        nz, pairs = normal_reused(key, c, pairs)
                    meas_bearing = measured_bearing(j_dx, j_dy, read_heading, sigma, nz)
                rd_valid[j] = valid
                rd_t[j] = read_step * dt
                rd_bearing[j] = meas_bearing
                rd_size[j] = size
                rd_range[j] = j_range
            own = Own(read_heading, v_act, w_act, dt)
            # the follower. Hold course is track_path's first branch, taken here without the
            # call: a call that takes the polyline arrays costs their reference counting.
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
            # the method: the same functions the robot runtime's Supervisor calls
            state = unit_sense(rec, state, readings, own)
            speed, turn, active, state = unit_command(rec, state, readings, own, speed_tr, turn_tr)
            speed, turn = apply_limits(speed, turn, limits)
            for j in range(n_rows):
                rd_valid[j] = False
            acc = update_metrics(acc, t, sep_min, active, deviation, tol)
            if traj is not None and row_i >= 0:  # compiled out when nothing is recorded
                trajectory_row(traj[row_i, k], t, x, y, heading, speed, turn, sep_min, active,
                               deviation, near, ox, oy)  # fmt: skip
            if k == steps:
                if pend[0]:
                    acc = fold_separation(acc, pend[5], range_to_surface(pend[3], pend[4], r0))
                store(acc_out, i, acc)
                break
            # the world step (sim.world): actuator, obstacles, unicycle
            v_act, w_act, v_lim, w_lim = actuate(act, key, k, speed, turn, v_lim, w_lim, dt)
            # beyond every range and off: the next steps can coast (see coast_ok)
            coast = coast_ok and not active and meas_range > far and w_act == 0.0
            move_obstacles(
                ox, oy, o_ux, o_uy, n_o, o_kind, o_vx, o_vy, o_speed, o_sched_t, o_sched_v,
                o_n_sched, x, y, v_act * cos_h, v_act * sin_h, t, dt,
            )  # fmt: skip
            x, y, heading, cos_h, sin_h = unicycle_step(
                x, y, heading, cos_h, sin_h, v_act, w_act, dt
            )
            k += 1


@numba.njit(
    parallel=True,
    cache=True,
    error_model="numpy",
    fastmath=False,
    nogil=True,  # a sweep sets up and writes other chunks meanwhile
)
def kernel(trials, polylines, obstacles, keys, acc_out, rec_index, traj):
    """Run every trial; ``trials`` a TrialRecords, ``acc_out`` (B,) Accumulators rows."""
    for i in numba.prange(trials.run.shape[0]):
        run_trial(i, trials, polylines, obstacles, keys, acc_out, rec_index, traj)


__all__ = ["kernel", "run_trial"]
