"""Motion models: the unicycle robot and the obstacles.

Integration is exact for the zero-order hold the controller applies: over one
step of ``dt`` seconds the speed and turn rate are constant, so the robot
moves on an exact circular arc (a straight line when the turn rate is 0).
That is what a digital controller does to a real robot, it has no step-size
error of its own for piecewise-constant inputs, and it costs less than RK4.
Obstacles with piecewise-constant velocity are integrated exactly too.

All functions are scalar/array arithmetic that numba compiles unchanged.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

OBST_CONSTANT = 0
OBST_SCHEDULE = 1  # also used for waypoints, converted to a velocity schedule
OBST_PURSUIT = 2
OBST_INTERCEPT = 3
OBSTACLE_KINDS = {
    "constant": OBST_CONSTANT,
    "waypoints": OBST_SCHEDULE,
    "schedule": OBST_SCHEDULE,
    "pursuit": OBST_PURSUIT,
    "intercept": OBST_INTERCEPT,
}


@register_jitable
def unicycle_step(x, y, heading, speed, turn_rate, dt):
    """Exact unicycle motion (x' = V cos psi, y' = V sin psi, psi' = w) over ``dt`` s.

    Returns the new ``(x, y, heading)``; the heading is not wrapped.
    """
    half = 0.5 * turn_rate * dt
    chord = speed * dt * np.sinc(half / np.pi)
    mid = heading + half
    return x + chord * np.cos(mid), y + chord * np.sin(mid), heading + turn_rate * dt


@register_jitable
def actual_commands(speed_cmd, turn_cmd, u_speed, u_turn, speed_error, turn_error):
    """Speed (m/s) and turn rate (rad/s) the robot really achieves.

    ``u_*`` in [-1, 1] scale the error bounds (THEORY.md 2.3-2.5); the speed
    never goes negative.
    """
    return np.maximum(speed_cmd + u_speed * speed_error, 0.0), turn_cmd + u_turn * turn_error


@register_jitable
def pursuit_velocity(ox, oy, rx, ry, speed):
    """Pure pursuit: velocity (m/s) of an obstacle at (ox, oy) heading for the robot at (rx, ry)."""
    dx, dy = rx - ox, ry - oy
    n = np.hypot(dx, dy) + 1e-12
    return speed * dx / n, speed * dy / n


@register_jitable
def intercept_velocity(ox, oy, rx, ry, rvx, rvy, speed):
    """Constant-bearing intercept velocity at ``speed`` on the robot's velocity (rvx, rvy).

    Solves ``|v_r + r u| = speed`` for the largest ``u = 1/t_hit > 0`` with
    ``r = p_r - p_o``; falls back to pure pursuit when no intercept exists.
    """
    dx, dy = rx - ox, ry - oy
    rr = dx * dx + dy * dy + 1e-24
    rv = dx * rvx + dy * rvy
    disc = rv * rv - rr * (rvx * rvx + rvy * rvy - speed * speed)
    u = (-rv + np.sqrt(np.maximum(disc, 0.0))) / rr
    ok = (disc >= 0.0) & (u > 0.0)
    px, py = pursuit_velocity(ox, oy, rx, ry, speed)
    return ok * (rvx + dx * u) + (1 - ok) * px, ok * (rvy + dy * u) + (1 - ok) * py


@register_jitable
def schedule_velocity(times, vx, vy, n_segments, t):
    """Velocity (m/s) of a piecewise-constant schedule at time t (s); scalar t."""
    j = 0
    for k in range(1, n_segments):
        if t >= times[k]:
            j = k
    return vx[j], vy[j]


def waypoints_to_schedule(
    start: tuple[float, float], points: list[tuple[float, float]], speed: float
) -> tuple[list[float], list[tuple[float, float]]]:
    """Times (s) and velocities (m/s) that take an obstacle through ``points`` at ``speed``."""
    times, vels = [0.0], []
    t, (x, y) = 0.0, start
    for px, py in points:
        dx, dy = px - x, py - y
        n = float(np.hypot(dx, dy))
        if n == 0.0 or speed == 0.0:
            continue
        vels.append((speed * dx / n, speed * dy / n))
        t += n / speed
        times.append(t)
        x, y = px, py
    vels.append((0.0, 0.0))
    return times, vels
