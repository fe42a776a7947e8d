"""The firmware core: state machine, two-stage watchdog, limits, PID; nothing board-specific.

States: DISARMED (boot) -> ARMED on a valid ARM; ARMED -> ESTOP on ESTOP (latched); ARMED ->
FAULT when no valid frame arrived for ``fault_timeout_ms`` (latched). ARM leaves ESTOP and
FAULT. Only ARMED follows CMD_VEL; in any other state it is ignored.

ESTOP is a controlled stop (stop category 1): the setpoint ramps to zero under the
deceleration limits and the wheel PID brakes to rest, as after a timeout, then duty 0 and
latched. FAULT cuts the duty to 0 at once (by then stage 1 has stopped the wheels).

Watchdog (times on the firmware's clock, stamped on receipt, never the sender's t_ms):

1. a CMD_VEL holds for its ttl (``cmd_timeout_ms`` when the ttl is 0, at most ``max_ttl_ms``);
   after that the twist ramps to zero under the deceleration limits, the wheel PID brakes to
   rest (``rest_speed_mm_s``, at most ``rest_max_ms``), then the motors are stopped (duty 0);
2. no valid frame of any kind for ``fault_timeout_ms`` while ARMED: FAULT, duty 0 at once.

Faults (TELEM fault codes; each latches FAULT with duty 0 at once, ARM clears it):

1. link silence (stage 2 above);
2. driver: a duty that is not a finite number (never sent: the motors get duty 0);
3. tracking: a wheel far from its setpoint, or running away from its duty, for the set time
   (``config.SAFETY``): an encoder or a motor wired backwards, a stalled or slipping wheel;
4. kill: the hardware kill input (``hal.kill``) is active; ARM is refused while it is;
5. non-finite setpoint: a twist or wheel setpoint that is not a finite number.

Wheel signs (``config.ROBOT``): the encoder sign turns counts into forward distance, the duty
sign turns a forward duty into the motor's; ``losavoid bringup direction`` measures both.

Time is an integer ms count that does not wrap (the board loop accumulates ``ticks_diff``).

Session (the receive path, docs/robot.md "Wire format"): at boot the firmware draws a random
nonce, its session; every frame it sends carries it and every frame it accepts must carry it,
so frames recorded before a reboot are refused. Only frames to this robot, from the PC, under
this session, with a counter above the last accepted one and a valid tag are acted on, and only
those count as link activity (``last_valid``): an echoed TELEM never feeds the watchdog.
"""

from . import codec, config, control, sabertooth

DISARMED = 0
ARMED = 1
ESTOP = 2
FAULT = 3
FAULT_NONE = 0
FAULT_LINK = 1
FAULT_DRIVER = 2
FAULT_TRACKING = 3
FAULT_KILL = 4
FAULT_NONFINITE = 5
STATE_NAMES = ("DISARMED", "ARMED", "ESTOP", "FAULT")
FAULT_NAMES = ("NONE", "LINK_SILENCE", "DRIVER", "TRACKING", "KILL_INPUT", "NONFINITE")


def finite(x):
    """True unless ``x`` is NaN or infinite (MicroPython and CPython alike)."""
    return x - x == 0.0


class Firmware:
    """One robot's firmware state. Feed it bytes and encoder counts; it returns duties."""

    def __init__(
        self,
        key=None,
        limits=None,
        watchdog=None,
        robot=None,
        pid=None,
        loop=None,
        robot_id=None,
        session=None,
        safety=None,
    ):
        self.limits = config.merged(config.LIMITS, limits or {})
        self.watchdog = config.merged(config.WATCHDOG, watchdog or {})
        self.robot = config.merged(config.ROBOT, robot or {})
        self.pid_cfg = config.merged(config.PID, pid or {})
        self.loop = config.merged(config.LOOP, loop or {})
        self.safety = config.merged(config.SAFETY, safety or {})
        self.key = key
        self.robot_id = config.LINK["robot_id"] if robot_id is None else robot_id
        self.session = session if session else codec.random_nonce()
        self.rx = codec.Receiver(key, self.robot_id, self.session, True)
        self.mac = codec.link_mac(key, False, self.robot_id)  # signs what this end sends
        self.tx_seq = 1
        self.armed_by = 0  # the PC's run nonce from the last accepted ARM
        self.lin, self.ang = control.limiter_pair(self.limits)
        self.pid_left = control.WheelPid(self.pid_cfg)
        self.pid_right = control.WheelPid(self.pid_cfg)
        r = self.robot
        self.m_per_tick = 2.0 * 3.141592653589793 * r["wheel_radius"] / r["ticks_per_rev"]
        self.state = DISARMED
        self.fault = FAULT_NONE
        self.target_v = 0.0
        self.target_w = 0.0
        self.cmd_deadline = 0
        self.last_valid = 0
        self.last_control = None
        self.ticks = (0, 0)
        self.history = []
        self.speed = [0.0, 0.0]
        self.duty = (0.0, 0.0)
        self.rest_since = None
        self.stopped = True  # wheels brought to rest and duty 0 (no stop in progress)
        self.live = False  # following a live CMD_VEL (else stopping or stopped)
        self.ignored = 0  # CMD_VEL frames that arrived while not ARMED
        self.killed = False  # the hardware kill input, as last reported by the loop
        self.pid_duty = (0.0, 0.0)  # the PID's duties (forward sense) of the last step
        self._det = []  # (ms, left, right) counts of recent steps, for the detector
        self._far_since = [None, None]
        self._wrong_since = [None, None]
        self._sign_since = [None, None]
        self._brake_from = (0.0, 0.0)

    @classmethod
    def from_config(cls, cfg, key=None, robot_id=None, session=None):
        """A Firmware from a robot config dict (``config.load``: {section: {key: value}})."""
        if robot_id is None:
            robot_id = config.merged(config.LINK, cfg.get("LINK", {}))["robot_id"]
        return cls(
            key=key,
            robot_id=robot_id,
            session=session,
            limits=cfg.get("LIMITS"),
            watchdog=cfg.get("WATCHDOG"),
            robot=cfg.get("ROBOT"),
            pid=cfg.get("PID"),
            loop=cfg.get("LOOP"),
            safety=cfg.get("SAFETY"),
        )

    # --- frames in -------------------------------------------------------------------------
    def feed(self, data, now_ms):
        """Consume link bytes received at ``now_ms``; act on every accepted frame."""
        for kind, values, _seq, _t, _session in self.rx.feed(data):
            self.handle(kind, values, now_ms)

    def handle(self, kind, values, now_ms):
        """Act on one accepted frame."""
        self.last_valid = now_ms
        if kind == codec.ARM:
            self.armed_by = values[0]
            self._zero()
            if self.killed:  # refused while the kill input is active
                self.state = FAULT
                self.fault = FAULT_KILL
                return
            self.state = ARMED
            self.fault = FAULT_NONE
        elif kind == codec.ESTOP:
            # a controlled stop: from the current setpoint, ramp and brake to rest, then duty 0
            if self.state == ESTOP:
                return  # a repeated ESTOP: the stop already under way goes on
            moving = self.state == ARMED and not self.stopped
            self.target_v = 0.0
            self.target_w = 0.0
            self.cmd_deadline = 0
            self.state = ESTOP
            if not moving:
                self._zero()
        elif kind == codec.CMD_VEL:
            if self.state != ARMED:
                self.ignored += 1
                return
            v_mm, w_mrad, ttl = values
            wd = self.watchdog
            ttl = wd["cmd_timeout_ms"] if ttl == 0 else min(ttl, wd["max_ttl_ms"])
            v = v_mm / 1000.0
            w = w_mrad / 1000.0
            if not (finite(v) and finite(w)):
                self.trip(FAULT_NONFINITE)
                return
            self.target_v = v
            self.target_w = w
            self.cmd_deadline = now_ms + ttl
        # HEARTBEAT: only refreshes last_valid (TELEM and IMU never pass the receiver here)

    def new_session(self):
        """Start a new session (new nonce, fresh replay state) and stop: the PC's frames of the
        old session are refused from now on. Called when the send counter would wrap."""
        self.session = codec.random_nonce()
        self.rx.reset(self.session)
        self.tx_seq = 1
        self._zero()
        self.state = DISARMED

    def _zero(self):
        self.target_v = 0.0
        self.target_w = 0.0
        self.cmd_deadline = 0
        self.lin.reset()
        self.ang.reset()
        self.pid_left.reset()
        self.pid_right.reset()
        self.duty = (0.0, 0.0)
        self.pid_duty = (0.0, 0.0)
        self.rest_since = None
        self.stopped = True
        self._far_since = [None, None]
        self._wrong_since = [None, None]
        self._sign_since = [None, None]

    def trip(self, code):
        """Latch FAULT with ``code`` (FAULT_*): duty 0 at once, setpoints cleared."""
        self._zero()
        self.state = FAULT
        self.fault = code

    def set_kill(self, active):
        """The hardware kill input's level (True: kill). Returns True if it just tripped FAULT."""
        self.killed = bool(active)
        if self.killed and not (self.state == FAULT and self.fault == FAULT_KILL):
            self.trip(FAULT_KILL)
            return True
        return False

    # --- control step ----------------------------------------------------------------------
    def command_live(self, now_ms):
        """True while the last CMD_VEL's ttl has not run out."""
        return now_ms < self.cmd_deadline

    def update(self, now_ms, ticks_left, ticks_right):
        """One control step at ``now_ms`` with the encoder counts; return duties (left, right)."""
        r = self.robot
        tl = ticks_left * r["left_encoder_sign"]
        tr = ticks_right * r["right_encoder_sign"]
        if self.last_control is None:
            self.last_control = now_ms
            self.ticks = (tl, tr)
            self.history = [(now_ms, tl, tr)]
            self._det = [(now_ms, tl, tr)]
            return self.duty
        dt = (now_ms - self.last_control) / 1000.0
        if dt <= 0.0:
            return self.duty
        # wheel speed: counts over the last speed_window control steps (exactly 0 once a wheel
        # has made no count for that long)
        h = self.history
        h.append((now_ms, tl, tr))
        if len(h) > self.pid_cfg["speed_window"] + 1:
            h.pop(0)
        t0, l0, r0 = h[0]
        span = (now_ms - t0) / 1000.0
        self.speed[0] = (tl - l0) * self.m_per_tick / span
        self.speed[1] = (tr - r0) * self.m_per_tick / span
        self.ticks = (tl, tr)
        self.last_control = now_ms
        self._det.append((now_ms, tl, tr))
        k = max(1, self.safety["detect_window_ms"] // max(1, self.loop["control_period_ms"]))
        if len(self._det) > 2 * k + 1:
            self._det.pop(0)
        if self.state == ARMED and now_ms - self.last_valid >= self.watchdog["fault_timeout_ms"]:
            self.trip(FAULT_LINK)
        elif self.killed and self.state != FAULT:
            self.trip(FAULT_KILL)
        if self.state == FAULT or self.state == DISARMED or (self.state == ESTOP and self.stopped):
            self.duty = (0.0, 0.0)
            return self.duty
        self.live = self.state == ARMED and self.command_live(now_ms)
        if self.live:
            self.rest_since = None
            self.stopped = False
            v = self.lin.step(self.target_v, dt)
            w = self.ang.step(self.target_w, dt)
        else:
            v = self.lin.stop(dt)
            w = self.ang.stop(dt)
            if v == 0.0 and w == 0.0:
                # ramp done: the PID brakes on a zero setpoint until both wheels are at rest
                # (or for rest_max_ms), then full stop: duty 0, nothing held by the PID
                if self.rest_since is None:
                    self.rest_since = now_ms
                    self.pid_left.integral = 0.0  # brake on the error alone
                    self.pid_right.integral = 0.0
                    self._brake_from = (abs(self.pid_duty[0]), abs(self.pid_duty[1]))
                wd = self.watchdog
                rest = wd["rest_speed_mm_s"] / 1000.0
                still = abs(self.speed[0]) < rest and abs(self.speed[1]) < rest
                if still or now_ms - self.rest_since >= wd["rest_max_ms"]:
                    self.pid_left.reset()
                    self.pid_right.reset()
                    self.stopped = True
                    self.duty = (0.0, 0.0)
                    return self.duty
        left, right = control.mix(v, w, r["wheel_base"], r["max_wheel_speed"])
        if not (finite(left) and finite(right)):
            self.trip(FAULT_NONFINITE)
            return self.duty
        if self._detect(now_ms, (left, right)):
            return self.duty
        dl = self.pid_left.step(left, self.speed[0], dt)
        dr = self.pid_right.step(right, self.speed[1], dt)
        if not self.live:  # stopping: brake, never drive a wheel the other way
            dl = control.no_reverse(dl, left, self.speed[0])
            dr = control.no_reverse(dr, right, self.speed[1])
            if self.rest_since is not None:  # after the ramp: a bound falling to 0
                left_ms = self.watchdog["rest_max_ms"] - (now_ms - self.rest_since)
                f = max(0.0, left_ms / max(1, self.watchdog["rest_max_ms"]))
                dl = control.bounded(dl, f * self._brake_from[0])
                dr = control.bounded(dr, f * self._brake_from[1])
        if not (finite(dl) and finite(dr)):
            self.trip(FAULT_DRIVER)
            return self.duty
        self.pid_duty = (dl, dr)
        self.duty = (dl * r["left_duty_sign"], dr * r["right_duty_sign"])
        return self.duty

    def _detect(self, now_ms, setpoints):
        """The wiring-fault detector (module docstring, fault 3). True if it tripped."""
        sf = self.safety
        h = self._det
        k = (len(h) - 1) // 2
        for i in (0, 1):
            e = setpoints[i] - self.speed[i]
            if abs(e) * 1000.0 > sf["track_error_mm_s"]:
                if self._far_since[i] is None:
                    self._far_since[i] = now_ms
                if now_ms - self._far_since[i] >= sf["track_time_ms"]:
                    self.trip(FAULT_TRACKING)
                    return True
            else:
                self._far_since[i] = None
            d = self.pid_duty[i]
            sign = 1 if d > 0.0 else (-1 if d < 0.0 else 0)
            since = self._sign_since[i]
            if since is None or since[0] != sign:
                self._sign_since[i] = (sign, now_ms)
                self._wrong_since[i] = None
                continue
            if k < 1 or now_ms - since[1] < 2 * sf["detect_window_ms"]:
                continue
            t0, t1, t2 = h[-1 - 2 * k][0], h[-1 - k][0], h[-1][0]
            x0, x1, x2 = h[-1 - 2 * k][1 + i], h[-1 - k][1 + i], h[-1][1 + i]
            s_before = (x1 - x0) * self.m_per_tick / ((t1 - t0) / 1000.0)
            s_now = (x2 - x1) * self.m_per_tick / ((t2 - t1) / 1000.0)
            growth = (abs(s_now) - abs(s_before)) * 1000.0
            against = s_now * d < 0.0 and abs(d) >= sf["wrong_way_duty"]
            if against and growth > sf["wrong_way_mm_s"]:
                if self._wrong_since[i] is None:
                    self._wrong_since[i] = now_ms
                if now_ms - self._wrong_since[i] >= sf["wrong_way_time_ms"]:
                    self.trip(FAULT_TRACKING)
                    return True
            else:
                self._wrong_since[i] = None
        return False

    # --- frames out ------------------------------------------------------------------------
    def telem_values(self):
        """TELEM payload values (the wire format's field order)."""

        def i16(x):
            return max(-32768, min(32767, int(round(x))))

        def i32(n):  # encoder counts wrap (after 2^31 counts, some 470 km here)
            return (n + 0x80000000) % 0x100000000 - 0x80000000

        counts = [c & 0xFFFF for c in self.rx.counts]
        last = self.rx.last_seq if self.rx.last_seq is not None else 0
        head = (
            i32(self.ticks[0]),
            i32(self.ticks[1]),
            i16(self.speed[0] * 1000.0),
            i16(self.speed[1] * 1000.0),
            i16(self.lin.v * 1000.0),
            i16(self.ang.v * 1000.0),
            self.state,
            self.fault,
            last,
            self.armed_by,
        )
        return head + tuple(counts)

    def _frame(self, kind, values, now_ms):
        if self.tx_seq > codec.SEQ_MAX:
            self.new_session()
        data = codec.encode(
            kind, values, self.tx_seq, now_ms, self.mac, self.robot_id, self.session, True
        )
        self.tx_seq += 1
        return data

    def telem(self, now_ms):
        """One TELEM frame (wire bytes), signed if a key is set."""
        return self._frame(codec.TELEM, self.telem_values(), now_ms)

    def imu(self, now_ms, sample):
        """One IMU frame from ``sample`` = (t_ms board clock, gyro_z rad/s CCW +, accel_x,
        accel_y m/s^2), as the HAL's ``read_imu()`` returns it."""
        t_ms, gz, ax, ay = sample

        def clamp(x, lo, hi):
            return max(lo, min(hi, int(round(x))))

        values = (
            int(t_ms) & 0xFFFFFFFF,
            clamp(gz * 1e6, -(2**31), 2**31 - 1),
            clamp(ax * 1000.0, -32768, 32767),
            clamp(ay * 1000.0, -32768, 32767),
        )
        return self._frame(codec.IMU, values, now_ms)


class Loop:
    """Glue between a Firmware and a board: call :meth:`poll` as often as possible.

    ``hal`` provides ``link`` (``read() -> bytes or None``, ``write(bytes) -> bool``),
    ``encoders`` (``read() -> (left, right)`` int counts), ``driver_port`` (``write(bytes)``),
    ``wdt`` (``feed()``) and ``kill`` (``active() -> bool``, or None on a board without a kill
    input); optionally ``read_imu()``: None (no IMU) or (t_ms board clock, gyro_z rad/s CCW +,
    accel_x, accel_y m/s^2), sent as an IMU frame after every TELEM. docs/robot.md "Porting to
    another board" and ``hal_check`` say it in full.
    """

    def __init__(self, fw, hal, driver=None):
        self.fw = fw
        self.hal = hal
        self.driver = driver if driver is not None else sabertooth.Simplified()
        self.next_control = None
        self.next_telem = None
        self.telem_dropped = 0
        self.read_imu = getattr(hal, "read_imu", None)
        hal.driver_port.write(self.driver.start())

    def poll(self, now_ms):
        """Read the link, run the control step and send TELEM when due, feed the watchdog."""
        fw = self.fw
        kill = getattr(self.hal, "kill", None)
        if kill is not None and fw.set_kill(kill.active()):
            self.hal.driver_port.write(self.driver.stop())  # now, not at the next step
        data = self.hal.link.read()
        if data:
            fw.feed(data, now_ms)
        if self.next_control is None:
            self.next_control = now_ms
            self.next_telem = now_ms
        if now_ms >= self.next_control:
            left, right = self.hal.encoders.read()
            dl, dr = fw.update(now_ms, left, right)
            if dl == 0.0 and dr == 0.0 and fw.state != ARMED:
                self.hal.driver_port.write(self.driver.stop())
            else:
                self.hal.driver_port.write(self.driver.drive(dl, dr))
            period = fw.loop["control_period_ms"]
            self.next_control += period
            if self.next_control <= now_ms:  # overrun: skip, do not burst
                self.next_control = now_ms + period
        if now_ms >= self.next_telem:
            if not self.hal.link.write(fw.telem(now_ms)):
                self.telem_dropped += 1
            sample = self.read_imu() if self.read_imu is not None else None
            if sample is not None and not self.hal.link.write(fw.imu(now_ms, sample)):
                self.telem_dropped += 1
            period = fw.loop["telem_period_ms"]
            self.next_telem += period
            if self.next_telem <= now_ms:
                self.next_telem = now_ms + period
        self.hal.wdt.feed()
