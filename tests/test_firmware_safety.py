"""The firmware's wiring-fault detector, kill input and non-finite guards on the host HAL."""

import math
import random

import pytest

from fw_rig import Rig
from losavoid.robot import protocol as proto
from losavoid_fw import codec, config, core, hal_check, hal_host

RIGHT_OK = {"right_motor": 1, "right_encoder": 1}
# the fault must come within this long of the first motion command, before the wheel is fast
DETECT_MS = 100
RUNAWAY_SPEED = 0.25  # m/s: the reversed wheel never gets faster than this before the fault


def _first_fault(rig, start):
    for i, (state, fault) in enumerate(rig.states[start:]):
        if state == core.FAULT:
            return i, fault
    return None, None


def _aggressive(rig, seed):
    """Step changes of twist, reversals, ttl lapses and e-stops from a seeded script."""
    r = random.Random(seed)
    rig.send(proto.Arm())
    rig.run(20)
    for _ in range(12):
        v = r.choice([-800, -400, 0, 300, 800])
        w = r.choice([-4000, -2000, 0, 2000, 4000])
        rig.run(r.choice([150, 300, 600]), every=20, message=proto.CmdVel(v, w, 0))
        if r.random() < 0.2:
            rig.run(400)  # the ttl lapses: ramp down and brake
        if r.random() < 0.15:
            rig.send(proto.Estop())
            rig.run(400)
            rig.send(proto.Arm())
            rig.run(20)


@pytest.mark.parametrize(
    "wiring",
    [
        {"left_motor": 1, "left_encoder": -1, **RIGHT_OK},  # encoder A/B swapped
        {"left_motor": -1, "left_encoder": -1, **RIGHT_OK},  # motor leads swapped
    ],
    ids=["encoder-reversed", "motor-reversed"],
)
@pytest.mark.parametrize("v_mm_s", [100, 300, 800])
def test_a_wheel_wired_backwards_faults_before_it_runs_away(wiring, v_mm_s):
    rig = Rig(wiring=wiring)
    rig.send(proto.Arm())
    rig.run(20)
    speeds = rig.run(1000, every=20, message=proto.CmdVel(v_mm_s, 0, 0))
    t, fault = _first_fault(rig, 20)
    assert fault == core.FAULT_TRACKING and t <= DETECT_MS
    assert max(abs(left) for left, _ in speeds[: t + 1]) < RUNAWAY_SPEED
    # duty 0 at once, and the latch holds while the PC keeps commanding
    assert all(d == (0.0, 0.0) for d in rig.duties[20 + t + 1 :])
    assert rig.fw.state == core.FAULT
    assert rig.telemetry()[-1].fault == core.FAULT_TRACKING


def test_without_the_detector_the_same_wiring_runs_to_full_duty():
    """The fault the detector exists for (the test above fails if the detector is removed)."""
    off = {"track_time_ms": 10**9, "wrong_way_time_ms": 10**9}
    rig = Rig(wiring={"left_motor": 1, "left_encoder": -1, **RIGHT_OK}, safety=off)
    rig.send(proto.Arm())
    rig.run(20)
    speeds = rig.run(1000, every=20, message=proto.CmdVel(300, 0, 0))
    assert rig.fw.state == core.ARMED
    assert speeds[-1][0] > 0.95  # the reversed wheel at full speed for a 0.3 m/s command


@pytest.mark.parametrize("tau", [0.02, 0.08, 0.15])
@pytest.mark.parametrize("seed", range(3))
def test_a_robot_wired_right_never_trips_the_detector(tau, seed):
    rig = Rig(tau=tau)
    _aggressive(rig, seed)
    assert not [f for s, f in rig.states if s == core.FAULT]


def test_the_stop_path_never_keeps_full_duty_after_the_ramp():
    """A runaway the detector is told to ignore: after the ramp the duty falls to 0 linearly."""
    off = {"track_time_ms": 10**9, "wrong_way_time_ms": 10**9}
    rig = Rig(wiring={"left_motor": 1, "left_encoder": -1, **RIGHT_OK}, safety=off)
    rig.send(proto.Arm())
    rig.run(20)
    rig.run(500, every=20, message=proto.CmdVel(300, 0, 0))
    rest_since = None
    for _ in range(800):
        rig.run(1)
        if rest_since is None and rig.fw.rest_since is not None:
            rest_since = len(rig.duties) - 1
    assert rest_since is not None
    bound = abs(rig.duties[rest_since][0])
    assert bound > 0.9  # the runaway wheel at the ramp's end: what used to be held for 300 ms
    rest_max = config.WATCHDOG["rest_max_ms"]
    quantum = 1.0 / 63
    for k, (dl, _dr) in enumerate(rig.duties[rest_since:]):
        assert abs(dl) <= bound * max(0.0, 1.0 - (k - 10) / rest_max) + quantum
    assert all(d == (0.0, 0.0) for d in rig.duties[rest_since + rest_max + 1 :])
    assert rig.fw.stopped


def test_kill_input_forces_duty_0_at_once_and_refuses_arm_until_released():
    rig = Rig()
    rig.send(proto.Arm())
    rig.run(500, every=20, message=proto.CmdVel(500, 0, 0))
    assert rig.duties[-1][0] > 0.4
    rig.hal.kill.pressed = True
    rig.run(1, message=None)
    assert rig.duties[-1] == (0.0, 0.0)  # the same millisecond, not the next control step
    assert (rig.fw.state, rig.fw.fault) == (core.FAULT, core.FAULT_KILL)
    rig.send(proto.Arm())  # the PC cannot override it
    rig.run(200, every=20, message=proto.CmdVel(500, 0, 0))
    assert (rig.fw.state, rig.fw.fault) == (core.FAULT, core.FAULT_KILL)
    assert all(d == (0.0, 0.0) for d in rig.duties[-200:])
    assert rig.telemetry()[-1].fault == core.FAULT_KILL
    rig.hal.kill.pressed = False
    rig.run(50)
    assert rig.fw.state == core.FAULT  # latched until a new ARM
    rig.send(proto.Arm())
    rig.run(300, every=20, message=proto.CmdVel(500, 0, 0))
    assert rig.fw.state == core.ARMED and rig.duties[-1][0] > 0.4


def test_kill_input_while_disarmed_blocks_arming():
    rig = Rig()
    rig.hal.kill.pressed = True
    rig.run(10)
    rig.send(proto.Arm())
    rig.run(100, every=20, message=proto.CmdVel(500, 0, 0))
    assert (rig.fw.state, rig.fw.fault) == (core.FAULT, core.FAULT_KILL)
    assert rig.hal.left.v == 0.0


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_setpoint_is_fault_5_with_duty_0(bad):
    rig = Rig()
    rig.send(proto.Arm())
    rig.run(400, every=20, message=proto.CmdVel(500, 0, 0))
    assert rig.duties[-1][0] > 0.4
    rig.fw.handle(codec.CMD_VEL, (bad * 1000.0, 0, 0), rig.clock())  # a decoder gone wrong
    assert (rig.fw.state, rig.fw.fault) == (core.FAULT, core.FAULT_NONFINITE)
    rig.run(1)
    assert rig.duties[-1] == (0.0, 0.0)


def test_a_non_finite_wheel_setpoint_from_the_config_is_fault_5():
    rig = Rig(robot={"wheel_base": math.nan})
    rig.send(proto.Arm())
    rig.run(100, every=20, message=proto.CmdVel(500, 1000, 0))
    assert (rig.fw.state, rig.fw.fault) == (core.FAULT, core.FAULT_NONFINITE)
    assert all(d == (0.0, 0.0) for d in rig.duties)


def test_a_non_finite_duty_is_never_sent():
    rig = Rig(pid={"kp": math.nan})
    rig.send(proto.Arm())
    rig.run(200, every=20, message=proto.CmdVel(500, 0, 0))
    assert (rig.fw.state, rig.fw.fault) == (core.FAULT, core.FAULT_DRIVER)
    assert all(d == (0.0, 0.0) for d in rig.duties)


def test_the_wire_fault_codes_are_the_agreed_ones():
    assert (core.FAULT_LINK, core.FAULT_DRIVER, core.FAULT_TRACKING) == (1, 2, 3)
    assert (core.FAULT_KILL, core.FAULT_NONFINITE) == (4, 5)
    assert core.FAULT_NAMES[core.FAULT_TRACKING] == "TRACKING"


def test_the_host_hal_conforms_and_the_check_finds_what_is_missing():
    hal = hal_host.HostHal(hal_host.MemoryLink(), config.ROBOT)
    assert hal_check.check(hal) == []

    class Broken:
        link = hal_host.MemoryLink()
        wdt = hal_host.NullWdt()

        class encoders:  # noqa: N801  (a HAL part)
            @staticmethod
            def read():
                return (1.5, 2)

        class kill:  # noqa: N801
            @staticmethod
            def active():
                return 1

    problems = hal_check.check(Broken())
    assert "driver_port.write() missing" in problems
    assert any("not ints" in p for p in problems)
    assert any("kill.active()" in p for p in problems)


def test_robot_config_file_is_read_and_typos_are_refused(tmp_path):
    import json

    path = tmp_path / "robot.json"
    path.write_text(json.dumps({"ROBOT": {"left_encoder_sign": -1}, "PID": {"kp": 2.0}}))
    fw = core.Firmware.from_config(config.load(str(path)))
    assert fw.robot["left_encoder_sign"] == -1 and fw.pid_cfg["kp"] == 2.0
    assert config.load(str(tmp_path / "absent.json")) == {}
    path.write_text(json.dumps({"ROBOT": {"left_sign": -1}}))
    with pytest.raises(KeyError, match="left_sign"):
        core.Firmware.from_config(config.load(str(path)))
    path.write_text(json.dumps({"ROBBOT": {}}))
    with pytest.raises(KeyError, match="ROBBOT"):
        config.load(str(path))
