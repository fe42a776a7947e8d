"""Legal values that look like a unit mistake, and the b/k warning: each names its field."""

import copy

import pytest
from typer.testing import CliRunner

from helpers import with_changes
from losavoid.cli import app
from losavoid.scenario import scenario_from_dict, scenario_warnings


def _warnings(base: dict, **changes) -> list[str]:
    return scenario_warnings(scenario_from_dict(with_changes(copy.deepcopy(base), **changes)))


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"robot__start__heading": 90.0}, "robot.start.heading", ["90 degrees is 1.571 rad"]),
        ({"sensor": {"bearing_noise": 3.0}}, "sensor.bearing_noise", ["172 degrees", "0.05236"]),
        ({"robot__turn_rate_limit": 90.0}, "robot.turn_rate_limit", ["1.571 rad/s"]),
        ({"avoidance__detection_radius": 200.0}, "avoidance.detection_radius", ["metres"]),
        ({"safety_distance": 300.0}, "safety_distance", ["times this encounter's scale"]),
        ({"avoidance__detection_radius": 0.2}, "avoidance.detection_radius", ["not beyond"]),
    ],
)
def test_a_likely_unit_mistake_is_run_with_a_warning_naming_the_field(
    hold_course, change, field, words
):
    lines = [w for w in _warnings(hold_course, **change) if w.startswith(field + ":")]
    assert len(lines) == 1, _warnings(hold_course, **change)
    for w in words:
        assert w in lines[0], lines[0]


def test_plausible_values_in_radians_and_metres_get_no_unit_warning(hold_course):
    assert _warnings(hold_course) == []
    assert (
        _warnings(
            hold_course,
            robot__start__heading=-3.0,
            sensor={"bearing_noise": 0.03},
            avoidance__detection_radius=3.0,
        )
        == []
    )


def test_a_line_path_heading_in_degrees_is_named(hold_course):
    lines = _warnings(hold_course, path={"kind": "line", "heading": 180.0})
    assert any(w.startswith("path.heading: 180 rad") and "3.142 rad" in w for w in lines), lines


def test_b_over_k_warning_says_where_b_came_from_and_what_to_change(hold_course):
    line_path = {"kind": "line"}
    (default,) = _warnings(hold_course, path=line_path, avoidance__gain=0.5)
    assert "b = 0.5 rad/s (the default)" in default, default
    assert "follower.turn_rate_limit <= 0.25 rad/s or avoidance.gain >= 1 1/s" in default
    (given,) = _warnings(hold_course, path=line_path, follower={"turn_rate_limit": 3.0})
    assert "b = 3 rad/s (given)" in given and "avoidance.gain >= 6 1/s" in given
    (null,) = _warnings(hold_course, path=line_path, follower={"turn_rate_limit": None})
    assert "b = 2 rad/s (null: the robot's turn_rate_limit)" in null


def test_run_prints_the_unit_warning_and_records_it(tmp_path, hold_course):
    import json

    import yaml

    f = tmp_path / "deg.yaml"
    f.write_text(yaml.safe_dump(with_changes(copy.deepcopy(hold_course), robot__start__heading=90)))
    res = CliRunner().invoke(app, ["run", str(f), "--out", str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    assert "warning: robot.start.heading: 90 rad" in res.output
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert any(w.startswith("robot.start.heading") for w in summary["warnings"])
