"""Scenario files: the schema, the built-ins, and one-line errors naming field and value."""

import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from losavoid.scenario import ScenarioError, builtin_names, load_scenario, scenario_from_dict

GOOD = {
    "name": "x",
    "duration": 5.0,
    "dt": 0.01,
    "robot": {"start": {"x": 0, "y": 0, "heading": 0.0}, "speed": 0.5},
    "path": {"kind": "line", "start": {"x": 0, "y": 0}, "heading": 0.0},
    "obstacles": [{"start": {"x": 3, "y": 0}}],
}


def _with(change):
    import copy

    d = copy.deepcopy(GOOD)
    change(d)
    return d


BAD = [
    (lambda d: d.update(colour="red"), "colour", "Extra inputs are not permitted"),
    (lambda d: d.update(dt=-0.01), "dt", "-0.01"),
    (lambda d: d["robot"].pop("start"), "robot.start", "Field required"),
    (lambda d: d["robot"]["start"].update(x="abc"), "robot.start.x", "'abc'"),
    (lambda d: d["path"].update(heading="north"), "path.heading", "'north'"),
    (lambda d: d["path"].update(kind="spiral"), "path", "spiral"),
    (
        lambda d: (
            d["avoidance"].update(release_radius=0.5)
            if "avoidance" in d
            else d.update(avoidance={"detection_radius": 2.0, "release_radius": 0.5})
        ),
        "avoidance",
        "release_radius 0.5 < detection_radius 2.0",
    ),
    (lambda d: d.update(obstacles=[]), "obstacles", "at least 1"),
    (
        lambda d: d["robot"]["start"].update(heading=float("nan")),
        "robot.start.heading",
        "finite number",
    ),
    (
        lambda d: d["obstacles"][0]["start"].update(x=float("inf")),
        "obstacles.0.start.x",
        "finite number",
    ),
    (lambda d: d["obstacles"][0].update(kind="pursuit"), "obstacles.0", "needs 'speed'"),
]


@pytest.mark.parametrize(("change", "field", "text"), BAD)
def test_bad_scenarios_name_the_field_and_value(change, field, text):
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(_with(change), "file.yaml")
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(f"file.yaml: {field}")
    assert text in msg


def test_builtins_load_and_include_the_thesis_cases():
    names = builtin_names()
    assert {"thesis-1", "thesis-2", "thesis-3", "thesis-4"} <= set(names)
    for n in names:
        assert load_scenario(n).name == n


def test_unknown_name_and_bad_yaml(tmp_path):
    with pytest.raises(ScenarioError, match="no such file or built-in"):
        load_scenario("thesis-9")
    f = tmp_path / "bad.yaml"
    f.write_text("duration: [1, 2\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(f)
    with pytest.raises(ScenarioError, match=r"bad.yaml: not valid YAML at line 2: "):
        load_scenario(f)
    f.write_text("- 1\n- 2\n")
    with pytest.raises(ScenarioError, match="expected a mapping"):
        load_scenario(f)
    with pytest.raises(ScenarioError, match="cannot read: Is a directory"):
        load_scenario(tmp_path)


@given(
    st.dictionaries(
        st.sampled_from(["dt", "duration", "safety_distance", "name", "zzz"]),
        st.one_of(st.floats(allow_nan=True), st.text(max_size=5), st.none(), st.integers(-5, 5)),
    )
)
def test_fuzzed_top_level_values_never_crash_the_loader(extra):
    d = {**GOOD, **extra}
    try:
        scenario_from_dict(d, "f")
    except ScenarioError as err:
        assert "\n" not in str(err) and str(err).startswith("f: ")


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (lambda d: d.update(colour="red"), "colour"),
        (lambda d: d.update(dt=-1), "dt"),
        (lambda d: d["robot"].pop("start"), "robot.start"),
        (lambda d: d["robot"].update(speed="fast"), "robot.speed"),
    ],
)
def test_cli_bad_file_exit_code_2_one_line(tmp_path, change, field):
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(_with(change)))
    proc = subprocess.run(
        [sys.executable, "-m", "losavoid.cli.app", "run", str(f), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert field in lines[0] and "Traceback" not in proc.stderr
    assert not (tmp_path / "o").exists()


def test_example_scenario_files_in_docs_are_valid():
    for f in Path(__file__).parents[1].glob("examples/*.scenario.yaml"):
        load_scenario(f)
