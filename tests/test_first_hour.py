"""A new user's first hour: safe defaults, no silent coercion (warnings recorded, errors named).

The fixture ``examples/first-hour-l-path.yaml`` is a scenario written from docs/scenarios.md
alone; it leaves the follower's turn-rate bound b at its default.
"""

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from helpers import scenario_with
from losavoid.cli.app import app
from losavoid.runs import run_scenario
from losavoid.scenario import (
    DEFAULT_TRACKING_TURN_RATE,
    ScenarioError,
    load_scenario,
    scenario_from_dict,
    scenario_warnings,
)

FIRST_HOUR = Path(__file__).resolve().parents[1] / "examples" / "first-hour-l-path.yaml"
runner = CliRunner()


def test_default_follower_keeps_the_avoidance_on_the_first_hour_scenario():
    """With the default b the robot keeps dsf; with b = the robot's limit (the old default) it
    does not: the follower cancels -k eta (0.12 m of a 0.3 m safety distance)."""
    sc = load_scenario(FIRST_HOUR)
    assert sc.follower.turn_rate_limit == DEFAULT_TRACKING_TURN_RATE
    safe = run_scenario(sc).summary
    assert safe["min_distance"] > 2 * sc.safety_distance, safe
    old = scenario_with(sc.model_dump(), follower__turn_rate_limit=None)
    cancelled = run_scenario(old).summary
    assert cancelled["min_distance"] < sc.safety_distance, cancelled
    assert any("follower.turn_rate_limit" in w for w in cancelled["warnings"])
    assert safe["warnings"] == []


def test_default_b_is_small_against_the_default_gain():
    sc = load_scenario(FIRST_HOUR)
    assert sc.tracking_turn_rate / sc.avoidance.gain <= 0.5
    assert scenario_warnings(sc) == []


BASE = {
    "duration": 5.0,
    "dt": 0.02,
    "robot": {"start": {"x": 0, "y": 0}, "speed": 0.5, "speed_limits": [0.0, 0.7]},
    "obstacles": [{"start": {"x": 3, "y": 0}}],
}


def _scenario(**top) -> dict:
    import copy

    d = copy.deepcopy(BASE)
    for key, value in top.items():
        node, parts = d, key.split("__")
        for p in parts[:-1]:
            node = node[int(p)] if isinstance(node, list) else node.setdefault(p, {})
        node[parts[-1]] = value
    return d


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"robot__speed": 5.0}, ["robot", "speed 5.0", "speed_limits"]),
        ({"robot__speed": 0.1, "robot__speed_limits": [0.2, 0.7]}, ["robot", "speed 0.1"]),
        (
            {"obstacles": [{"start": {"x": 3, "y": 0}, "speed": 0.4, "waypoints": [[0, 0]]}]},
            ["obstacles.0", "speed, waypoints", "'constant'", "default kind"],
        ),
        (
            {
                "obstacles": [
                    {
                        "start": {"x": 3, "y": 0},
                        "kind": "pursuit",
                        "speed": 0.2,
                        "velocity": {"x": 1, "y": 0},
                    }
                ]
            },
            ["obstacles.0", "velocity", "'pursuit'"],
        ),
    ],
)
def test_silently_ignored_values_are_errors_naming_the_field(change, words):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(_scenario(**change), "s.yaml")
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_cli_exits_2_on_speed_above_its_limit(tmp_path):
    import yaml

    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(_scenario(robot__speed=5.0)))
    res = runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "robot: speed 5.0 m/s is outside speed_limits [0.0, 0.7]" in res.output
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("change", "field", "used"),
    [
        ({"sensor": {"delay": 0.05}}, "sensor.delay", "using 0.04 s (2 steps)"),
        ({"duration": 5.01}, "duration", "using 5 s (250 steps)"),
    ],
)
def test_rounded_times_warn_with_field_and_value_used(tmp_path, change, field, used):
    import yaml

    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(_scenario(**change)))
    res = runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    assert f"warning: {field}:" in res.output and used in res.output
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert [w for w in summary["warnings"] if w.startswith(field + ":") and used in w]


def test_times_on_the_grid_give_no_warning():
    sc = scenario_from_dict(_scenario(duration=4.98, sensor={"delay": 0.06}))
    assert scenario_warnings(sc) == []
    assert sc.delay_steps == 3 and sc.steps == 249


def test_sweep_over_speed_refuses_a_value_outside_the_limits(tmp_path):
    """Sweeps apply axes as columns; a speed beyond speed_limits is refused there too."""
    spec = tmp_path / "sweep.yaml"
    spec.write_text(
        "name: speedy\nbase: thesis-4\naxes:\n  robot.speed: {values: [0.5, 0.9]}\n"
        "trials: 2\nseed: 1\n"
    )
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "r.parquet")])
    assert res.exit_code == 2
    assert "robot.speed" in res.output and "outside speed_limits [0.0, 0.7]" in res.output


def test_no_follower_warning_when_there_is_no_path_to_follow(hold_course):
    sc = scenario_from_dict(dict(hold_course, follower={"turn_rate_limit": 3.0}))
    assert sc.path.kind == "none" and scenario_warnings(sc) == []
    with_path = dict(hold_course, follower={"turn_rate_limit": 3.0})
    with_path["path"] = {"kind": "line"}
    (line,) = scenario_warnings(scenario_from_dict(with_path))
    assert line.startswith("follower.turn_rate_limit: b = 3 rad/s (given)") and "b/k = 2" in line
