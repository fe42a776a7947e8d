"""Every bring-up step against the virtual robot (the firmware core on simulated motors)."""

import json
import math

import pytest

from losavoid.rig import virtual
from losavoid.robot import bringup, robot_config
from losavoid.robot import protocol as proto
from losavoid.robot.runtime import CommandLink
from losavoid.scenario import load_scenario
from losavoid_fw import core, hal_host

KEY = bytes(range(32))
REVERSED_LEFT_ENCODER = {"left_motor": 1, "left_encoder": -1, "right_motor": 1, "right_encoder": 1}
FAULT_WITHIN = 0.1  # s from the first command: the firmware's wiring-fault detector


def _robot(wiring=None, fw_config=None, lifted=True, **plant):
    link = hal_host.MemoryLink()
    robot = virtual.VirtualRobot(
        load_scenario("thesis-1"),
        link,
        KEY,
        virtual.PlantParams(wiring=tuple(wiring.items()) if wiring else None, **plant),
        fw_config=fw_config or {},
        lifted=lifted,
    )
    clock, sleep = virtual.simulated_time(robot)
    session = bringup.Session(CommandLink(virtual.InProcessLink(robot), KEY, clock), clock, sleep)
    return robot, session


class Hands(bringup.Operator):
    """The person at the robot: turns a lifted virtual robot's wheel by hand."""

    def __init__(self, robot):
        self.robot, self.lines = robot, []

    def turn_wheel_forward(self, side):
        virtual.turn_wheel_by_hand(self.robot, side)

    def say(self, text):
        self.lines.append(text)


def test_direction_test_passes_a_robot_wired_right():
    robot, session = _robot()
    result = bringup.direction(session, robot.fw.robot, Hands(robot))
    assert result.ok()
    assert [
        (w.hand_counts, w.motor_counts[0] > 0, w.motor_counts[1] < 0) for w in result.wheels
    ] == [
        (360, True, True),
        (360, True, True),
    ]  # a quarter of 1440 counts per turn by hand; forward then backward under power


@pytest.mark.parametrize(
    ("wiring", "fix"),
    [
        (REVERSED_LEFT_ENCODER, {"left_encoder_sign": -1}),
        (
            {"left_motor": -1, "left_encoder": -1, "right_motor": 1, "right_encoder": 1},
            {"left_duty_sign": -1},
        ),
        # motor and encoder both backwards: the loop is stable, only the direction test sees it
        (
            {"left_motor": 1, "left_encoder": 1, "right_motor": -1, "right_encoder": 1},
            {"right_duty_sign": -1, "right_encoder_sign": -1},
        ),
    ],
    ids=["left-encoder", "left-motor", "right-both"],
)
def test_direction_test_finds_the_fault_writes_the_fix_and_the_fixed_robot_drives(
    tmp_path, wiring, fix
):
    robot, session = _robot(wiring)
    result = bringup.direction(session, robot.fw.robot, Hands(robot))
    assert not result.ok()
    signs = {k: v for k, v in result.changes()["ROBOT"].items() if v == -1}
    assert signs == fix
    path = tmp_path / "robot.json"
    path.write_text(json.dumps({"PID": {"kp": 1.4}}))  # what else the file holds is kept
    robot_config.update(path, result.changes())
    cfg = robot_config.load(path)
    assert cfg["PID"] == {"kp": 1.4} and cfg["ROBOT"]["left_encoder_sign"] == fix.get(
        "left_encoder_sign", 1
    )
    # the same robot, now with the file the firmware reads: the test passes and it drives
    robot, session = _robot(wiring, fw_config=cfg)
    assert bringup.direction(session, robot.fw.robot, Hands(robot)).ok()
    robot, session = _robot(wiring, fw_config=cfg, lifted=False)
    session.start()
    session.arm()
    run = session.drive(0.3, 0.0, 2.0)
    assert run[-1].state == proto.State.ARMED
    assert robot.state.v == pytest.approx(0.3, abs=0.02) and abs(robot.state.omega) < 0.05


def test_without_the_fix_the_firmware_faults_before_the_robot_runs_away():
    robot, session = _robot(REVERSED_LEFT_ENCODER, lifted=False)
    session.start()
    session.arm()
    t0 = session.clock()
    run = session.drive(0.3, 0.0, 1.0)
    fault = next(s for s in run if s.state == proto.State.FAULT)
    assert fault.fault == core.FAULT_TRACKING
    # TELEM every 20 ms: the fault happened at most one TELEM interval before it was seen
    assert fault.t - t0 <= FAULT_WITHIN + 0.02 + 1e-9
    assert max(abs(s.speed[0]) for s in run) < 0.3  # never faster than the command
    session.idle(0.5)  # duty 0 since the fault: the wheels coast to rest
    assert robot.fw.state == core.FAULT
    assert abs(robot.state.v) < 0.05 and abs(robot.hal.left.v) < 0.05  # and it stopped


def test_teleop_moves_only_while_keys_come_and_within_the_low_limits():
    robot, session = _robot(lifted=False)
    x0, y0 = robot.state.x, robot.state.y
    keys = iter(["w"] * 50 + [None] * 50 + ["x"])  # held 1 s, released for 1 s, quit
    result = bringup.teleop(session, lambda: next(keys, "x"), max_speed=0.2)
    assert result.stopped_by == "quit" and result.max_speed_set == 0.2
    # 1 s of keys plus the dead-man's 0.25 s at 0.2 m/s, plus the ramps: about 0.25 m
    moved = math.hypot(robot.state.x - x0, robot.state.y - y0)
    assert 0.18 < moved < 0.3
    assert result.moving_ticks <= 50 + 13  # zero commands once the dead-man lapsed
    assert robot.fw.state == core.ESTOP and robot.state.v == pytest.approx(0.0, abs=1e-3)
    with pytest.raises(bringup.BringupError, match="max-speed"):
        bringup.teleop(session, lambda: None, max_speed=1.0)


def test_a_second_bring_up_command_on_the_same_robot_is_heard():
    """Each command is a new PC program: its frames must continue the firmware's counter."""
    robot, first = _robot()
    bringup.direction(first, robot.fw.robot, Hands(robot))
    clock, sleep = virtual.simulated_time(robot)
    second = bringup.Session(CommandLink(virtual.InProcessLink(robot), KEY, clock), clock, sleep)
    keys = iter(["w"] * 20 + ["x"])
    result = bringup.teleop(second, lambda: next(keys, "x"))
    assert result.stopped_by == "quit" and robot.fw.rx.counts[4] == 0  # no frame refused as seq


def test_teleop_stops_on_a_firmware_fault():
    robot, session = _robot(REVERSED_LEFT_ENCODER, lifted=False)
    result = bringup.teleop(session, lambda: "w", duration=2.0)
    assert result.stopped_by.startswith("FAULT (fault ")
    assert robot.fw.fault == core.FAULT_TRACKING


@pytest.mark.parametrize(("v_free", "tau"), [(1.0, 0.08), (1.3, 0.12), (0.8, 0.05)])
def test_identify_finds_top_speed_and_time_constant(v_free, tau):
    robot, session = _robot(v_free=v_free, tau=tau)
    model, _ = bringup.identify(session, robot.fw.robot, robot.fw.pid_cfg)
    for i in range(2):
        assert model.top_speed[i] == pytest.approx(v_free, rel=0.06)
        assert model.tau[i] == pytest.approx(tau, rel=0.15)
    assert model.changes()["ROBOT"]["max_wheel_speed"] == pytest.approx(0.9 * v_free, rel=0.06)


def test_step_test_measures_the_step_plots_it_and_suggests_gains(tmp_path):
    _, session = _robot(v_free=1.3, tau=0.12)
    model = bringup.MotorModel((1.3, 1.3), (0.12, 0.12), (0.0, 0.0), 0)
    result = bringup.step_test(session, model, target=0.3)
    assert all(0.05 < r < 0.4 for r in result.rise_time)
    assert all(abs(e) < 0.02 for e in result.steady_error)
    assert result.suggested == bringup.suggest_gains(1.3, 0.12)
    assert result.suggested["ff"] == pytest.approx(1 / 1.3, abs=1e-3)
    bringup.plot_step(result, tmp_path / "step.png")
    assert (tmp_path / "step.png").stat().st_size > 10_000
    # the suggested gains on the same motors: the steady error stays small, no fault
    _, session = _robot(v_free=1.3, tau=0.12, fw_config={"PID": result.suggested})
    again = bringup.step_test(session, model, target=0.3)
    assert all(abs(e) < 0.02 for e in again.steady_error)
    assert max(again.overshoot) <= max(result.overshoot) + 1e-9


def test_suggested_gains_for_the_default_motor_are_close_to_the_defaults():
    g = bringup.suggest_gains(1.0, 0.08)
    assert g["kp"] == pytest.approx(1.4) and g["ki"] == pytest.approx(8.0) and g["ff"] == 1.0


def test_odometry_calibration_recovers_radius_and_base_from_motion_capture():
    # built with 52 mm wheels 0.28 m apart; configured as 50 mm and 0.30 m
    robot, session = _robot(lifted=False, wheel_radius=0.052, wheel_base=0.28)
    start = (robot.state.x, robot.state.y)
    turned = {"angle": 0.0, "last": robot.state.heading}

    def track():
        h = robot.state.heading
        turned["angle"] += math.atan2(math.sin(h - turned["last"]), math.cos(h - turned["last"]))
        turned["last"] = h

    session.hooks.append(track)

    def distance():
        d = math.hypot(robot.state.x - start[0], robot.state.y - start[1])
        turned["angle"] = 0.0  # the turn is measured from here
        return d

    result = bringup.odometry(session, robot.fw.robot, distance, lambda: turned["angle"])
    assert result.wheel_radius == pytest.approx(0.052, rel=0.005)
    assert result.wheel_base == pytest.approx(0.28, rel=0.01)
    assert result.measured_distance == pytest.approx(1.0 * 0.052 / 0.05, rel=0.02)


def test_robot_config_file_errors_name_the_field(tmp_path):
    path = tmp_path / "robot.json"
    for text, match in [
        ('{"ROBOT": {"left_sign": -1}}', "ROBOT.left_sign: unknown setting"),
        ('{"ROBOTS": {}}', "unknown section 'ROBOTS'"),
        ('{"ROBOT": {"wheel_base": "wide"}}', "ROBOT.wheel_base: 'wide' is not a float"),
        ('{"ROBOT": {"wheel_base": NaN}}', "NaN is not a number"),
        ("[1, 2]", "expected an object"),
        ("{", "not valid JSON"),
    ]:
        path.write_text(text)
        with pytest.raises(robot_config.RobotConfigError, match=match):
            robot_config.load(path)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["direction", "--link", "serial:///dev/null", "--speed", "2"], "--speed"),
        (["teleop", "--link", "serial:///dev/null", "--max-speed", "3"], "--max-speed"),
        (["step", "--link", "serial:///dev/null", "--plot", "x.gif"], "--plot"),
        (["odometry", "--link", "serial:///dev/null", "--distance", "0"], "--distance"),
        (["identify", "--link", "serial:///dev/null", "--config", "{cfg}"], "unknown section"),
        (["identify", "--link", "nope://x", "--config", "{none}"], "--link"),
    ],
)
def test_cli_bad_input_is_one_line_exit_2(tmp_path, args, match):
    from typer.testing import CliRunner

    from losavoid.cli.app import app

    bad = tmp_path / "bad.json"
    bad.write_text('{"ROBBOT": {}}')
    args = [a.format(cfg=bad, none=tmp_path / "none.json") for a in args]
    res = CliRunner().invoke(app, ["bringup", *args])
    assert res.exit_code == 2, res.output
    assert match in res.output and len(res.output.strip().splitlines()) == 1


def test_virtual_robot_cli_refuses_an_unknown_miswire_part():
    from typer.testing import CliRunner

    from losavoid.cli.app import app

    res = CliRunner().invoke(
        app,
        [
            "virtual-robot",
            "--scenario",
            "thesis-1",
            "--mocap",
            "udp://127.0.0.1:9",
            "--miswire",
            "x",
        ],
    )
    assert res.exit_code == 2 and "--miswire" in res.output
