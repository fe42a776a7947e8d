"""One world step: what happens to the robots and obstacles between two commands.

Every loop that moves a simulated world calls these functions, so there is one
copy of each: the engine's kernel (inlined), the baselines' harness, ``sim-ros2``'s
``SimWorld`` and the virtual robot's obstacles. Over one step of ``dt`` seconds,
in this order (the engine's):

1. :func:`actuate`: the command (m/s, rad/s) becomes what the robot achieves:
   an optional acceleration limit on the command (``Actuator.accel_limit``,
   m/s^2, and ``turn_accel_limit``, rad/s^2; 0 is no limit), then the bounded
   tracking errors (``sim.models.actual_commands``) of draw ``k`` (uniform draws
   ``2 k`` and ``2 k + 1`` of the trial's key, or exactly +bound when biased);
2. :func:`obstacle_velocity`: each obstacle's velocity over the step, by its kind
   (constant, schedule, pursuit, intercept: ``sim.models``), from the poses at
   the step's start;
3. the obstacles move by ``velocity * dt`` and the robot by the exact unicycle
   step under a zero-order hold (``sim.models.unicycle_step``).

The metrics fold (``sim.metrics.update_metrics``) happens before the move, on
the state at ``t = k dt``.

:func:`step_worlds` is the compiled step of N robots (one world each, with M
obstacles padded per world) that Python loops call one step at a time (vision
in the loop renders and detects between two calls).
"""

from __future__ import annotations

import numba
import numpy as np
from numba.extending import register_jitable

import losavoid.sim.jitcache  # noqa: F401  (numba cache stamped with all of losavoid's sources)
from losavoid.laws.records import load
from losavoid.sim.models import (
    OBST_CONSTANT,
    OBST_INTERCEPT,
    OBST_PURSUIT,
    OBST_SCHEDULE,
    Actuator,
    actual_commands,
    intercept_velocity,
    pursuit_velocity,
    schedule_velocity,
    unicycle_step,
)
from losavoid.sim.noise import uniform


@register_jitable(inline="always")
def rate_limited(target, previous, limit, dt):
    """``target`` approached from ``previous`` by at most ``limit * dt`` (``limit`` 0: at once)."""
    if limit > 0.0:
        step = limit * dt
        return previous + min(max(target - previous, -step), step)
    return target


@register_jitable(inline="always")
def actuate(act, key, k, speed, turn, prev_speed, prev_turn, dt):
    """What the robot achieves over step ``k`` for the command ``(speed, turn)``.

    ``act`` an ``sim.models.Actuator``; ``prev_*`` the previous step's
    rate-limited command (the robot's start speed and 0 before the first).
    Returns ``(v_act, w_act, speed_lim, turn_lim)``: achieved speed (m/s) and
    turn rate (rad/s), and the rate-limited command to pass as ``prev_*`` next.
    """
    speed = rate_limited(speed, prev_speed, act.accel_limit, dt)
    turn = rate_limited(turn, prev_turn, act.turn_accel_limit, dt)
    dv, dw = act.speed_error, act.turn_error
    if act.bias:
        u_v, u_w = 1.0, 1.0
    else:
        c = np.uint64(2 * k)
        u_v = 2.0 * uniform(key, c) - 1.0 if dv > 0.0 else 0.0
        u_w = 2.0 * uniform(key, c + np.uint64(1)) - 1.0 if dw > 0.0 else 0.0
    v_act, w_act = actual_commands(speed, turn, u_v, u_w, dv, dw)
    return v_act, w_act, speed, turn


@register_jitable(inline="always")
def obstacle_velocity(kind, ox, oy, vx, vy, speed, sched_t, sched_v, n_sched, x, y, rvx, rvy, t):
    """Velocity (m/s) of one obstacle over the step from ``t`` (s), by its ``kind`` code.

    ``(vx, vy)`` its constant velocity, ``speed`` its pursuit or intercept
    speed, ``sched_*`` its schedule; ``(x, y)`` the robot's position and
    ``(rvx, rvy)`` its velocity over the step (m, m/s).
    """
    if kind == OBST_PURSUIT:
        return pursuit_velocity(ox, oy, x, y, speed)
    if kind == OBST_INTERCEPT:
        return intercept_velocity(ox, oy, x, y, rvx, rvy, speed)
    if kind == OBST_SCHEDULE:
        return schedule_velocity(sched_t, sched_v[:, 0], sched_v[:, 1], n_sched, t)
    return vx, vy


@register_jitable(inline="always")
def move_obstacles(ox, oy, ux, uy, n_o, kind, vx, vy, speed, sched_t, sched_v, n_sched, x, y,
                   rvx, rvy, t, dt):  # fmt: skip
    """Advance the first ``n_o`` obstacles of one world by one step, in place (m).

    Their velocities over the step go into ``ux, uy`` (m/s); the other arrays
    are that world's obstacle rows (``sim.params.Obstacles``).
    """
    for j in range(n_o):
        if kind[j] == OBST_CONSTANT:  # the common kind, without the schedule's views
            u, w = vx[j], vy[j]
        else:
            u, w = obstacle_velocity(
                kind[j], ox[j], oy[j], vx[j], vy[j], speed[j], sched_t[j], sched_v[j],
                n_sched[j], x, y, rvx, rvy, t,
            )  # fmt: skip
        ux[j], uy[j] = u, w
        ox[j] += u * dt
        oy[j] += w * dt


@register_jitable(inline="always")
def _move_world_obstacles(obs, vel, obstacles, i, x, y, rvx, rvy, t, dt):
    """World ``i``'s obstacles (``obs[i]``, m) one step on, velocities into ``vel[i]`` (m/s)."""
    move_obstacles(
        obs[i, :, 0], obs[i, :, 1], vel[i, :, 0], vel[i, :, 1], obstacles.n_obs[i],
        obstacles.kind[i], obstacles.velocity[i, :, 0], obstacles.velocity[i, :, 1],
        obstacles.speed[i], obstacles.sched_t[i], obstacles.sched_v[i], obstacles.n_sched[i],
        x, y, rvx, rvy, t, dt,
    )  # fmt: skip


@numba.njit(cache=True, error_model="numpy", fastmath=False, nogil=True)
def step_worlds(k, dt, keys, act, pose, prev_cmd, cmd, obs, vel, obstacles, achieved):
    """Step ``k`` of N worlds (``t = k dt`` -> ``t + dt``), in place; the Python-callable step.

    ``keys`` (N,) uint64 noise keys; ``act`` (N,) ``Actuator`` rows; ``pose`` (N, 5)
    ``x, y, heading, cos_h, sin_h`` (m, rad); ``prev_cmd`` (N, 2) the previous
    rate-limited command (updated); ``cmd`` (N, 2) this step's command (m/s,
    rad/s); ``obs`` (N, M, 2) obstacle positions (m, updated) and ``vel`` (N, M, 2)
    their velocities over the step (m/s, written); ``obstacles`` an
    ``sim.params.Obstacles`` (kinds, velocities, schedules; ``start`` unused);
    ``achieved`` (N, 2) receives the achieved speed and turn rate.
    """
    t = k * dt
    for i in range(pose.shape[0]):
        v_act, w_act, sl, tl = actuate(
            load(Actuator, act, i), keys[i], k, cmd[i, 0], cmd[i, 1], prev_cmd[i, 0],
            prev_cmd[i, 1], dt,
        )  # fmt: skip
        prev_cmd[i, 0], prev_cmd[i, 1] = sl, tl
        achieved[i, 0], achieved[i, 1] = v_act, w_act
        x, y, h, c, s = pose[i, 0], pose[i, 1], pose[i, 2], pose[i, 3], pose[i, 4]
        _move_world_obstacles(obs, vel, obstacles, i, x, y, v_act * c, v_act * s, t, dt)
        x, y, h, c, s = unicycle_step(x, y, h, c, s, v_act, w_act, dt)
        pose[i, 0], pose[i, 1], pose[i, 2], pose[i, 3], pose[i, 4] = x, y, h, c, s


@numba.njit(cache=True, error_model="numpy", fastmath=False, nogil=True)
def step_obstacles(t, dt, obs, vel, obstacles, robot):
    """Only the obstacles of N worlds one step on from ``t`` (s), in place (``step_worlds``'s
    obstacle part); ``robot`` (N, 4) each world's robot ``x, y, vx, vy`` (m, m/s)."""
    for i in range(obs.shape[0]):
        r = robot[i]
        _move_world_obstacles(obs, vel, obstacles, i, r[0], r[1], r[2], r[3], t, dt)


class World:
    """N robots, each in a world of its own obstacles, stepped one step at a time from Python.

    Built from an engine ``Batch`` (``World.from_batch``) or a scenario; holds the
    state as arrays (``pose`` (N, 5), ``obs`` (N, M, 2), ``vel`` (N, M, 2),
    ``achieved`` (N, 2)) and calls :func:`step_worlds`, the compiled step.
    """

    def __init__(self, dt: float, keys, actuator, start, cruise, obstacles):
        n = len(keys)
        self.dt = float(dt)
        self.keys = np.asarray(keys, np.uint64).reshape(n)
        self.actuator = actuator
        x, y, h = (np.asarray(start[f], float).reshape(n) for f in ("x", "y", "heading"))
        self.pose = np.stack([x, y, h, np.cos(h), np.sin(h)], axis=1)
        self.prev_cmd = np.stack([np.asarray(cruise, float).reshape(n), np.zeros(n)], axis=1)
        self.obstacles = obstacles
        self.obs = np.ascontiguousarray(obstacles.start, float).copy()
        self.vel = np.zeros_like(self.obs)
        self.achieved = np.zeros((n, 2))
        self.k = 0

    @classmethod
    def from_batch(cls, batch, keys) -> World:
        """The worlds of an engine ``Batch``'s trials (one ``dt``), noise ``keys`` (N,)."""
        dts = np.unique(batch.dt)
        if len(dts) != 1:
            raise ValueError("a World steps one dt: the batch has several")
        return cls(dts[0], keys, batch.actuator, batch.robot, batch.path["cruise"],
                   batch.obstacles())  # fmt: skip

    @property
    def t(self) -> float:
        """Time (s) of the current state, ``k dt``."""
        return self.k * self.dt

    def step(self, commands) -> None:
        """Apply ``commands`` (N, 2: speed m/s, turn rate rad/s) for one step: t -> t + dt."""
        cmd = np.ascontiguousarray(commands, float).reshape(self.pose.shape[0], 2)
        step_worlds(self.k, self.dt, self.keys, self.actuator, self.pose, self.prev_cmd, cmd,
                    self.obs, self.vel, self.obstacles, self.achieved)  # fmt: skip
        self.k += 1


__all__ = [
    "World",
    "actuate",
    "move_obstacles",
    "obstacle_velocity",
    "rate_limited",
    "step_obstacles",
    "step_worlds",
]
