"""The firmware core on the host HAL: state machine, two-stage watchdog, limits, motor driver."""

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fw_rig import BRAKE_TAIL_MS, KEY, Rig
from losavoid.robot import protocol as proto
from losavoid_fw import codec, config, control, core, hal_host, sabertooth


def test_boots_disarmed_stopped_and_ignores_motion_until_armed():
    rig = Rig()
    assert rig.hal.driver_port.duty == [0.0, 0.0]
    rig.run(300, every=20, message=proto.CmdVel(400, 0, 0))
    assert rig.fw.state == core.DISARMED
    assert rig.fw.ignored == 15
    assert rig.hal.left.v == 0.0 and rig.hal.right.v == 0.0
    t = rig.telemetry()[-1]
    assert t.state == proto.State.DISARMED


def test_tracks_a_twist_then_ramps_down_after_ttl_then_faults():
    rig = Rig()
    rig.send(proto.Arm())
    speeds = rig.run(1000, every=20, message=proto.CmdVel(500, 400, 0))
    left, right = speeds[-1]
    b = rig.fw.robot["wheel_base"]
    assert left == pytest.approx(0.5 - 0.2 * b, abs=0.02)
    assert right == pytest.approx(0.5 + 0.2 * b, abs=0.02)
    # the last CMD_VEL went out at t = 980 of that run, 20 ms before this one starts
    speeds = rig.run(1100)
    ttl = config.WATCHDOG["cmd_timeout_ms"]
    # stage 1: held until the ttl, then the setpoint ramps at the deceleration limit
    assert rig.fw.state == core.FAULT or rig.fw.state == core.ARMED
    v_hold = [0.5 * (a + b_) for a, b_ in speeds[: ttl - 30]]
    assert min(v_hold) > 0.45
    decel = config.LIMITS["linear.x.max_deceleration"]
    period = config.LOOP["control_period_ms"]
    ramp = math.ceil(0.5 / decel * 1000)
    rest = next(i for i, (a, b_) in enumerate(speeds) if max(abs(a), abs(b_)) < 0.01)
    since_cmd = rest + 20  # ms from the last command to both wheels at rest
    print(f"wheels at rest {since_cmd} ms after the last command (ttl {ttl}, ramp {ramp})")
    assert ttl < since_cmd <= ttl + ramp + 2 * period + BRAKE_TAIL_MS
    duties = rig.duties[-1100:]
    zero_from = max(i for i, d in enumerate(duties) if d != (0.0, 0.0)) + 1
    assert zero_from <= rest + config.WATCHDOG["rest_max_ms"]  # full stop: duty 0 from here on
    # stage 2: FAULT latched once the link has been silent for fault_timeout_ms
    assert rig.fw.state == core.FAULT and rig.fw.fault == core.FAULT_LINK
    t = rig.telemetry()[-1]
    assert (t.state, t.fault) == (proto.State.FAULT, proto.Fault.LINK_SILENCE)
    rig.run(200, every=20, message=proto.CmdVel(500, 0, 0))
    assert rig.fw.state == core.FAULT  # latched: commands ignored
    assert all(d == (0.0, 0.0) for d in rig.duties[-200:])
    rig.send(proto.Arm())
    rig.run(400, every=20, message=proto.CmdVel(300, 0, 0))
    assert rig.fw.state == core.ARMED and rig.hal.left.v > 0.2


def test_ttl_in_the_command_is_honoured_and_capped():
    rig = Rig()
    rig.send(proto.Arm())
    rig.run(5)
    rig.send(proto.CmdVel(300, 0, 100))
    rig.run(99)
    assert rig.fw.command_live(rig.clock())
    rig.run(2)
    assert not rig.fw.command_live(rig.clock())
    rig.send(proto.CmdVel(300, 0, 60000))
    t0 = rig.clock()
    rig.run(1)
    assert rig.fw.cmd_deadline - t0 == config.WATCHDOG["max_ttl_ms"]


def test_estop_is_a_controlled_stop_then_latches_until_arm():
    rig = Rig()
    rig.send(proto.Arm())
    rig.run(500, every=20, message=proto.CmdVel(500, 0, 0))
    for _ in range(3):  # sent three times, as the runtime does: frames can be lost
        rig.send(proto.Estop())
    speeds = rig.run(1)
    assert rig.fw.state == core.ESTOP and rig.fw.target_v == 0.0
    # commands are ignored from now on; the wheels ramp down under the deceleration limit
    speeds += rig.run(400, every=20, message=proto.CmdVel(500, 0, 0))
    ramp = math.ceil(0.5 / config.LIMITS["linear.x.max_deceleration"] * 1000)
    rest = next(i for i, (a, b) in enumerate(speeds) if max(abs(a), abs(b)) < 0.01)
    assert ramp - 30 <= rest <= ramp + 2 * config.LOOP["control_period_ms"] + BRAKE_TAIL_MS
    v = [0.5 * (a + b) for a, b in speeds]
    decel = [(v[i] - v[i + 1]) / 0.001 for i in range(len(v) - 1)]
    assert max(decel) < 2 * config.LIMITS["linear.x.max_deceleration"]  # no plugging
    assert rig.fw.stopped and all(d == (0.0, 0.0) for d in rig.duties[-100:])
    assert rig.fw.state == core.ESTOP and rig.fw.ignored == 20
    t = rig.telemetry()[-1]
    assert t.state == proto.State.ESTOP and t.speed_left_mm_s == 0


def test_estop_while_disarmed_or_stopped_is_immediate():
    rig = Rig()
    rig.send(proto.Estop())
    rig.run(20)
    assert rig.fw.state == core.ESTOP and rig.fw.stopped
    rig.send(proto.Arm())
    rig.run(20)
    assert rig.fw.state == core.ARMED


def test_heartbeat_keeps_armed_without_motion():
    rig = Rig()
    rig.send(proto.Arm())
    rig.run(2000, every=100, message=proto.Heartbeat())
    assert rig.fw.state == core.ARMED and rig.hal.left.v == 0.0


def test_forged_and_replayed_frames_do_nothing_and_are_counted():
    rig = Rig()
    rig.send(proto.Arm())
    rig.run(10)
    forged = proto.encode(
        proto.CmdVel(800, 0, 0),
        30000,
        0,
        b"wrong-key-wrong-key-wrong-key!!!",
        session=rig.fw.session,
    )
    rig.link.inbox += forged
    rig.run(100)
    assert rig.fw.target_v == 0.0
    replay = proto.encode(proto.Arm(), 1, 0, KEY, session=rig.fw.session)  # the first ARM again
    rig.link.inbox += replay
    rig.run(30)
    t = rig.telemetry()[-1]
    assert t.rejected_by_reason["tag"] == 1 and t.rejected_by_reason["seq"] == 1
    assert t.last_seq == 1
    rig.send(proto.CmdVel(300, 0, 0))  # the genuine sender continues at seq 2
    rig.run(20)
    assert rig.fw.target_v == 0.3


def test_packetized_driver_timeout_stops_the_motors_if_the_firmware_goes_quiet():
    rig = Rig(mode="packetized")
    assert rig.hal.driver_port.timeout_ms == 300
    rig.send(proto.Arm())
    rig.run(500, every=20, message=proto.CmdVel(500, 0, 0))
    assert rig.hal.driver_port.output()[0] > 0.3
    # the firmware hangs (no more polls): the driver's own watchdog cuts the motors
    deadline = rig.hal.driver_port.last_packet + 300
    while rig.clock() < deadline - 1:
        rig.clock.advance(1)
        assert rig.hal.driver_port.output()[0] > 0.3
    rig.clock.advance(1)
    assert rig.hal.driver_port.output() == (0.0, 0.0) and rig.hal.driver_port.timed_out


def test_sabertooth_bytes():
    s = sabertooth.Simplified()
    assert s.drive(0.0, 0.0) == bytes((64, 192))
    assert s.drive(1.0, -1.0) == bytes((127, 128))  # M2's full reverse is 128, as in the manual
    assert s.drive(-2.0, 2.0) == bytes((1, 255))
    assert s.drive(-0.5, -0.5) == bytes((64 - 32, 192 - 32))
    assert s.stop() == b"\x00"
    p = sabertooth.Packetized(130, timeout_ms=250)
    assert p.start()[:5] == bytes((0xAA, 130, 14, 3, (130 + 14 + 3) & 127))  # autobaud first
    assert p.drive(0.504, -1.0) == bytes((130, 0, 64, 66, 130, 5, 127, (130 + 5 + 127) & 127))
    with pytest.raises(ValueError, match="address"):
        sabertooth.Packetized(127)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("mode", ["simplified", "packetized"])
def test_a_non_finite_duty_is_sent_as_stop_never_full_speed(bad, mode):
    enc = sabertooth.make({"mode": mode, "address": 128}, 300)
    sim = hal_host.SimSabertooth(mode)
    sim.write(enc.start() + enc.drive(0.8, -0.8))
    assert sim.output() == pytest.approx((0.8, -0.8), abs=0.01)
    sim.write(enc.drive(bad, bad))
    assert sim.output() == (0.0, 0.0)
    assert enc.drive(bad, 0.5) == enc.drive(0.0, 0.5)


def test_packetized_driver_ignores_packets_until_the_autobaud_byte():
    sim = hal_host.SimSabertooth("packetized")
    enc = sabertooth.Packetized(128, 300)
    sim.write(enc.drive(0.5, 0.5))  # an older driver that never saw 0xAA: no baud rate yet
    assert sim.output() == (0.0, 0.0) and not sim.autobauded
    sim.write(enc.start() + enc.drive(0.5, 0.5))
    assert sim.autobauded and sim.output() == pytest.approx((0.5, 0.5), abs=0.01)


@given(st.floats(-1, 1), st.floats(-1, 1), st.sampled_from(["simplified", "packetized"]))
def test_sim_sabertooth_decodes_what_the_encoder_sends(left, right, mode):
    enc = sabertooth.make({"mode": mode, "address": 128}, 300)
    sim = hal_host.SimSabertooth(mode)
    sim.write(enc.start() + enc.drive(left, right))
    step = 1 / 63 if mode == "simplified" else 1 / 127
    out = sim.output()
    assert out[0] == pytest.approx(left, abs=step / 2 + 1e-9)
    assert out[1] == pytest.approx(right, abs=step / 2 + 1e-9)


@given(
    st.lists(st.floats(-2.0, 2.0), min_size=1, max_size=30),
    st.sampled_from([0.005, 0.01, 0.02]),
)
def test_limiter_respects_velocity_acceleration_and_jerk(targets, dt):
    lim = control.AxisLimiter(-0.8, 0.8, 1.5, 3.0, 30.0)
    v_prev, a_prev = 0.0, 0.0
    for target in targets:
        for _ in range(20):
            v = lim.step(target, dt)
            a = (v - v_prev) / dt
            assert -0.8 - 1e-12 <= v <= 0.8 + 1e-12
            assert abs(a) <= 3.0 + 1e-9
            if abs(v) > abs(v_prev) and v * v_prev >= 0:  # speeding up
                assert abs(a) <= 1.5 + 1e-9
            # the jerk limit holds except on the step that lands exactly on the target, or
            # where the velocity or an acceleration limit cut |a| (those limits win)
            if v != min(0.8, max(-0.8, target)) and abs(a - a_prev) > 30.0 * dt + 1e-9:
                assert abs(v) == 0.8 or (abs(a) < abs(a_prev) and abs(a) == pytest.approx(1.5))
            v_prev, a_prev = v, (a if v != min(0.8, max(-0.8, target)) else 0.0)


def test_limiter_reaches_the_target_without_overshoot():
    lim = control.AxisLimiter(-1, 1, 1.5, 3.0, 30.0)
    vs = [lim.step(0.5, 0.01) for _ in range(200)]
    assert vs[-1] == 0.5 and max(vs) <= 0.5
    assert all(b >= a for a, b in itertools.pairwise(vs))


@given(st.floats(-1, 1), st.floats(-5, 5))
def test_mix_unmix_and_desaturation(v, w):
    left, right = control.mix(v, w, 0.3, 0.6)
    assert max(abs(left), abs(right)) <= 0.6 + 1e-12
    v2, w2 = control.unmix(left, right, 0.3)
    if max(abs(v - 0.15 * w), abs(v + 0.15 * w)) <= 0.6:
        assert (v2, w2) == pytest.approx((v, w), abs=1e-9)
    else:  # same curvature w / v, compared crosswise (well-conditioned for v near 0)
        assert w2 * v == pytest.approx(v2 * w, abs=1e-9)


def test_telemetry_reports_ticks_speeds_and_setpoint():
    rig = Rig()
    rig.send(proto.Arm())
    rig.run(1000, every=20, message=proto.CmdVel(400, 0, 0))
    t = rig.telemetry()[-1]
    assert t.state == proto.State.ARMED and t.v_set_mm_s == 400
    assert t.speed_left_mm_s == pytest.approx(400, abs=25)
    m_per_tick = 2 * math.pi * config.ROBOT["wheel_radius"] / config.ROBOT["ticks_per_rev"]
    assert t.ticks_left * m_per_tick == pytest.approx(rig.hal.left.position, abs=0.01)
    assert t.last_seq == rig.tx.seq - 1


def test_unknown_setting_is_refused():
    with pytest.raises(KeyError, match="unknown setting"):
        core.Firmware(limits={"linear.x.max_speed": 1.0})
    assert codec.REASONS[codec.TAG] == "tag"


def test_telemetry_encoder_counts_wrap_instead_of_failing():
    fw = core.Firmware()
    fw.ticks = (2**31 + 5, -(2**31) - 1)
    values = fw.telem_values()
    assert values[:2] == (-(2**31) + 5, 2**31 - 1)
    assert proto.Receiver().feed(fw.telem(0))[0].message.ticks_left == -(2**31) + 5


def test_reflection_telem_sent_back_moves_nothing_and_never_feeds_the_watchdog():
    """The firmware once took its own TELEM back: its replay counter jumped to the TELEM's seq
    (the PC's genuine ESTOP was then refused as seq) and echoes kept the link-silence FAULT
    away. Now an echoed TELEM is refused (direction) before anything moves."""
    rig = Rig()
    rig.send(proto.Arm())
    rig.run(200, every=20, message=proto.CmdVel(400, 0, 0))
    rig.fw.tx_seq = 2000
    last_seq, last_valid = rig.fw.rx.last_seq, rig.fw.last_valid
    echo = rig.fw.telem(rig.clock())
    rig.link.inbox += echo
    rig.run(1)
    assert (rig.fw.rx.last_seq, rig.fw.last_valid) == (last_seq, last_valid)
    assert rig.fw.rx.counts[codec.DIRECTION] == 1
    rig.send(proto.Estop())  # the PC's genuine ESTOP is still taken
    rig.run(1)
    assert rig.fw.state == core.ESTOP
    # echoes alone, for longer than the fault timeout, are silence: FAULT
    rig.send(proto.Arm())
    for _ in range(12):
        rig.link.inbox += rig.fw.telem(rig.clock())
        rig.run(100)
    assert rig.fw.state == core.FAULT and rig.fw.fault == core.FAULT_LINK


def test_frames_from_before_a_reboot_and_for_another_robot_are_refused():
    rig = Rig(robot_id=3)
    rig.send(proto.Arm())
    old = [rig.tx.encode(proto.CmdVel(800, 0, 0), 0) for _ in range(3)]
    rebooted = core.Firmware(key=KEY, robot_id=3)  # a new boot: a new session nonce
    assert rebooted.session != rig.fw.session
    for data in old:
        rebooted.feed(data, 10)
    other = proto.Sender(KEY, robot=4, session=rebooted.session)
    rebooted.feed(other.encode(proto.Arm(), 0), 10)
    assert rebooted.state == core.DISARMED and rebooted.last_valid == 0
    assert rebooted.rx.counts[codec.SESSION] == 3 and rebooted.rx.counts[codec.ROBOT] == 1


def test_imu_frames_go_out_after_telem_when_the_hal_has_an_imu():
    rig = Rig()
    rig.run(100)
    assert [type(m) for m in rig.telemetry()] == [proto.Telem] * 5  # no read_imu: no IMU
    rig.loop.read_imu = lambda: (rig.clock() - 1, 0.25, -0.5, 9.81)
    rig.run(40)
    msgs = rig.telemetry()
    imu = [m for m in msgs if isinstance(m, proto.Imu)]
    assert len(imu) == 2 and [type(m) for m in msgs][:2] == [proto.Telem, proto.Imu]
    assert imu[0].gyro_z == pytest.approx(0.25) and imu[0].accel_y == pytest.approx(9.81)


actions = st.one_of(
    st.just(("arm",)),
    st.just(("estop",)),
    st.just(("heartbeat",)),
    st.just(("forged",)),
    st.tuples(
        st.just("cmd"), st.integers(-900, 900), st.integers(-5000, 5000), st.integers(0, 900)
    ),
)


@settings(max_examples=40)
@given(st.lists(st.tuples(st.integers(0, 400), actions), max_size=8))
def test_state_machine_invariants_under_any_frame_sequence(script):
    """Whatever arrives when: no motion outside ARMED (but for ESTOP's controlled stop), duties
    in [-1, 1], forged frames change nothing, silence while ARMED ends in FAULT."""
    rig = Rig()
    period = config.LOOP["control_period_ms"]
    fault_ms = config.WATCHDOG["fault_timeout_ms"]
    last_valid = None
    for delay, action in [*script, (fault_ms + 3 * period, ("heartbeat-none",))]:
        for _ in range(delay):
            rig.run(1)
            fw = rig.fw
            dl, dr = fw.duty
            assert -1.0 <= dl <= 1.0 and -1.0 <= dr <= 1.0
            if fw.state in (core.DISARMED, core.FAULT) or (fw.state == core.ESTOP and fw.stopped):
                assert fw.duty == (0.0, 0.0)
            if fw.state == core.ARMED and last_valid is not None:
                assert rig.clock() - last_valid < fault_ms + 2 * period
        kind = action[0]
        if kind == "forged":
            rig.run(1)  # frames still waiting are acted on first
            before = (rig.fw.state, rig.fw.target_v, rig.fw.target_w, rig.fw.rx.last_seq)
            rig.link.inbox += proto.encode(
                proto.CmdVel(800, 0, 0), 60000, 0, b"z" * 32, session=rig.fw.session
            )
            rig.run(1)
            assert (rig.fw.state, rig.fw.target_v, rig.fw.target_w, rig.fw.rx.last_seq) == before
            continue
        if kind == "heartbeat-none":
            continue
        msg = {
            "arm": proto.Arm(),
            "estop": proto.Estop(),
            "heartbeat": proto.Heartbeat(),
        }.get(kind) or proto.CmdVel(*action[1:])
        rig.send(msg)
        last_valid = rig.clock()
    if last_valid is not None:
        assert rig.fw.state != core.ARMED  # silence at the end: FAULT (or ESTOP / DISARMED)


def test_the_send_counter_never_wraps_a_new_session_starts_disarmed():
    rig = Rig()
    rig.send(proto.Arm())
    rig.run(50, every=20, message=proto.CmdVel(300, 0, 0))
    old = rig.fw.session
    rig.fw.tx_seq = codec.SEQ_MAX + 1  # the counter is spent
    frames = proto.Receiver(KEY).feed(rig.fw.telem(rig.clock()))
    assert rig.fw.session != old and rig.fw.state == core.DISARMED
    assert frames[0].seq == 1 and frames[0].session == rig.fw.session
    rig.send(proto.CmdVel(300, 0, 0))  # the old session's frames are refused now
    rig.run(1)
    assert rig.fw.rx.counts[codec.SESSION] == 1 and rig.fw.target_v == 0.0
