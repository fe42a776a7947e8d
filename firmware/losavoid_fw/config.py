"""Every number the firmware uses, in one place (docs/robot.md's tables are checked against it).

Units: m, s, rad, ms where the name says so. Limits carry the names of ROS 2's
diff_drive_controller parameters; decelerations are positive magnitudes here.
"""

# Velocity, acceleration and jerk limits on the body twist (after every command).
LIMITS = {
    "linear.x.max_velocity": 0.8,  # m/s
    "linear.x.min_velocity": -0.8,  # m/s (reverse)
    "linear.x.max_acceleration": 1.5,  # m/s^2, speeding up
    "linear.x.max_deceleration": 3.0,  # m/s^2, slowing down (also the timeout ramp-down)
    "linear.x.max_jerk": 30.0,  # m/s^3 (not applied to the timeout ramp-down)
    "angular.z.max_velocity": 4.0,  # rad/s (either sign)
    "angular.z.max_acceleration": 12.0,  # rad/s^2
    "angular.z.max_deceleration": 24.0,  # rad/s^2
    "angular.z.max_jerk": 240.0,  # rad/s^3
}

# The two-stage watchdog (time since the last valid frame, on the firmware's own clock).
WATCHDOG = {
    "cmd_timeout_ms": 250,  # stage 1: a CMD_VEL with ttl 0 expires after this; then ramp to 0
    "max_ttl_ms": 500,  # a longer ttl asked for by a CMD_VEL is cut to this
    "fault_timeout_ms": 1000,  # stage 2: no valid frame at all while ARMED -> FAULT (latched)
    "rest_speed_mm_s": 15,  # after the ramp-down the PID brakes until both wheels are below this
    "rest_max_ms": 300,  # ... or for at most this long (the braking duty's bound falls
    # linearly from its value at the ramp's end to 0 over this time); then duty 0
    "driver_timeout_ms": 300,  # Sabertooth packetized-serial timeout (its own watchdog)
    "board_wdt_ms": 500,  # RP2040 hardware watchdog: resets a hung control loop
}

# Loop timing.
LOOP = {
    "control_period_ms": 10,  # wheel PID and limits, 100 Hz
    "telem_period_ms": 20,  # TELEM frames, 50 Hz
}

# Drive geometry and encoders.
ROBOT = {
    "wheel_base": 0.30,  # m, distance between the wheel contact points
    "wheel_radius": 0.05,  # m
    "ticks_per_rev": 1440,  # encoder counts per wheel revolution (x4 decoding, after gearing)
    "max_wheel_speed": 1.0,  # m/s, wheel rim speed at full duty (feed-forward scale)
    # +1 or -1 each, set by `losavoid bringup direction`: a duty sign flips the motor's drive
    # (a motor mounted the other way, or its leads swapped); an encoder sign flips its count
    # (channels A and B swapped), so that a positive count is the wheel rolling forward
    "left_duty_sign": 1,
    "left_encoder_sign": 1,
    "right_duty_sign": 1,
    "right_encoder_sign": 1,
}

# Wiring-fault detector (core.Firmware), while the wheels are driven (ARMED or stopping):
# FAULT (TRACKING) with duty 0 at once when a wheel is
# * far from its setpoint: |setpoint - measured| > track_error_mm_s for track_time_ms, or
# * running away: moving against its duty (|duty| >= wrong_way_duty) and its speed growing by
#   more than wrong_way_mm_s per detect_window_ms, for wrong_way_time_ms. A wheel braked by a
#   reversed duty slows down at once; one whose encoder or motor is wired backwards speeds up.
SAFETY = {
    "track_error_mm_s": 300,
    "track_time_ms": 300,
    "wrong_way_duty": 0.1,
    "wrong_way_mm_s": 20,
    "wrong_way_time_ms": 40,  # counted once the duty has kept its sign for 2 windows
    "detect_window_ms": 20,
}

# Per-wheel speed PID: duty = ff * setpoint + ff_accel * d(setpoint)/dt + kp * e
#                              + ki * integral(e) + kd * de/dt.
PID = {
    "ff": 1.0,  # duty per m/s of setpoint (1 / max_wheel_speed)
    "ff_accel": 0.04,  # duty per m/s^2 of setpoint change (against the motors' lag)
    "kp": 1.5,  # duty per m/s of error
    "ki": 8.0,  # duty per m of integrated error
    "kd": 0.0,  # duty per m/s^2
    "i_limit": 0.3,  # |ki * integral| at most this (anti-windup), duty
    "speed_window": 1,  # control steps the wheel speed is measured over (counts / time)
}

# The link: which robot this is (frames for another robot id are refused).
LINK = {
    "robot_id": 0,  # u8, the byte every frame to or from this robot carries
}

# Motor driver.
DRIVER = {
    "mode": "simplified",  # "simplified" or "packetized" (Sabertooth serial modes)
    "address": 128,  # packetized-serial address (DIP switches 4-6)
    "baud": 9600,
}

# Hardware kill input: a GPIO that forces duty 0, independent of the PC (HAL's ``kill``).
KILL = {
    "kill_input": 1,  # 1: the board's HAL reads its kill pin (a cut wire kills); 0: none wired
}

# The sections a robot config file (JSON, ``robot.json`` on the board) may override.
SECTIONS = ("LIMITS", "WATCHDOG", "LOOP", "ROBOT", "PID", "DRIVER", "SAFETY", "KILL", "LINK")


def load(path):
    """The robot config file at ``path`` (JSON: {section: {key: value}}), or {} if absent.

    Read by main.py at boot and by the host tools; the bring-up commands write it. Unknown
    sections or keys raise KeyError when merged (``Firmware`` does that), so a typo stops the
    boot instead of being ignored.
    """
    import json

    try:
        with open(path) as f:
            data = json.load(f)
    except OSError:
        return {}
    for name in data:
        if name not in SECTIONS:
            raise KeyError("unknown section: " + name)
    return data


def merged(base, overrides):
    """A copy of dict ``base`` with ``overrides`` applied; unknown keys raise KeyError."""
    out = dict(base)
    for k in overrides:
        if k not in base:
            raise KeyError("unknown setting: " + k)
        out[k] = overrides[k]
    return out
