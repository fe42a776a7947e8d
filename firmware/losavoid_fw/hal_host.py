"""Host HAL (CPython only): pseudo-terminal link, simulated Sabertooth and DC motors, clocks.

Not copied to a board. The virtual robot and the tests run the firmware core on it.
"""

import contextlib
import math
import os
import time
import tty

from . import sabertooth


class FakeClock:
    """A clock the caller moves: ``now_ms`` is an int, ``advance(ms)``."""

    def __init__(self, start_ms=0):
        self.now_ms = start_ms

    def __call__(self):
        return self.now_ms

    def advance(self, ms):
        self.now_ms += ms


class MonotonicClock:
    """Milliseconds since construction on ``time.monotonic`` (does not wrap)."""

    def __init__(self):
        self._t0 = time.monotonic()

    def __call__(self):
        return int((time.monotonic() - self._t0) * 1000.0)


class PtyLink:
    """The firmware's side of a pseudo-terminal: the PC side opens ``slave_path``.

    The slave end is kept open here as well (raw mode), so a PC program that closes or dies does
    not hang the terminal up; writes that do not fit are dropped (``write`` returns False).
    """

    def __init__(self):
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        tty.setraw(self.master)
        os.set_blocking(self.master, False)
        self.slave_path = os.ttyname(self._slave)
        self.dropped = 0

    def read(self):
        try:
            return os.read(self.master, 4096)
        except (BlockingIOError, InterruptedError):
            return None
        except OSError:  # EIO: no reader on the other side right now
            return None

    def write(self, data):
        try:
            n = os.write(self.master, data)
        except (BlockingIOError, InterruptedError, OSError):
            n = 0
        if n != len(data):
            self.dropped += 1
            return False
        return True

    def close(self):
        for fd in (self.master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)


class MemoryLink:
    """An in-memory link for tests: ``inbox`` bytes to the firmware, ``outbox`` from it."""

    def __init__(self):
        self.inbox = bytearray()
        self.outbox = bytearray()

    def read(self):
        data = bytes(self.inbox)
        self.inbox.clear()
        return data

    def write(self, data):
        self.outbox.extend(data)
        return True


class SimSabertooth:
    """Decodes the firmware's driver bytes into duties, as the Sabertooth 2x12 would.

    Packetized mode honours the serial timeout (command 14): with no valid packet for that long
    the motors stop, whatever the firmware does. Simplified mode has no timeout.
    """

    def __init__(self, mode="simplified", address=128, clock=None):
        self.mode = mode
        self.address = address
        self.clock = clock
        self.duty = [0.0, 0.0]
        self.timeout_ms = 0
        self.last_packet = 0
        self.timed_out = False
        self.bad_packets = 0
        self.autobauded = False  # packetized: packets count only after the 0xAA byte
        self._buf = bytearray()

    def write(self, data):
        now = self.clock() if self.clock is not None else 0
        if self.mode == "simplified":
            for b in data:
                if b == 0:
                    self.duty = [0.0, 0.0]
                elif b < 128:
                    self.duty[0] = (b - 64) / 63.0
                else:
                    self.duty[1] = (b - 192) / (64.0 if b < 192 else 63.0)
            return True
        self._buf.extend(data)
        while self._buf:
            if self._buf[0] == sabertooth.AUTOBAUD:
                del self._buf[0]
                self.autobauded = True
                continue
            if len(self._buf) < 4:
                break
            if self._buf[0] < 128 or not self.autobauded:
                del self._buf[0]
                self.bad_packets += 1
                continue
            a, c, d, s = self._buf[0], self._buf[1], self._buf[2], self._buf[3]
            del self._buf[:4]
            if (a + c + d) & 0x7F != s or a != self.address or d > 127:
                self.bad_packets += 1
                continue
            self.last_packet = now
            self.timed_out = False
            if c == sabertooth.SERIAL_TIMEOUT:
                self.timeout_ms = 100 * d
            elif c in (sabertooth.M1_FORWARD, sabertooth.M1_BACKWARD):
                self.duty[0] = d / 127.0 * (1 if c == sabertooth.M1_FORWARD else -1)
            elif c in (sabertooth.M2_FORWARD, sabertooth.M2_BACKWARD):
                self.duty[1] = d / 127.0 * (1 if c == sabertooth.M2_FORWARD else -1)
        return True

    def output(self):
        """Duties (left, right) now applied to the motors."""
        if (
            self.mode == "packetized"
            and self.timeout_ms
            and self.clock is not None
            and self.clock() - self.last_packet >= self.timeout_ms
        ):
            self.timed_out = True
            self.duty = [0.0, 0.0]
        return (self.duty[0], self.duty[1])


class DcMotorWheel:
    """A wheel on a DC motor, first-order model: ``tau dv/dt = v_free * duty - v``.

    ``v_free`` (m/s) is the rim speed at full duty and no load; ``tau`` (s) the mechanical time
    constant J R / (Kt Ke + b R), armature inductance neglected. Integrated exactly per step.
    ``position`` is the rim distance travelled (m).
    """

    def __init__(self, v_free=1.0, tau=0.08):
        self.v_free = v_free
        self.tau = tau
        self.v = 0.0
        self.position = 0.0

    def step(self, duty, dt):
        target = self.v_free * min(1.0, max(-1.0, duty))
        a = math.exp(-dt / self.tau)
        v0 = self.v
        self.v = target + (v0 - target) * a
        # exact distance over the step of the exponential approach
        self.position += target * dt + (v0 - target) * self.tau * (1.0 - a)
        return self.v


class SimEncoders:
    """Quadrature counts of two simulated wheels: ``read() -> (left, right)`` ticks.

    ``signs`` (left, right): +1 where the count grows as the motor turns in its positive sense
    (the sense a positive duty turns it), -1 for an encoder wired the other way.
    """

    def __init__(self, left, right, m_per_tick, signs=(1, 1)):
        self.left = left
        self.right = right
        self.m_per_tick = m_per_tick
        self.signs = signs

    def read(self):
        return (
            int(math.floor(self.signs[0] * self.left.position / self.m_per_tick)),
            int(math.floor(self.signs[1] * self.right.position / self.m_per_tick)),
        )


class KillInput:
    """The hardware kill input: ``pressed`` is the switch (True: kill); ``active()`` reads it."""

    def __init__(self):
        self.pressed = False

    def active(self):
        return self.pressed


class NullWdt:
    """Stands in for the board watchdog; counts feeds."""

    def __init__(self):
        self.feeds = 0

    def feed(self):
        self.feeds += 1


class HostHal:
    """The HAL bundle ``core.Loop`` expects, with simulated motors: the reference HAL.

    ``step_plant(dt)`` moves the simulated wheels by ``dt`` (s) under the driver's duties.
    ``wiring`` is how the simulated robot is really wired, per wheel: ``left_motor`` (+1 if a
    positive duty rolls the wheel forward, -1 for a motor mounted the other way or its leads
    swapped) and ``left_encoder`` (+1 if the count grows as the motor turns with a positive
    duty, -1 for swapped A/B channels), likewise ``right_*``. By default it is what the robot
    config says (a robot configured right): motor = duty sign, encoder = duty sign * encoder
    sign.
    """

    def __init__(
        self,
        link,
        robot_cfg,
        mode="simplified",
        clock=None,
        v_free=None,
        tau=0.08,
        wiring=None,
    ):
        self.link = link
        self.clock = clock
        self.driver_port = SimSabertooth(mode, clock=clock)
        v_free = robot_cfg["max_wheel_speed"] if v_free is None else v_free
        self.left = DcMotorWheel(v_free, tau)
        self.right = DcMotorWheel(v_free, tau)
        self.wiring = dict(wiring) if wiring is not None else configured_wiring(robot_cfg)
        m_per_tick = 2.0 * math.pi * robot_cfg["wheel_radius"] / robot_cfg["ticks_per_rev"]
        w = self.wiring
        self.encoders = SimEncoders(
            self.left, self.right, m_per_tick, (w["left_encoder"], w["right_encoder"])
        )
        self.kill = KillInput()
        self.wdt = NullWdt()

    def step_plant(self, dt):
        """Advance the motors by ``dt`` (s); return forward rim speeds (left, right), m/s.

        The motors work in their own turning sense; a motor mounted the other way (wiring -1)
        moves the robot backwards for a positive duty.
        """
        dl, dr = self.driver_port.output()
        self.left.step(dl, dt)
        self.right.step(dr, dt)
        w = self.wiring
        return w["left_motor"] * self.left.v, w["right_motor"] * self.right.v


def configured_wiring(robot_cfg):
    """The wiring a robot config describes (HostHal's ``wiring``): what makes it right."""
    out = {}
    for side in ("left", "right"):
        duty = robot_cfg[side + "_duty_sign"]
        out[side + "_motor"] = duty
        out[side + "_encoder"] = duty * robot_cfg[side + "_encoder_sign"]
    return out
