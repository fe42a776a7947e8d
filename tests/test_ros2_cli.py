"""`sim-ros2` and `robot --ros2` refuse bad settings with one line naming them, exit code 2."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from losavoid.cli.app import app
from losavoid.robot.ros2 import LOCALHOST_ENV


@pytest.fixture(autouse=True)
def _loopback_dds(monkeypatch):
    """Cyclone DDS on loopback only (unicast to localhost, no multicast) for every test here,
    beside the --localhost / ros2://localhost each invocation that may reach DDS passes."""
    monkeypatch.setenv(LOCALHOST_ENV, "1")


runner = CliRunner()


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["sim-ros2", "nope"], "nope"),
        (["sim-ros2", "thesis-2", "--rate", "0", "--localhost"], "--rate"),
        (["sim-ros2", "thesis-2", "--cmd-topic", "/cmd vel", "--localhost"], "'/cmd vel'"),
        (["sim-ros2", "thesis-2", "--domain-id", "999", "--localhost"], "'--domain-id': 999"),
        (["sim-ros2", "thesis-2", "--namespace", "r1", "--localhost"], "namespace: 'r1'"),
        (["robot", "thesis-2", "--ros2", "ros2://localhost?kind=imu"], "--ros2: kind='imu'"),
        (["robot", "thesis-2", "--ros2", "ros2://localhost?pose=/9lives"], "/9lives"),
        (["robot", "thesis-2", "--ros2", "ros2://localhost?domain=233"], "--ros2: domain='233'"),
        (["robot", "thesis-2", "--ros2", "ros2://robot.lab:7400"], "host 'robot.lab:7400'"),
        (["robot", "thesis-2", "--ros2", "thesis-2"], "--ros2: thesis-2: unknown scheme"),
        (
            ["robot", "thesis-2", "--ros2", "ros2://localhost?cmd_topic=/x"],
            "unknown option 'cmd_topic'",
        ),
        (
            ["robot", "thesis-2", "--ros2", "ros2://localhost", "--link", "udp://127.0.0.1:9"],
            "--ros2: give no --mocap, --link or --camera",
        ),
        (
            ["robot", "thesis-2", "--ros2", "ros2://localhost?obstacles=/a/pose,/b/pose"],
            "obstacles: 2 topics given, the scenario has 1",
        ),
        (["robot", "thesis-2"], "--mocap and --link"),
        # the options ros2:// replaced name what to write instead
        (["robot", "thesis-2", "--ros2"], "a ros2:// URL"),
        (["robot", "thesis-2", "--pose-kind", "odom"], "--pose-kind is now --ros2 'ros2://?kind"),
        (["robot", "thesis-2", "--localhost"], "--localhost is now --ros2 ros2://localhost"),
    ],
)
def test_bad_ros2_settings_exit_2_with_one_line(args, named):
    res = runner.invoke(app, args)
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and named in lines[0], res.output
