"""Bring-up of a new robot, step by step, over the same link the runtime uses.

Each step talks to the firmware with ``ARM``/``CMD_VEL``/``ESTOP`` (``runtime.CommandLink``),
reads its ``TELEM`` (encoder counts, wheel speeds, setpoints, state and fault) and ends with
``ESTOP``; results go into the robot config file (``robot_config``), which the firmware reads.
In the order a lab does them (docs/robot.md, "Bring-up"):

1. :func:`direction` (wheels off the ground): turn each wheel forward by hand with the motors
   off (the encoder's sign), then drive each wheel alone both ways at a low speed (the motor's
   sign, from the first counts, before the firmware's wiring-fault detector stops it);
2. :func:`teleop`: drive by keyboard with a dead-man key and low limits;
3. :func:`identify`: the motors' top speed and time constant, fitted to a run of steps;
4. :func:`step_test`: a wheel-speed step, its rise, overshoot and error, and suggested gains;
5. :func:`odometry`: wheel radius and wheel base from a straight run and a turn in place,
   measured by tape and protractor or by motion capture.

Units: m, s, rad; TELEM's mm/s and mrad/s are converted on arrival. A wheel command is the
body twist that drives that wheel alone: left at ``s`` is ``v = s/2, omega = -s/b``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from losavoid.robot import protocol
from losavoid.robot.runtime import CommandLink
from losavoid_fw import config as fw_config
from losavoid_fw import control as fw_control

SIDES = ("left", "right")


class BringupError(RuntimeError):
    """A bring-up step that cannot go on; one line saying what to check."""


@dataclass
class Sample:
    """One TELEM frame in SI units, stamped with the PC's clock (s)."""

    t: float
    ticks: tuple[int, int]
    speed: tuple[float, float]  # m/s, left and right, as the firmware measures them
    v_set: float  # m/s
    omega_set: float  # rad/s
    state: int
    fault: int


def _sample(t: float, m: protocol.Telem) -> Sample:
    return Sample(
        t,
        (m.ticks_left, m.ticks_right),
        (m.speed_left_mm_s / 1000.0, m.speed_right_mm_s / 1000.0),
        m.v_set_mm_s / 1000.0,
        m.omega_set_mrad_s / 1000.0,
        m.state,
        m.fault,
    )


def fault_name(code: int) -> str:
    try:
        return protocol.Fault(code).name
    except ValueError:
        return str(code)


@dataclass
class Session:
    """The PC's end: commands at ``rate`` Hz with time-to-live ``ttl`` s, TELEM collected.

    ``clock`` and ``sleep`` are the PC's (``time.monotonic``, ``time.sleep``), or a virtual
    robot's simulated time in tests.
    """

    link: CommandLink
    clock: Callable[[], float]
    sleep: Callable[[float], None]
    rate: float = 50.0
    ttl: float = 0.2
    samples: list[Sample] = field(default_factory=list)
    hooks: list[Callable[[], None]] = field(default_factory=list)  # called every tick

    def _tick(self) -> None:
        self.sleep(1.0 / self.rate)
        for hook in self.hooks:
            hook()
        t = self.clock()
        for frame in self.link.poll():
            if isinstance(frame.message, protocol.Telem):
                if not self.samples:  # continue after what the firmware accepted last: a
                    self.link.sender.resume_after(frame.message.last_seq)  # second command
                self.samples.append(_sample(t, frame.message))

    def latest(self) -> Sample:
        if not self.samples:
            raise BringupError("no telemetry from the firmware: check the link and its baud")
        return self.samples[-1]

    def idle(self, seconds: float) -> list[Sample]:
        """Heartbeats for ``seconds``; the TELEM that came meanwhile."""
        n = len(self.samples)
        end = self.clock() + seconds
        while self.clock() < end - 1e-9:
            self.link.heartbeat()
            self._tick()
        return self.samples[n:]

    def start(self, timeout: float = 3.0) -> None:
        """Wait for the first TELEM (heartbeats meanwhile)."""
        end = self.clock() + timeout
        while not self.samples and self.clock() < end:
            self.link.heartbeat()
            self._tick()
        self.latest()

    def arm(self, timeout: float = 1.0) -> None:
        """ARM and wait for the firmware to report ARMED (or say why it did not)."""
        end = self.clock() + timeout
        self.link.arm()
        while self.clock() < end:
            self._tick()
            if self.samples and self.samples[-1].state == protocol.State.ARMED:
                return
            self.link.arm()
        last = self.latest()
        raise BringupError(
            f"firmware not ARMED {timeout:g} s after ARM: it reports "
            f"{protocol.State(last.state).name} (fault {fault_name(last.fault)})"
        )

    def drive(self, v: float, omega: float, seconds: float) -> list[Sample]:
        """Command the body twist for ``seconds``; the TELEM that came meanwhile."""
        n = len(self.samples)
        end = self.clock() + seconds
        while self.clock() < end - 1e-9:
            self.link.cmd_vel(v, omega, self.ttl)
            self._tick()
            if self.samples and self.samples[-1].state != protocol.State.ARMED:
                break  # the firmware stopped (a fault, the kill input): no point going on
        return self.samples[n:]

    def stop(self, settle: float = 0.6) -> None:
        """Zero command, ESTOP, and heartbeats while the wheels come to rest."""
        if self.link.armed:
            self.link.cmd_vel(0.0, 0.0, self.ttl)
        self.link.estop()
        self.idle(settle)


def wheel_twist(side: str, speed: float, wheel_base: float) -> tuple[float, float]:
    """The body twist (m/s, rad/s) that drives one wheel at ``speed`` and the other not."""
    s = 1.0 if side == "right" else -1.0
    return 0.5 * speed, s * speed / wheel_base


# --- 1. direction ----------------------------------------------------------------------


@dataclass
class WheelDirection:
    """What the direction test found for one wheel, and the signs that fix it."""

    side: str
    hand_counts: int  # counts while turned forward by hand (TELEM, current encoder sign)
    motor_counts: tuple[int, int]  # first counts driving forward, then backward
    other_counts: tuple[int, int]  # the other wheel's counts meanwhile
    faults: tuple[str, str]  # the firmware's fault after each run ("NONE" if none)
    encoder_sign: int  # the sign the config must hold
    duty_sign: int
    encoder_wrong: bool
    duty_wrong: bool


@dataclass
class DirectionResult:
    wheels: list[WheelDirection]

    def changes(self) -> dict:
        """The robot config changes: {"ROBOT": {left_duty_sign: ..., ...}}."""
        robot = {}
        for w in self.wheels:
            robot[f"{w.side}_encoder_sign"] = w.encoder_sign
            robot[f"{w.side}_duty_sign"] = w.duty_sign
        return {"ROBOT": robot}

    def ok(self) -> bool:
        return not any(w.encoder_wrong or w.duty_wrong for w in self.wheels)


class Operator:
    """The person at the robot (the CLI asks on the terminal; tests stand in for them)."""

    def turn_wheel_forward(self, side: str) -> None:
        """Ask for ``side``'s wheel to be turned forward by hand; return when it was."""
        raise NotImplementedError

    def say(self, text: str) -> None:
        print(text, flush=True)


def _sign(x: float) -> int:
    return 1 if x > 0 else (-1 if x < 0 else 0)


def direction(
    session: Session,
    robot_cfg: dict,
    operator: Operator,
    speed: float = 0.15,
    seconds: float = 0.6,
    min_counts: int = 20,
) -> DirectionResult:
    """The direction test, wheels off the ground (module docstring, step 1).

    ``robot_cfg`` is the ROBOT section in force (its current signs). Raises BringupError
    when a wheel makes no counts, the wheels are swapped, or the two runs disagree.
    """
    session.start()
    base = robot_cfg["wheel_base"]
    found = []
    for side in SIDES:
        i = SIDES.index(side)
        operator.say(f"{side} wheel: motors off (DISARMED)")
        before = session.idle(0.1)[-1:] or [session.latest()]
        operator.turn_wheel_forward(side)
        after = session.idle(0.2)[-1:] or [session.latest()]
        hand = after[-1].ticks[i] - before[-1].ticks[i]
        if abs(hand) < min_counts:
            raise BringupError(
                f"{side} encoder: {hand} counts while the wheel was turned by hand (expected "
                f"some {robot_cfg['ticks_per_rev'] // 4} for a quarter turn): check its wiring "
                "and its power"
            )
        enc_fix = _sign(hand)  # +1: counts already grow forward
        motor, other, faults = [], [], []
        for d in (1, -1):
            session.arm()
            v, w = wheel_twist(side, d * speed, base)
            start = session.latest()
            run = session.drive(v, w, seconds)
            session.stop()
            first = _first_motion(start, run, i, min_counts)
            motor.append(first)
            moved_other = [s.ticks[1 - i] - start.ticks[1 - i] for s in run]
            other.append(max(moved_other, key=abs) if moved_other else 0)
            end = run[-1] if run else session.latest()
            faults.append(fault_name(end.fault) if end.state == protocol.State.FAULT else "NONE")
        if all(abs(m) < min_counts for m in motor):
            if any(abs(o) >= min_counts for o in other):
                raise BringupError(
                    f"{side} command turned the other wheel: motor outputs M1/M2 (or the "
                    "encoders) are swapped; M1 must be the left wheel"
                )
            raise BringupError(
                f"{side} motor: no counts when driven ({motor[0]}, {motor[1]}): check the "
                "motor's wiring, the driver's DIP switches, the battery and the kill input"
            )
        # physical direction of each run: counts times the encoder fix, against the command
        moved = [_sign(m * enc_fix) * d for m, d in zip(motor, (1, -1), strict=True)]
        if moved[0] != moved[1] or 0 in moved:
            raise BringupError(
                f"{side} motor: it turned the same way for both commands ({motor[0]}, "
                f"{motor[1]} counts): check the driver's mode and wiring"
            )
        duty_fix = moved[0]
        cur_enc = robot_cfg[f"{side}_encoder_sign"]
        cur_duty = robot_cfg[f"{side}_duty_sign"]
        found.append(
            WheelDirection(
                side,
                hand,
                (motor[0], motor[1]),
                (other[0], other[1]),
                (faults[0], faults[1]),
                cur_enc * enc_fix,
                cur_duty * duty_fix,
                enc_fix < 0,
                duty_fix < 0,
            )
        )
    return DirectionResult(found)


def _first_motion(start: Sample, run: list[Sample], i: int, min_counts: int) -> int:
    """The counts of the first sample that moved at least ``min_counts`` (else the largest)."""
    moves = [s.ticks[i] - start.ticks[i] for s in run]
    for m in moves:
        if abs(m) >= min_counts:
            return m
    return max(moves, key=abs) if moves else 0


# --- 2. teleop ---------------------------------------------------------------------------

TELEOP_KEYS = {
    "w": (1.0, 0.0),
    "s": (-1.0, 0.0),
    "a": (0.0, 1.0),
    "d": (0.0, -1.0),
    "q": (1.0, 1.0),
    "e": (1.0, -1.0),
}


@dataclass
class TeleopResult:
    ticks: int
    moving_ticks: int
    stopped_by: str  # "quit", "duration", or the firmware's state and fault
    max_speed_set: float  # m/s, the largest |v| sent


def teleop(
    session: Session,
    keys: Callable[[], str | None],
    max_speed: float = 0.2,
    max_turn: float = 1.0,
    deadman: float = 0.25,
    duration: float | None = None,
) -> TeleopResult:
    """Drive by keys (``TELEOP_KEYS``; space stops, x quits) with a dead-man.

    ``keys()`` returns the key pressed since the last call, or None. Motion goes on only while
    keys keep coming (a held key repeats): with none for ``deadman`` s the command is zero.
    The speeds are at most ``max_speed`` m/s and ``max_turn`` rad/s, and each command lives
    ``session.ttl`` s on the robot, so a PC that stops sending stops the robot.
    """
    if not (0 < max_speed <= 0.5 and 0 < max_turn <= 2.0):
        raise BringupError("teleop limits: --max-speed at most 0.5 m/s, --max-turn 2 rad/s")
    session.start()
    session.arm()
    last_key_t = -math.inf
    cmd = (0.0, 0.0)
    ticks = moving = 0
    top = 0.0
    t0 = session.clock()
    why = "duration"
    try:
        while duration is None or session.clock() - t0 < duration:
            k = keys()
            now = session.clock()
            if k == "x":
                why = "quit"
                break
            if k == " ":
                cmd, last_key_t = (0.0, 0.0), -math.inf
            elif k in TELEOP_KEYS:
                a, b = TELEOP_KEYS[k]
                cmd, last_key_t = (a * max_speed, b * max_turn), now
            v, w = cmd if now - last_key_t <= deadman else (0.0, 0.0)
            session.link.cmd_vel(v, w, session.ttl)
            session._tick()
            ticks += 1
            moving += v != 0.0 or w != 0.0
            top = max(top, abs(v))
            last = session.samples[-1] if session.samples else None
            if last is not None and last.state != protocol.State.ARMED:
                why = f"{protocol.State(last.state).name} (fault {fault_name(last.fault)})"
                break
    finally:
        session.stop()
    return TeleopResult(ticks, moving, why, top)


# --- 3. identify -------------------------------------------------------------------------


@dataclass
class MotorModel:
    """First-order wheel: ``tau dv/dt = top_speed * duty - v`` (m/s, s), per wheel.

    Measured on the virtual robot (tests/test_bringup.py): for time constants from 0.05 s
    up the top speed comes within 6 % and the time constant within 15 %. A faster motor (at
    0.03 s the time constant came out 130 % to 165 % high) needs a shorter
    ``telem_period_ms`` than the 20 ms default: the fit cannot resolve a lag under about
    2.5 TELEM intervals.
    """

    top_speed: tuple[float, float]
    tau: tuple[float, float]
    residual: tuple[float, float]  # RMS of the fit's one-sample prediction, m/s
    n: int
    sample_interval: float = 0.02  # s between TELEM frames

    def changes(self) -> dict:
        v = min(self.top_speed)
        return {"ROBOT": {"max_wheel_speed": round(0.9 * v, 3)}}


def reconstruct_duty(samples: list[Sample], robot: dict, pid: dict) -> np.ndarray:
    """The duties the firmware applied, recomputed with its own PID on the TELEM samples."""
    out = np.zeros((len(samples), 2))
    pids = [fw_control.WheelPid(pid), fw_control.WheelPid(pid)]
    prev_t = None
    for k, s in enumerate(samples):
        dt = s.t - prev_t if prev_t is not None else 0.0
        prev_t = s.t
        left, right = fw_control.mix(
            s.v_set, s.omega_set, robot["wheel_base"], robot["max_wheel_speed"]
        )
        if s.state != protocol.State.ARMED:
            for p in pids:
                p.reset()
            continue
        for i, sp in enumerate((left, right)):
            out[k, i] = pids[i].step(sp, s.speed[i], dt) if dt > 0 else 0.0
    return out


def fit_motor(samples: list[Sample], duty: np.ndarray) -> MotorModel:
    """Least squares of the exact step of ``tau dv/dt = V d - v`` between samples.

    Over a sample interval ``h`` with the duty held: ``v' = a v + (1 - a) V d``, ``a =
    exp(-h / tau)``; fitted as ``v' = a v + c d`` over the samples while driving.
    """
    t = np.array([s.t for s in samples])
    v = np.array([s.speed for s in samples])
    h = float(np.median(np.diff(t)))
    top, taus, res = [], [], []
    for i in range(2):
        keep = (np.abs(duty[:-1, i]) > 0.02) & (np.abs(np.diff(t) - h) < 0.25 * h)
        x = np.column_stack([v[:-1][keep, i], duty[:-1][keep, i]])
        y = v[1:][keep, i]
        if len(x) < 10:
            raise BringupError("identify: too few samples while driving (check the link)")
        (a, c), *_ = np.linalg.lstsq(x, y, rcond=None)
        if not 0.0 < a < 1.0:
            raise BringupError(f"identify: the {SIDES[i]} wheel does not behave like a motor")
        taus.append(float(-h / math.log(a)))
        top.append(float(c / (1.0 - a)))
        res.append(float(np.sqrt(np.mean((x @ np.array([a, c]) - y) ** 2))))
    return MotorModel((top[0], top[1]), (taus[0], taus[1]), (res[0], res[1]), len(samples), h)


def identify(
    session: Session,
    robot: dict,
    pid: dict,
    speeds: Iterable[float] = (0.2, 0.5, 0.15, 0.4, 0.0),
    hold: float = 0.8,
) -> tuple[MotorModel, list[Sample]]:
    """Steps of straight speed, wheels off the ground or on a clear floor; the fitted model."""
    session.start()
    session.arm()
    run: list[Sample] = []
    try:
        for v in speeds:
            run += session.drive(v, 0.0, hold)
    finally:
        session.stop()
    armed = [s for s in run if s.state == protocol.State.ARMED]
    if len(armed) < len(run):
        last = run[-1]
        raise BringupError(f"identify: the firmware stopped: fault {fault_name(last.fault)}")
    return fit_motor(armed, reconstruct_duty(armed, robot, pid)), run


# --- 4. step test ------------------------------------------------------------------------


@dataclass
class StepResult:
    """A wheel-speed step: its figures per wheel, and gains suggested from the motor model."""

    target: float  # m/s
    rise_time: tuple[float, float]  # s, 10 % to 90 % of the target
    overshoot: tuple[float, float]  # fraction of the target
    steady_error: tuple[float, float]  # m/s, mean over the last third
    samples: list[Sample]
    t_step: float
    suggested: dict

    def changes(self) -> dict:
        return {"PID": self.suggested}


def suggest_gains(top_speed: float, tau: float) -> dict:
    """Gains for a first-order wheel (top speed V m/s, time constant tau s).

    Feed-forward inverts the model (``ff = 1/V``, ``ff_accel = tau/V``); the PI places the
    error's poles at ``wn = 0.8/tau`` with damping 1.5: ``kp = (2 * 1.5 * wn * tau - 1)/V``,
    ``ki = wn^2 tau / V``. For V = 1 m/s, tau = 0.08 s: kp 1.4, ki 8 (config.py's 1.5 and 8).
    """
    wn = 0.8 / tau
    return {
        "ff": round(1.0 / top_speed, 3),
        "ff_accel": round(tau / top_speed, 4),
        "kp": round((3.0 * wn * tau - 1.0) / top_speed, 3),
        "ki": round(wn * wn * tau / top_speed, 3),
    }


def step_test(
    session: Session,
    model: MotorModel,
    target: float = 0.3,
    hold: float = 1.5,
) -> StepResult:
    """ARM, hold still, then a straight step to ``target`` m/s for ``hold`` s; the figures."""
    session.start()
    session.arm()
    try:
        session.drive(0.0, 0.0, 0.2)
        t_step = session.clock()
        run = session.drive(target, 0.0, hold)
    finally:
        session.stop()
    if not run or run[-1].state != protocol.State.ARMED:
        last = run[-1] if run else session.latest()
        raise BringupError(f"step test: the firmware stopped: fault {fault_name(last.fault)}")
    t = np.array([s.t for s in run]) - t_step
    rise, over, err = [], [], []
    for i in range(2):
        v = np.array([s.speed[i] for s in run])
        t10 = t[np.argmax(v >= 0.1 * target)] if (v >= 0.1 * target).any() else math.nan
        t90 = t[np.argmax(v >= 0.9 * target)] if (v >= 0.9 * target).any() else math.nan
        rise.append(float(t90 - t10))
        over.append(float(max(0.0, v.max() / target - 1.0)))
        err.append(float(np.mean(target - v[len(v) * 2 // 3 :])))
    suggested = suggest_gains(min(model.top_speed), max(model.tau))
    return StepResult(
        target, (rise[0], rise[1]), (over[0], over[1]), (err[0], err[1]), run, t_step, suggested
    )


def plot_step(result: StepResult, path) -> None:
    """Setpoint and both wheels' speeds against time, with the figures in the title."""
    import matplotlib.pyplot as plt

    from losavoid.viz.figures import save_figure

    t = np.array([s.t for s in result.samples]) - result.t_step
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t, [s.v_set for s in result.samples], "k--", label="setpoint v (limited)")
    for i, side in enumerate(SIDES):
        ax.plot(t, [s.speed[i] for s in result.samples], label=f"{side} wheel")
    ax.axhline(result.target, color="0.6", lw=0.8)
    ax.set_xlabel("time since the step (s)")
    ax.set_ylabel("wheel speed (m/s)")
    ax.set_title(
        f"step to {result.target:g} m/s: rise "
        f"{result.rise_time[0]:.3f}/{result.rise_time[1]:.3f} s, "
        f"overshoot {100 * max(result.overshoot):.1f} %",
        fontsize=9,
    )
    ax.legend(fontsize=8)
    save_figure(fig, path)
    plt.close(fig)


# --- 5. odometry -------------------------------------------------------------------------


@dataclass
class OdometryResult:
    """Wheel radius and base from a straight run and a turn (m), and what they came from."""

    wheel_radius: float
    wheel_base: float
    odom_distance: float  # m, by the encoders and the old radius
    measured_distance: float  # m
    odom_angle: float  # rad, by the encoders and the old radius and base
    measured_angle: float  # rad

    def changes(self) -> dict:
        return {
            "ROBOT": {
                "wheel_radius": round(self.wheel_radius, 5),
                "wheel_base": round(self.wheel_base, 5),
            }
        }


def _travel(a: Sample, b: Sample, m_per_tick: float) -> tuple[float, float]:
    return ((b.ticks[0] - a.ticks[0]) * m_per_tick, (b.ticks[1] - a.ticks[1]) * m_per_tick)


def odometry(
    session: Session,
    robot: dict,
    measure_distance: Callable[[], float],
    measure_angle: Callable[[], float],
    distance: float = 1.0,
    turns: float = 1.0,
    speed: float = 0.2,
    turn_rate: float = 1.0,
) -> OdometryResult:
    """Drive ``distance`` m straight and turn ``turns`` times in place (by the encoders).

    ``measure_distance()`` returns the straight run's length as measured (tape, or the
    motion capture's start and end poses), ``measure_angle()`` the turn's angle (rad, CCW
    positive, whole turns counted). The radius scales by measured / encoder distance; the
    base is then set so that the encoders' turn angle matches the measured one.
    """
    m_per_tick = 2.0 * math.pi * robot["wheel_radius"] / robot["ticks_per_rev"]
    session.start()
    session.arm()
    try:
        a = session.latest()
        session.drive(speed, 0.0, distance / speed)
        session.drive(0.0, 0.0, 0.5)
        b = session.latest()
    finally:
        session.stop()
    d = measure_distance()
    dl, dr = _travel(a, b, m_per_tick)
    odom_d = 0.5 * (dl + dr)
    if not odom_d > 0.1 * distance or not d > 0:
        raise BringupError(f"odometry: the straight run measured {odom_d:.3f} m by the encoders")
    radius = robot["wheel_radius"] * d / odom_d
    session.arm()
    try:
        a = session.latest()
        session.drive(0.0, turn_rate, 2.0 * math.pi * turns / turn_rate)
        session.drive(0.0, 0.0, 0.5)
        b = session.latest()
    finally:
        session.stop()
    theta = measure_angle()
    dl, dr = _travel(a, b, m_per_tick * radius / robot["wheel_radius"])
    if not abs(theta) > 0.5:
        raise BringupError(f"odometry: the turn measured {theta:.3f} rad")
    base = (dr - dl) / theta  # theta = (dr - dl) / b with the new radius
    odom_theta = (dr - dl) / robot["wheel_base"]
    return OdometryResult(radius, base, odom_d, d, odom_theta, theta)


def defaults() -> dict:
    """The firmware's settings in force when no robot config file exists (config.py)."""
    return {name: dict(getattr(fw_config, name)) for name in fw_config.SECTIONS}
