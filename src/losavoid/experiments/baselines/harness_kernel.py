"""The baselines' harness as one compiled loop, for the baselines whose step is compiled.

``none``, ``apf``, ``vo`` and ``cbf`` (closed form) each have a compiled step
(``none`` is the follower's commands; the others ``apf.apf_command``,
``vo.vo_command``, ``cbf.cbf_command``: one robot's obstacles in, speed, turn
rate and on/off out), chosen here by a code (:data:`CODES`). :func:`harness_kernel`
runs every trial's whole closed loop with it, in parallel over trials, step by
step as ``harness.simulate_harness``'s Python loop does (that loop stays for
the methods that call a library, ``orca`` through pyrvo and ``cbf`` with
OSQP, and for the camera-fed ones):

1. the sensor: each obstacle within the detection radius of the robot's
   centre (``d - radius <= R``) is seen; its direction carries the bearing
   noise (the engine's normal draw ``k n + j`` of the trial's key, ``n`` the
   trial's obstacle count), its range and velocity are true; a delay of ``n``
   steps hands over the reading of step ``k - n`` (nothing before);
2. the path follower (``laws.supervisor.track_path``), the compiled step, the
   robot's limits (``laws.supervisor.apply_limits``);
3. the metrics fold (``sim.metrics.update_metrics``) and the trajectory row;
4. the world step of ``sim.world``: ``actuate``, ``move_obstacles`` and the
   exact unicycle step ``sim.models.unicycle_step``.

:func:`controller_step` runs a compiled step for every trial of one step
(the Python loop's ``controller.step(obs)`` for these methods, and the inner
controller of ``vo-cam`` and ``cbf-cam``), so each method's step exists once.

Not bit for bit the Python loop: numpy's array sine, cosine and arctangent
(SIMD) and the compiled scalar ones (libm) may differ in the last bit, and a
trial can drift from that; ``tests/test_harness_kernel.py`` bounds the
difference on the same trials.
"""

from __future__ import annotations

import numba
import numpy as np
from numba.extending import register_jitable

import losavoid.sim.jitcache  # noqa: F401  (numba cache stamped with all of losavoid's sources)
from losavoid.experiments.baselines.apf import apf_command
from losavoid.experiments.baselines.cbf import cbf_command
from losavoid.experiments.baselines.vo import vo_command
from losavoid.laws.records import store
from losavoid.laws.supervisor import apply_limits, track_path
from losavoid.paths import PATH_NONE
from losavoid.sim.metrics import init_metrics, update_metrics
from losavoid.sim.models import unicycle_step
from losavoid.sim.noise import NO_PAIR, normal_reused
from losavoid.sim.params import load_trial, trajectory_row
from losavoid.sim.sensors import ALL_ROUND, in_view
from losavoid.sim.world import actuate, move_obstacles

NONE, APF, VO, CBF = 0, 1, 2, 3
CODES = {"none": NONE, "apf": APF, "vo": VO, "cbf": CBF}
_NO_FAN = np.zeros((2, 0))


def compiled_form(params) -> tuple[int, np.ndarray, np.ndarray] | None:
    """``(code, parameters, fan)`` of a method with a compiled step, else None (a callback)."""
    code = CODES.get(params.method)
    if code is None:
        return None
    if code == NONE:
        return code, np.zeros(1), _NO_FAN
    if code == VO:
        cp, fan = params.compiled()
        return code, cp, fan
    cp = params.compiled()
    return None if cp is None else (code, cp, _NO_FAN)


@register_jitable
def command(code, cp, fan, heading, v_nom, w_nom, rx, ry, ovx, ovy, radius, visible, kh, vmax,
            safety, reach):  # fmt: skip
    """The compiled step ``code`` of one robot: ``(speed, turn rate, active)`` (m/s, rad/s)."""
    if code == APF:
        return apf_command(cp, heading, v_nom, w_nom, rx, ry, radius, visible, kh, safety, reach)
    if code == VO:
        return vo_command(
            cp, fan, heading, v_nom, w_nom, rx, ry, ovx, ovy, radius, visible, kh, vmax, safety
        )
    if code == CBF:
        return cbf_command(cp, heading, v_nom, w_nom, rx, ry, ovx, ovy, radius, visible, safety)
    return v_nom, w_nom, False


@numba.njit(cache=True, error_model="numpy", nogil=True)
def _step_all(code, cp, fan, heading, v_nom, w_nom, rel, vel, radius, visible, kh, vmax, safety,
              reach, speed, turn, active):  # fmt: skip
    for i in range(heading.shape[0]):
        speed[i], turn[i], active[i] = command(
            code, cp, fan, heading[i], v_nom[i], w_nom[i], rel[i, :, 0], rel[i, :, 1],
            vel[i, :, 0], vel[i, :, 1], radius[i], visible[i], kh[i], vmax[i], safety[i], reach,
        )  # fmt: skip


def controller_step(code: int, cp, fan, setup, obs):
    """One step of the compiled controller ``code`` for every trial of an ``Observation``.

    ``setup`` the harness's ``Setup``; returns ``(speed, turn, active)``, (B,) each.
    """
    n = len(obs.heading)
    speed, turn, active = np.empty(n), np.empty(n), np.empty(n, np.bool_)

    def f(a, dtype=float):
        return np.ascontiguousarray(a, dtype)

    blind = obs.rel_pos is None  # a method that senses nothing: no obstacle rows
    rel, vel = (np.zeros((n, 0, 2)),) * 2 if blind else (f(obs.rel_pos), f(obs.obs_vel))
    radius = np.zeros((n, 0)) if blind else f(obs.radius)
    visible = np.zeros((n, 0), np.bool_) if blind else f(obs.visible, np.bool_)
    _step_all(
        code, f(cp), f(_NO_FAN if fan is None else fan), f(obs.heading), f(obs.speed_nominal),
        f(obs.turn_nominal), rel, vel, radius, visible, f(setup.heading_gain),
        f(setup.speed_max), f(setup.safety),
        float(setup.params.detection_radius), speed, turn, active,
    )  # fmt: skip
    return speed, turn, active


class CompiledController:
    """A compiled step as the harness's Python loop steps a controller: ``step(obs)``."""

    def __init__(self, form: tuple[int, np.ndarray, np.ndarray], setup):
        self.form, self.setup = form, setup

    def step(self, obs):
        """``(speed, turn, active)`` for every trial of an ``Observation`` (:func:`command`)."""
        code, cp, fan = self.form
        return controller_step(code, cp, fan, self.setup, obs)


@numba.njit(error_model="numpy", nogil=True)
def run_trial(i, code, cp, fan, any_noise, reach, trials, polylines, obstacles, keys, acc_out,
              rec_index, traj):  # fmt: skip
    """Trial ``i``'s closed loop over every step (module docstring); metrics into ``acc_out[i]``,
    the trajectory into ``traj[rec_index[i]]`` when that is >= 0."""
    run, sensor, act, start, limits, gains, path, metric = load_trial(trials, i)
    tol, safety = metric.rejoin_tolerance, metric.safety_distance
    dt, steps, key = run.dt, run.steps, keys[i]
    sigma = sensor.bearing_noise
    ring = sensor.delay_steps + 1
    fov = sensor.field_of_view
    narrow = fov < ALL_ROUND  # a field of view hides some obstacles
    m = obstacles.start.shape[1]
    n_exist = obstacles.n_obs[i]
    n_o = np.uint64(max(n_exist, 1))  # the noise counter's stride: this trial's count
    ox = obstacles.start[i, :, 0].copy()
    oy = obstacles.start[i, :, 1].copy()
    ovx = obstacles.velocity[i, :, 0].copy()  # velocities over the last step (start: constant)
    ovy = obstacles.velocity[i, :, 1].copy()
    radius = obstacles.radius[i].copy()
    kind, vx0, vy0 = obstacles.kind[i], obstacles.velocity[i, :, 0], obstacles.velocity[i, :, 1]
    o_speed = obstacles.speed[i]
    sched_t, sched_v, n_sched = obstacles.sched_t[i], obstacles.sched_v[i], obstacles.n_sched[i]
    wxi, wyi, nwp = polylines.wx[i], polylines.wy[i], polylines.n_points[i]
    # delay line: slot k % ring holds step k's reading
    rb_dx, rb_dy = np.zeros((ring, m)), np.zeros((ring, m))
    rb_vx, rb_vy = np.zeros((ring, m)), np.zeros((ring, m))
    rb_vis = np.zeros((ring, m), np.bool_)
    blind = np.zeros(m, np.bool_)
    x, y, heading = start.x, start.y, start.heading
    cos_h, sin_h = np.cos(heading), np.sin(heading)
    int_along, int_cross = 0.0, 0.0
    active = False
    v_lim, w_lim = path.cruise, 0.0  # the rate-limited command (sim.world.actuate)
    acc = init_metrics()
    row_i = rec_index[i]
    pairs = NO_PAIR  # the last Box-Muller pair drawn (sim.noise.normal_reused)
    for k in range(steps + 1):
        t = k * dt
        slot = k % ring
        sep_min, near = np.inf, 0
        for j in range(m):
            dx, dy = ox[j] - x, oy[j] - y
            dist = np.hypot(dx, dy)
            sep = dist - radius[j] if j < n_exist else np.inf
            if sep < sep_min:
                sep_min, near = sep, j
            vis = j < n_exist and sep <= reach
            if vis and narrow:  # the engine's field of view (sim.sensors.in_view), true geometry
                vis = in_view(dx, dy, heading, fov)
            if any_noise and vis:  # (an unseen obstacle's reading is read by no compiled step)
                nz, pairs = normal_reused(key, np.uint64(k) * n_o + np.uint64(j), pairs)
                lam = np.arctan2(dy, dx) + sigma * nz
                dx, dy = dist * np.cos(lam), dist * np.sin(lam)
            rb_dx[slot, j], rb_dy[slot, j] = dx, dy
            rb_vx[slot, j], rb_vy[slot, j] = ovx[j], ovy[j]
            rb_vis[slot, j] = vis
        if path.kind == PATH_NONE:  # hold course: track_path's first branch, without the call
            speed_tr, turn_tr, deviation = path.cruise, 0.0, 0.0
        else:
            speed_tr, turn_tr, int_along, int_cross, deviation = track_path(
                path, wxi, wyi, nwp, x, y, heading, t, int_along, int_cross, gains, limits, dt,
                active,
            )  # fmt: skip
        read = (k + 1) % ring  # the reading of step k - delay, once there is one
        speed, turn, active = command(
            code, cp, fan, heading, speed_tr, turn_tr, rb_dx[read], rb_dy[read], rb_vx[read],
            rb_vy[read], radius, rb_vis[read] if k >= ring - 1 else blind, gains.heading_p,
            limits.speed_max, safety, reach,
        )  # fmt: skip
        speed, turn = apply_limits(speed, turn, limits)
        acc = update_metrics(acc, t, sep_min, active, deviation, tol)
        if row_i >= 0:
            trajectory_row(traj[row_i, k], t, x, y, heading, speed, turn, sep_min, active,
                           deviation, near, ox, oy)  # fmt: skip
        if k == steps:
            break
        # the world step (sim.world): actuator, obstacles, unicycle
        v_act, w_act, v_lim, w_lim = actuate(act, key, k, speed, turn, v_lim, w_lim, dt)
        move_obstacles(
            ox, oy, ovx, ovy, n_exist, kind, vx0, vy0, o_speed, sched_t, sched_v, n_sched, x, y,
            v_act * cos_h, v_act * sin_h, t, dt,
        )  # fmt: skip
        x, y, heading, cos_h, sin_h = unicycle_step(x, y, heading, cos_h, sin_h, v_act, w_act, dt)
    store(acc_out, i, acc)


@numba.njit(parallel=True, cache=True, error_model="numpy", nogil=True)
def harness_kernel(code, cp, fan, any_noise, reach, trials, polylines, obstacles, keys, acc_out,
                   rec_index, traj):  # fmt: skip
    """Every trial's closed loop with the compiled step ``code`` (:data:`CODES`), in parallel.

    ``cp``/``fan`` that step's parameters (:func:`compiled_form`); ``any_noise`` whether any
    trial of the batch has bearing noise; ``reach`` the detection radius (m); the other
    arguments as the engine's kernel takes them (``sim.kernel.kernel``), with ``traj`` an
    array always ((0, 1, columns) when nothing is recorded: one specialisation).
    """
    for i in numba.prange(keys.shape[0]):
        run_trial(i, code, cp, fan, any_noise, reach, trials, polylines, obstacles, keys,
                  acc_out, rec_index, traj)  # fmt: skip


__all__ = [
    "CODES",
    "CompiledController",
    "command",
    "compiled_form",
    "controller_step",
    "harness_kernel",
    "run_trial",
]
