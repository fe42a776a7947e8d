"""The commands agree: the scenario first everywhere (old --scenario with a warning), --rate is
Hz (run's playback factor is --playback, old --rate with a warning), one --dpi default, no
<bool> on flags, required options marked, the scenarios listing aligned."""

import re

from typer.testing import CliRunner

from losavoid.cli.app import app
from losavoid.scenario import builtin_names
from losavoid.viz.figures import DEFAULT_DPI

runner = CliRunner()


def test_robot_side_commands_take_the_scenario_first_and_warn_on_the_old_option():
    new = runner.invoke(app, ["robot", "thesis-2"])
    old = runner.invoke(app, ["robot", "--scenario", "thesis-2"])
    assert new.exit_code == old.exit_code == 2  # no --mocap/--link: the same error either way
    assert "--mocap and --link" in new.output and "deprecated" not in new.output
    assert "--scenario is deprecated in `losavoid robot`" in old.output
    bad = runner.invoke(app, ["sil", "nope.yaml"])
    assert bad.exit_code == 2 and "nope.yaml: no such file" in bad.output
    assert "Usage: losavoid sil SCENARIO" in runner.invoke(app, ["sil", "--help"]).output


def test_run_playback_is_a_factor_and_old_rate_warns(tmp_path):
    res = runner.invoke(app, ["run", "thesis-2", "--out", str(tmp_path / "a"), "--playback", "0"])
    assert res.exit_code == 2 and "--playback" in res.output and "out of range" in res.output
    res = runner.invoke(app, ["run", "thesis-2", "--out", str(tmp_path / "b"), "--rate", "2"])
    assert res.exit_code == 0 and "--rate is deprecated in `losavoid run`" in res.output


def test_one_dpi_default_and_no_bool_type_on_flags():
    for command in ("run", "demo", "sweep-plot"):
        text = runner.invoke(app, [command, "--help"], terminal_width=200).output
        assert f"[default: {DEFAULT_DPI}]" in text, command
        assert "<bool>" not in text, command
    sweep = runner.invoke(app, ["sweep", "--help"], terminal_width=200).output
    assert re.search(r"\*\s+--out", sweep) and "[required]" in sweep


def test_the_scenarios_listing_is_aligned():
    lines = runner.invoke(app, ["scenarios"], terminal_width=300).output.splitlines()
    assert len(lines) == len(builtin_names())
    starts = {len(line) - len(line.split("  ", 1)[1].lstrip()) for line in lines}
    assert len(starts) == 1, lines  # every description starts in the same column
