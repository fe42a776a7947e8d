"""Wheel-speed control pieces: body-twist limiter, differential-drive mixing, per-wheel PID.

Conventions: v forward (m/s), omega CCW positive (rad/s), wheel speeds are rim speeds (m/s).
"""

import math


class AxisLimiter:
    """Velocity, acceleration and jerk limits on one axis (linear.x or angular.z).

    Each step moves the output ``v`` towards the target: the acceleration is the largest that
    still stops exactly at the target under the jerk limit (``sqrt(2 j |e|)``), at most the
    acceleration limit (the deceleration limit when |v| shrinks), and changes by at most
    ``jerk * dt`` per step, except where that would break an acceleration or the velocity limit
    (those win, as in diff_drive_controller's order). ``stop`` ramps to 0 under the
    deceleration limit alone.
    """

    def __init__(self, v_min, v_max, a_max, d_max, j_max):
        self.v_min = v_min
        self.v_max = v_max
        self.a_max = a_max
        self.d_max = d_max
        self.j_max = j_max
        self.v = 0.0
        self.a = 0.0

    def reset(self):
        self.v = 0.0
        self.a = 0.0

    def step(self, target, dt):
        """Advance by ``dt`` (s) towards ``target``; return the new output."""
        target = min(self.v_max, max(self.v_min, target))
        e = target - self.v
        if e == 0.0:
            self.a = 0.0
            return self.v
        sgn = 1.0 if e > 0 else -1.0
        slowing = self.v != 0.0 and (self.v > 0) != (sgn > 0)
        lim = self.d_max if slowing else self.a_max
        a = sgn * min(lim, math.sqrt(2.0 * self.j_max * abs(e)))
        a = min(self.a + self.j_max * dt, max(self.a - self.j_max * dt, a))
        v = self.v + a * dt
        # the acceleration limits win over the jerk limit (e.g. just after crossing zero)
        cap = self.a_max if abs(v) > abs(self.v) and v * self.v >= 0.0 else self.d_max
        if a > cap or a < -cap:
            a = cap if a > 0 else -cap
            v = self.v + a * dt
        if (target - v) * sgn <= 0.0:  # reached or passed the target: land on it
            v = target
            a = 0.0
        clamped = min(self.v_max, max(self.v_min, v))
        if clamped != v:  # the velocity limit wins too; keep the state's acceleration true
            a = (clamped - self.v) / dt
        self.v = clamped
        self.a = a
        return self.v

    def stop(self, dt):
        """Ramp towards 0 under the deceleration limit only (the watchdog's ramp-down)."""
        dv = self.d_max * dt
        if abs(self.v) <= dv:
            self.v = 0.0
        else:
            self.v -= dv if self.v > 0 else -dv
        self.a = 0.0
        return self.v


def limiter_pair(limits):
    """(linear, angular) limiters from a LIMITS dict (config.py names)."""
    lin = AxisLimiter(
        limits["linear.x.min_velocity"],
        limits["linear.x.max_velocity"],
        limits["linear.x.max_acceleration"],
        limits["linear.x.max_deceleration"],
        limits["linear.x.max_jerk"],
    )
    w = limits["angular.z.max_velocity"]
    ang = AxisLimiter(
        -w,
        w,
        limits["angular.z.max_acceleration"],
        limits["angular.z.max_deceleration"],
        limits["angular.z.max_jerk"],
    )
    return lin, ang


def mix(v, omega, wheel_base, max_wheel_speed):
    """Wheel rim speeds (left, right) in m/s for body twist (v, omega).

    If a wheel would exceed ``max_wheel_speed`` both are scaled by the same factor, which keeps
    the path's curvature and slows the robot down.
    """
    half = 0.5 * wheel_base * omega
    left = v - half
    right = v + half
    m = max(abs(left), abs(right))
    if m > max_wheel_speed:
        s = max_wheel_speed / m
        left *= s
        right *= s
    return left, right


def no_reverse(duty, setpoint, measured):
    """Limit a stopping wheel's duty to braking: never push it past zero the other way.

    With a non-zero setpoint (still ramping down) a wheel that is already at rest or moving
    against its setpoint gets no duty against the setpoint; on a zero setpoint the duty may only
    oppose the measured motion (0 once the wheel is at rest).
    """
    if setpoint != 0.0:
        if measured * setpoint <= 0.0 and duty * setpoint < 0.0:
            return 0.0
        return duty
    if measured > 0.0:
        return min(duty, 0.0)
    if measured < 0.0:
        return max(duty, 0.0)
    return 0.0


def bounded(duty, bound):
    """``duty`` clipped to [-bound, bound] (bound >= 0)."""
    return min(bound, max(-bound, duty))


def unmix(left, right, wheel_base):
    """Body twist (v, omega) of wheel rim speeds (left, right), m/s -> (m/s, rad/s)."""
    return 0.5 * (left + right), (right - left) / wheel_base


class WheelPid:
    """Speed PID with speed and acceleration feed-forward and a clamped integral.

    The acceleration feed-forward (duty per m/s^2 of setpoint change) cancels the motor's lag
    while the setpoint ramps, so the wheels follow a ramp-down closely. Output duty in [-1, 1],
    or NaN/inf unclipped when a gain or an input is not finite (the core then refuses it).
    """

    def __init__(self, pid):
        self.ff = pid["ff"]
        self.ff_accel = pid["ff_accel"]
        self.kp = pid["kp"]
        self.ki = pid["ki"]
        self.kd = pid["kd"]
        self.i_limit = pid["i_limit"]
        self.reset()

    def reset(self):
        self.integral = 0.0
        self.prev_error = 0.0
        self.prev_setpoint = None

    def step(self, setpoint, measured, dt):
        """Duty for wheel speed ``setpoint`` given ``measured`` (m/s) over ``dt`` (s)."""
        e = setpoint - measured
        if self.ki > 0.0:
            self.integral += e * dt
            cap = self.i_limit / self.ki
            self.integral = min(cap, max(-cap, self.integral))
        d = (e - self.prev_error) / dt if dt > 0 else 0.0
        self.prev_error = e
        prev = self.prev_setpoint if self.prev_setpoint is not None else setpoint
        # no acceleration feed-forward on a zero setpoint: it could only push the wheel past 0
        accel = (setpoint - prev) / dt if dt > 0 and setpoint != 0.0 else 0.0
        self.prev_setpoint = setpoint
        u = self.ff * setpoint + self.ff_accel * accel + self.kp * e
        u += self.ki * self.integral + self.kd * d
        if u - u != 0.0:  # NaN or inf: returned as it is for the core to refuse (clipping
            return u  # would turn NaN into full reverse)
        return min(1.0, max(-1.0, u))
