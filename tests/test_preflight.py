"""Start-pose check before ARM, the arena fence, and the link's baud budget."""

from __future__ import annotations

import math

import pytest
from typer.testing import CliRunner

from losavoid.cli.app import app
from losavoid.robot import preflight
from losavoid.robot.runtime import RuntimeConfig
from test_robot_runtime import _close, _rig


def test_start_pose_within_and_outside_the_tolerances():
    start = (0.0, 0.0, math.pi / 4)
    tol = (0.3, math.radians(20))
    assert preflight.start_pose_problem(0.2, 0.1, math.pi / 4 + 0.3, start, *tol) == ""
    far = preflight.start_pose_problem(0.5, 0.0, math.pi / 4, start, *tol)
    assert "0.50 m and 0 deg from the scenario's start" in far and "--start-tolerance" in far
    turned = preflight.start_pose_problem(0.0, 0.0, math.pi / 4 + 0.5, start, *tol)
    assert "29 deg" in turned
    # heading wraps: -179 deg is 2 deg from +179 deg
    assert (
        preflight.start_pose_problem(0, 0, math.radians(-179), (0, 0, math.radians(179)), *tol)
        == ""
    )


def test_runtime_refuses_to_arm_a_robot_off_its_start(tmp_path):
    cfg = RuntimeConfig(rate=50, start_delay=0.2, duration=1.0)
    rt, fake, *rest = _rig(tmp_path, cfg)
    fake.x = 0.8  # the thesis-2 start is (0, 0) heading 45 deg
    try:
        stats = rt.run()
    finally:
        _close(fake, *rest)
    assert stats.status == "estop" and stats.reason.startswith("not armed: robot at (0.80")
    assert "Arm" not in [type(f.message).__name__ for f in fake.frames]


def test_runtime_estops_when_the_robot_leaves_the_arena(tmp_path):
    fence = preflight.Geofence(-1.0, -1.0, 0.35, 0.35, margin=0.0)
    cfg = RuntimeConfig(rate=50, start_delay=0.2, duration=5.0, arena=fence)
    rt, fake, *rest = _rig(tmp_path, cfg)
    try:
        stats = rt.run()
    finally:
        _close(fake, *rest)
    assert stats.status == "estop" and "left the arena" in stats.reason
    assert fake.x < 0.45 and fake.y < 0.45  # stopped at the fence (0.5 m/s, 20 ms ticks)
    assert type(fake.frames[-1].message).__name__ == "Estop"


def test_geofence_parse_and_edges():
    f = preflight.Geofence.parse("0,0,15,15", margin=0.5)
    assert f.problem(7.0, 7.0) == "" and "left the arena" in f.problem(14.8, 7.0)
    for bad in ("0,0,15", "0,0,x,1", "5,0,1,1", "0,0,0.8,10"):
        with pytest.raises(ValueError, match="--arena"):
            preflight.Geofence.parse(bad, margin=0.5)


@pytest.mark.parametrize(
    ("url", "warns"),
    [
        ("xbee:///dev/ttyUSB0?dest=0013A20040A1B2C3&baud=9600", True),
        ("xbee:///dev/ttyUSB0?dest=0013A20040A1B2C3&baud=115200", False),
        ("serial:///dev/ttyACM0?baud=19200", True),
        ("serial:///dev/ttyACM0", False),
        ("udp://127.0.0.1:9000", False),
    ],
)
def test_link_budget_warns_when_the_baud_cannot_carry_the_rates(url, warns):
    key = bytes(range(32))
    b = preflight.link_budget(url, 50.0, 20, key)
    assert (b.warning() != "") == warns
    # on a plain serial line CMD_VEL needs about 16 kbit/s and TELEM about 36 kbit/s at the
    # defaults (wire format 2, signed); the XBee's API frames add 18 bytes to each
    if url.startswith("serial"):
        assert 12_000 < b.command_bps < 20_000 and 25_000 < b.telem_bps < 40_000
    if url.startswith("xbee"):
        assert b.command_bps > 18_000


def test_robot_cli_warns_about_the_baud_and_checks_the_preflight_options(capsys):
    runner = CliRunner()
    base = ["robot", "--scenario", "thesis-2", "--mocap", "udp://127.0.0.1:1"]
    res = runner.invoke(app, [*base, "--link", "udp://127.0.0.1:1", "--start-tolerance", "x"])
    assert res.exit_code == 2 and "--start-tolerance" in res.output
    res = runner.invoke(app, [*base, "--link", "udp://127.0.0.1:1", "--arena", "0,0,1"])
    assert res.exit_code == 2 and "--arena" in res.output
    # the warnings, which the command prints once every option was accepted and the link opened
    from losavoid.cli import preflight_options
    from losavoid.scenario import load_scenario

    preflight_options.warn_link_budget("serial:///dev/ttyX?baud=9600", 50.0, bytes(range(32)))
    fence = preflight_options.arena("-1,-1,10,10", 0.3)
    preflight_options.warn_arena(fence, load_scenario("thesis-2"), None)
    preflight_options.warn_arena(None, load_scenario("thesis-2"), None)
    err = capsys.readouterr().err
    assert "cannot carry the traffic" in err
    assert "the simulated run reaches x 0.0 .. 14.1" in err  # thesis-2 needs 15 x 15 m
    assert "no --arena: the robot is not fenced in" in err
