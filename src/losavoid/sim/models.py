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

from typing import NamedTuple

import numpy as np
from numba.extending import overload, register_jitable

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


def half_step_rotation(half):
    """``(cos h, sin h, sin(h)/h)`` for the half-step turn angle ``h`` (rad); broadcasts.

    ``sin(h)/h`` takes its Taylor value ``1 - h^2/6`` where ``|h| < 1e-8``.
    """
    small = np.abs(half) < 1e-8
    sh = np.sin(half)
    return (
        np.cos(half),
        sh,
        np.where(small, 1.0 - half * half / 6.0, sh / np.where(small, 1.0, half)),
    )


@overload(half_step_rotation, inline="always")
def _half_step_rotation_compiled(half):
    """The same values for the compiled engine, with a branch instead of a select.

    A straight step (h == 0, most steps of an encounter) then costs no
    trigonometry at all.
    """

    def impl(half):
        if half == 0.0:
            return 1.0, half, 1.0  # sin(+-0) is +-0: the numpy form's bits, signed zero too
        sh = np.sin(half)
        sinc = 1.0 - half * half / 6.0 if abs(half) < 1e-8 else sh / half
        return np.cos(half), sh, sinc

    return impl


@register_jitable
def rotate(c, s, ch, sh):
    """The unit vector ``(c, s)`` rotated by the angle whose cosine and sine are ``(ch, sh)``."""
    return c * ch - s * sh, s * ch + c * sh


@register_jitable
def unicycle_step(x, y, heading, cos_h, sin_h, speed, turn_rate, dt):
    """Exact unicycle motion (x' = V cos psi, y' = V sin psi, psi' = w) over ``dt`` s.

    The heading is carried both as an angle (rad, not wrapped) and as its unit
    vector ``(cos_h, sin_h)``, which is rotated rather than recomputed, so a
    step costs one sine and cosine of the half-step angle ``h = w dt / 2``
    (none on a straight step) and no trigonometry of the heading. The robot
    moves along the chord ``V dt sin(h)/h`` in the direction ``heading + h``.

    Scalar arguments (a branch skips the rotations on a straight step). Returns
    ``(x, y, heading, cos_h, sin_h)`` after the step.
    """
    half = 0.5 * turn_rate * dt
    if half == 0.0:  # straight: rotating by h = 0 would change no value, so skip it
        chord = speed * dt
        return x + chord * cos_h, y + chord * sin_h, heading + turn_rate * dt, cos_h, sin_h
    ch, sh, sinc = half_step_rotation(half)
    cm, sm = rotate(cos_h, sin_h, ch, sh)  # heading + h
    chord = speed * dt * sinc
    cos_new, sin_new = rotate(cm, sm, ch, sh)  # heading + 2 h
    return x + chord * cm, y + chord * sm, heading + turn_rate * dt, cos_new, sin_new


class Actuator(NamedTuple):
    """The actuator: bounded tracking errors and acceleration limits (``sim.world.actuate``)."""

    speed_error: float  # bound dv on |Vr - Vc| (m/s)
    turn_error: float  # bound on |psi_r' - psi_c'| (rad/s)
    bias: bool  # the error is exactly +bound every step, not a uniform draw
    accel_limit: float = 0.0  # m/s^2 on the speed command (0: none; see sim.world.actuate)
    turn_accel_limit: float = 0.0  # rad/s^2 on the turn-rate command (0: none)


@register_jitable
def actual_commands(speed_cmd, turn_cmd, u_speed, u_turn, speed_error, turn_error):
    """Speed (m/s) and turn rate (rad/s) the robot really achieves.

    ``u_*`` in [-1, 1] scale the error bounds (docs/theory.md 2.3-2.5); the speed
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


@register_jitable(inline="always")  # takes arrays: inlined in numba IR, not called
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
