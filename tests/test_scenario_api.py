"""The Python API's way to change a scenario: validated, named errors, the file's warnings."""

import pytest

from losavoid.runs import run_scenario
from losavoid.scenario import ScenarioError, load_scenario


def test_with_changes_applies_dotted_paths_and_leaves_the_original():
    sc = load_scenario("thesis-2")
    new = sc.with_changes({"avoidance.gain": 2.0, "obstacles.0.velocity.x": -0.1})
    assert new.avoidance.gain == 2.0 and new.obstacles[0].velocity.x == -0.1
    assert sc.avoidance.gain == 1.5 and sc.obstacles[0].velocity.x == 0.0
    line = new.with_changes({"path": {"kind": "line", "heading": 0.5}})
    assert line.path.kind == "line" and line.path.heading == 0.5


@pytest.mark.parametrize(
    ("changes", "words"),
    [
        ({"avoidance.gain": -5}, "avoidance.gain: Input should be greater than 0 (got -5)"),
        ({"avoidance.gian": 2}, "avoidance.gian: no such key"),
        ({"obstacles.3.radius": 1.0}, "obstacles.3: no such key (known here: 0..0)"),
    ],
)
def test_with_changes_refuses_a_bad_value_or_a_typo_naming_the_field(changes, words):
    with pytest.raises(ScenarioError, match="with_changes") as err:
        load_scenario("thesis-2").with_changes(changes)
    assert words in str(err.value)


def test_model_copy_with_an_update_is_validated_too():
    sc = load_scenario("thesis-2")
    with pytest.raises(ScenarioError, match="duration"):
        sc.model_copy(update={"duration": -1.0})
    assert sc.model_copy(update={"duration": 6.0}).duration == 6.0
    assert sc.model_copy() == sc


def test_a_run_from_the_api_carries_the_scenarios_warnings():
    sc = load_scenario("thesis-2").with_changes({"robot.start.heading": 90.0, "duration": 2.0})
    assert any(
        w.startswith("robot.start.heading: 90 rad") for w in run_scenario(sc).summary["warnings"]
    )
