"""Legal values that look like a unit mistake, and the b/k warning: each names its field."""

import copy
import math

import pytest
from typer.testing import CliRunner

from helpers import with_changes
from losavoid.cli.app import app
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


def _crossing(from_left: bool, ratio: float, method: str = "los") -> dict:
    """The benchmark's robot (0.5 m/s on y = 0), an obstacle crossing at 90 deg (meets at 8 m)."""
    vy = -0.5 * ratio if from_left else 0.5 * ratio
    return {
        "duration": 30.0,
        "dt": 0.05,
        "robot": {"start": {"x": 0, "y": 0}, "speed": 0.5, "speed_limits": [0.0, 0.7]},
        "path": {"kind": "line"},
        "avoidance": {"method": method, "detection_radius": 2.0},
        "obstacles": [{"start": {"x": 8.0, "y": -16 * vy}, "velocity": {"x": 0, "y": vy}}],
    }


def test_a_crossing_from_the_left_at_the_robots_speed_warns_with_the_benchmarks_rate():
    lines = scenario_warnings(scenario_from_dict(_crossing(True, 1.0)))
    bench = [w for w in lines if "benchmark" in w]
    assert len(bench) == 1, lines
    assert bench[0].startswith("obstacles.0: crosses from the left at 1 times the robot's speed")
    assert "turns right, into this one" in bench[0] and "152 of 200 such trials (76 %)" in bench[0]
    assert "57 in contact (los, standard suite, crossing-left-90 @ 1;" in bench[0]
    assert any("no worst-case certificate covers it" in w for w in lines), lines


def _crossing_at(angle_deg: float, from_left: bool, ratio: float, method: str) -> dict:
    """A crossing at ``angle_deg`` between the courses that meets the robot at x = 8 m."""
    h = math.radians(-angle_deg if from_left else angle_deg)
    vx, vy = 0.5 * ratio * math.cos(h), 0.5 * ratio * math.sin(h)
    data = _crossing(from_left, ratio, method)
    data["obstacles"] = [
        {"start": {"x": 8.0 - 16 * vx, "y": -16 * vy}, "velocity": {"x": vx, "y": vy}}
    ]
    return data


def test_the_warning_quotes_the_cell_of_the_nearest_crossing_angle():
    line = scenario_warnings(scenario_from_dict(_crossing_at(140, False, 1.0, "los")))[0]
    assert line.startswith("obstacles.0: crosses from the right at 1 times")
    assert "35 of 200 such trials (18 %)" in line and "crossing-right-150 @ 1;" in line
    line = scenario_warnings(scenario_from_dict(_crossing_at(40, True, 1.0, "los")))[0]
    assert "163 of 200" in line and "125 in contact" in line and "crossing-left-30 @ 1;" in line


def test_los_ttc_is_quoted_where_it_loses_and_gets_no_certificate_line():
    assert scenario_warnings(scenario_from_dict(_crossing(True, 1.0, "los-ttc"))) == []
    data = _crossing(True, 1.0, "los-ttc")
    data["obstacles"] = [{"start": {"x": -8.0, "y": 0.3}, "velocity": {"x": 1.0, "y": 0.0}}]
    (line,) = scenario_warnings(scenario_from_dict(data))
    assert line.startswith("obstacles.0: overtakes the robot at 2 times the robot's speed;")
    assert "1 of 200 such trials (0 %)" in line and "0 in contact (los-ttc," in line


def test_a_slow_crossing_and_one_from_the_right_get_no_encounter_warning():
    assert scenario_warnings(scenario_from_dict(_crossing(True, 0.5))) == []
    assert scenario_warnings(scenario_from_dict(_crossing(False, 0.75))) == []
    # los-side sees from R like every method: it picks the thesis's side, and loses none either
    assert scenario_warnings(scenario_from_dict(_crossing(False, 0.75, "los-side"))) == []
    # los-near picks the side with the smaller |eta|: from the right it loses them
    (line,) = scenario_warnings(scenario_from_dict(_crossing(False, 0.75, "los-near")))
    assert "crosses from the right" in line and "129 of 200" in line


def test_an_obstacle_that_never_comes_within_the_detection_radius_gets_no_line():
    far = _crossing(True, 1.0)
    far["obstacles"][0]["start"]["x"] = 40.0  # crosses y = 0 far ahead
    far["duration"] = 10.0  # the robot reaches x = 5 m; the obstacle crosses y = 0 at x = 40
    assert scenario_warnings(scenario_from_dict(far)) == []


def test_a_pursuer_twice_as_fast_on_a_circle_warns(hold_course):
    data = copy.deepcopy(hold_course)
    data["path"] = {"kind": "circle", "radius": 3.0, "center": {"x": 0, "y": 3}}
    data["obstacles"] = [{"start": {"x": 4, "y": 0}, "kind": "pursuit", "speed": 1.0}]
    lines = scenario_warnings(scenario_from_dict(data))
    assert any(w.startswith("obstacles.0: pursues the robot at 2 times") for w in lines), lines
    assert any("speed 1 m/s is not below the robot's 0.5 m/s" in w for w in lines), lines


def test_a_position_based_method_gets_no_los_benchmark_line():
    assert scenario_warnings(scenario_from_dict(_crossing(True, 1.0, "orca"))) == []


def test_a_sweep_says_which_points_are_encounters_the_law_loses(tmp_path):
    import yaml

    from losavoid.experiments.sweep_warnings import sweep_warnings
    from losavoid.experiments.trials import load_plan

    base = _crossing(True, 1.0)
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    (tmp_path / "sweep.yaml").write_text(
        "name: s\nbase: base.yaml\naxes:\n  obstacles.0.velocity.y: {values: [-0.125, -0.5]}\n"
        "  avoidance.gain: {values: [1.0, 2.0]}\ntrials: 3\nseed: 1\n"
    )
    lines = sweep_warnings(load_plan(tmp_path / "sweep.yaml"))
    bench = [w for w in lines if "benchmark" in w]
    assert len(bench) == 1, lines
    assert bench[0].startswith("2 of 4 points (obstacles.0.velocity.y=-0.5, avoidance.gain=1;")
    assert "crosses from the left at 1 times" in bench[0]
    assert all("-0.125" not in w for w in lines)
