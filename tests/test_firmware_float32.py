"""The firmware core in single precision (as on the RP2040) against the double run.

Two comparisons, over seeded aggressive scripts (twist steps, reversals, ttl lapses, e-stops)
and a 20 s cruise:

* open loop: a float32 core shadows the double one, fed the very same link bytes and encoder
  counts at the same milliseconds. Its duties stay within 5e-5 of the double core's (a driver
  step is 1/63), its twist setpoint within 1e-5 (m/s, rad/s), its wheel speeds within
  1e-6 m/s; states and faults are
  identical, and a driver byte differs only by one step and only where the double duty sits
  within that bound of a rounding tie (half a driver step);
* closed loop: each core drives its own simulated motors; states and faults identical and the
  wheels' travel within 1 mm after 20 s (one encoder tick of difference feeds back, so the
  duties then differ by what one tick makes the PID do, not by rounding).

Measured largest differences are printed (``pytest -s``) and quoted in docs/robot.md.
"""

import numpy as np
import pytest

import fw_float32
from fw_rig import KEY, Rig, core_floats
from losavoid.robot import protocol as proto
from losavoid_fw import hal_host
from test_firmware_safety import _aggressive

BOUNDS = np.array([5e-5, 5e-5, 1e-5, 1e-5, 1e-6, 1e-6])
NAMES = ("duty_left", "duty_right", "v_set", "omega_set", "speed_left", "speed_right")
SCRIPTS = ["aggressive-0", "aggressive-1", "aggressive-2", "cruise"]


@pytest.fixture(scope="module")
def fw32():
    return fw_float32.load()


def test_the_harness_really_rounds_every_operation(fw32):
    assert fw32.config.LIMITS["linear.x.max_velocity"] == float(np.float32(0.8)) != 0.8
    lim = fw32.control.AxisLimiter(-1.0, 1.0, 1.5, 3.0, 30.0)
    lim.step(0.1, 0.01)
    assert lim.v == float(np.float32(lim.v))  # every result is a float32 value
    assert fw_float32.f32(1e39) == float("inf")  # overflow as on the board


class Shadow:
    """A float32 core fed exactly what the rig's double core read, at the same times."""

    def __init__(self, rig, fw32):
        self.fw = fw32.core.Firmware(key=KEY, session=rig.fw.session)
        self.port = hal_host.SimSabertooth("simplified")
        self.bytes_primary, self.bytes_shadow, self.duties_primary = [], [], []
        self.trace, self.states = [], []
        self._data, self._counts = None, (0, 0)
        hal = rig.hal
        link_read, enc_read, port_write = hal.link.read, hal.encoders.read, hal.driver_port.write

        def read():
            self._data = link_read()
            return self._data

        def counts():
            self._counts = enc_read()
            return self._counts

        def write(data):
            self.bytes_primary.append(bytes(data))
            self.duties_primary.append(rig.fw.duty)
            return port_write(data)

        hal.link.read, hal.encoders.read, hal.driver_port.write = read, counts, write
        outer = self

        class Hal:
            class link:  # noqa: N801  (HAL parts)
                @staticmethod
                def read():
                    data, outer._data = outer._data, None
                    return data

                @staticmethod
                def write(_data):
                    return True

            class encoders:  # noqa: N801
                @staticmethod
                def read():
                    return outer._counts

            class driver_port:  # noqa: N801
                @staticmethod
                def write(data):
                    outer.bytes_shadow.append(bytes(data))
                    return True

            wdt = hal_host.NullWdt()
            kill = hal.kill

        self.loop = fw32.core.Loop(self.fw, Hal, fw32.sabertooth.Simplified())
        self.bytes_shadow.clear()  # the boot's stop byte: the rig's went out before this
        rig.after_poll = self.poll

    def poll(self, now_ms):
        self.loop.poll(now_ms)
        self.trace.append(core_floats(self.fw))
        self.states.append((self.fw.state, self.fw.fault))


def _cruise(rig):
    rig.send(proto.Arm())
    rig.run(20)
    rig.run(20000, every=20, message=proto.CmdVel(800, 300, 0))


def _play(rig, script):
    if script == "cruise":
        _cruise(rig)
    else:
        _aggressive(rig, int(script[-1]))


@pytest.mark.parametrize("script", SCRIPTS)
def test_float32_core_fed_the_same_inputs_stays_within_the_bounds(fw32, script):
    rig = Rig()
    shadow = Shadow(rig, fw32)
    _play(rig, script)
    assert shadow.states == rig.states
    diff = np.abs(np.asarray(shadow.trace) - np.asarray(rig.trace)).max(axis=0)
    a, b = shadow.bytes_primary, shadow.bytes_shadow
    assert len(a) == len(b)
    differ = [(x, y, d) for x, y, d in zip(a, b, shadow.duties_primary, strict=True) if x != y]
    for x, y, duty in differ:  # one step apart, and only where the double duty is at a tie
        assert len(x) == len(y) == 2
        for p, q, dd, scale in zip(x, y, duty, (63, 64 if duty[1] < 0 else 63), strict=True):
            assert abs(p - q) <= 1
            if p != q:
                assert abs(abs(dd * scale) % 1.0 - 0.5) <= BOUNDS[0] * scale
    print(
        f"open loop {script}: "
        + ", ".join(f"{n} {d:.2e}" for n, d in zip(NAMES, diff, strict=True))
        + f"; driver bytes differing {len(differ)} of {len(a)}"
    )
    assert (diff <= BOUNDS).all(), dict(zip(NAMES, diff, strict=True))
    assert diff.max() > 0.0  # the two runs did differ: the float32 copy is really in use


@pytest.mark.parametrize("script", ["aggressive-0", "cruise"])
def test_float32_core_in_closed_loop_ends_where_the_double_core_does(fw32, script):
    a, b = Rig(), Rig(fw=fw32)
    _play(a, script)
    _play(b, script)
    assert a.states == b.states
    travel = max(
        abs(a.hal.left.position - b.hal.left.position),
        abs(a.hal.right.position - b.hal.right.position),
    )
    print(f"closed loop {script}: wheel travel differs by {travel:.2e} m")
    assert travel < 1e-3


def test_float32_core_catches_a_reversed_encoder_at_the_same_step(fw32):
    wiring = {"left_motor": 1, "left_encoder": -1, "right_motor": 1, "right_encoder": 1}
    a, b = Rig(wiring=wiring), Rig(wiring=wiring, fw=fw32)
    for rig in (a, b):
        rig.send(proto.Arm())
        rig.run(20)
        rig.run(500, every=20, message=proto.CmdVel(300, 0, 0))
    assert a.states == b.states and a.states[-1] == (3, 3)
