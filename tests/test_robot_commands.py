"""The robot commands' one-line errors (exit 2) and help."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from losavoid.cli.app import app

RUN = CliRunner()


def _invoke(*args):
    res = RUN.invoke(app, list(args))
    return res.exit_code, res.output


@pytest.mark.parametrize("command", ["robot", "sil", "replay"])
def test_help(command):
    code, out = _invoke(command, "--help")
    assert code == 0 and "Usage" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["--mocap", "udp://127.0.0.1:0", "--link", "tcp://x:1"],
            "--link: tcp://x:1: unknown scheme tcp",
        ),
        (["--mocap", "udp://127.0.0.1:0", "--link", "udp://h:port"], "--link: udp: bad port"),
        (
            ["--mocap", "udp://127.0.0.1:0", "--link", "serial:///dev/ttyNOPE9"],
            "--link: serial: no such device /dev/ttyNOPE9",
        ),
        (["--mocap", "vicon:", "--link", "udp://127.0.0.1:9"], "--mocap: vicon: missing host"),
        (
            ["--mocap", "http://x", "--link", "udp://127.0.0.1:9"],
            "--mocap: http://x: unknown scheme",
        ),
        (
            ["--mocap", "udp://127.0.0.1:0", "--link", "udp://127.0.0.1:9", "--key-file", "/nope"],
            "key file: /nope does not exist",
        ),
        (["--mocap", "udp://127.0.0.1:0", "--link", "udp://127.0.0.1:9", "--rate", "0"], "--rate"),
    ],
)
def test_robot_bad_input_is_one_line(args, message):
    code, out = _invoke("robot", "thesis-2", *args)
    assert code == 2
    assert message in out
    assert len(out.strip().splitlines()) == 1


def test_wrong_key_file_content(tmp_path):
    bad = tmp_path / "key"
    bad.write_text("not hex at all\n")
    code, out = _invoke(
        "robot",
        "--scenario",
        "thesis-2",
        "--mocap",
        "udp://127.0.0.1:0",
        "--link",
        "udp://127.0.0.1:9",
        "--key-file",
        str(bad),
    )
    assert code == 2 and "is not hex text" in out


def test_sil_and_replay_bad_input(tmp_path):
    code, out = _invoke("sil", "thesis-2", "--fault", "meteor@3")
    assert code == 2 and "unknown kind 'meteor'" in out
    code, out = _invoke("sil", "thesis-2", "--fault", "drop:1.5@3")
    assert code == 2 and "drop needs P in (0, 1]" in out
    code, out = _invoke("sil", "nope-scenario")
    assert code == 2 and "nope-scenario" in out
    code, out = _invoke("replay", str(tmp_path / "none.mcap"))
    assert code == 2 and "no such file" in out
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file")
    code, out = _invoke("replay", str(junk))
    assert code == 2 and len(out.strip().splitlines()) == 1


def test_runtime_import_path_has_no_desktop_dependency():
    """What `losavoid robot` imports on a single-board computer: no matplotlib, no pandas."""
    import subprocess
    import sys

    code = (
        "import sys, losavoid.cli.app, losavoid.robot.runtime, losavoid.robot.log, "
        "losavoid.robot.links, losavoid.robot.mocap, losavoid.foxglove.scene\n"
        "bad = [m for m in ('pandas', 'matplotlib', 'losavoid.sim.engine') if m in sys.modules]\n"
        "sys.exit(str(bad) if bad else 0)"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
