"""Non-finite physics is reported in one line; summaries are strict JSON; figures never hang."""

import json

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from helpers import with_changes
from losavoid.cli.app import app
from losavoid.io.atomic import dumps_strict
from losavoid.runs import NonFiniteError, run_scenario
from losavoid.scenario import scenario_from_dict
from losavoid.sim.sensors import range_to_surface

runner = CliRunner()


def _with(base: dict, **changes) -> dict:
    return with_changes(json.loads(json.dumps(base)), **changes)  # a deep copy, changed


def _strict(text: str):
    def refuse(c):
        raise AssertionError(f"not strict JSON: {c}")

    return json.loads(text, parse_constant=refuse)


def test_a_pursuer_at_1e300_m_per_s_is_reported(hold_course):
    data = _with(hold_course, duration=2.0)
    data["obstacles"] = [{"start": {"x": 4.0, "y": 0.1}, "kind": "pursuit", "speed": 1e300}]
    with pytest.raises(NonFiniteError, match=r"non-finite at t = [0-9.]+ s \(step \d+\): \w+ ="):
        run_scenario(scenario_from_dict(data))


def test_the_cli_reports_it_in_one_line(tmp_path, hold_course):
    data = _with(hold_course, duration=2.0)
    data["obstacles"] = [{"start": {"x": 4.0, "y": 0.1}, "kind": "pursuit", "speed": 1e300}]
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(data))
    res = runner.invoke(app, ["run", str(p), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "non-finite" in lines[0]
    assert not (tmp_path / "o").exists()  # nothing half-written


def test_ranges_do_not_overflow():
    assert range_to_surface(1e200, 1e200, 0.0) == pytest.approx(np.sqrt(2) * 1e200)
    assert np.isfinite(range_to_surface(1e300, -1e300, 1.0))


def test_a_far_obstacle_gives_finite_metrics_and_strict_json(tmp_path, hold_course):
    data = _with(hold_course, duration=2.0)
    data["obstacles"] = [{"start": {"x": 1e200, "y": 1e200}}]
    run = run_scenario(scenario_from_dict(data))
    assert run.summary["min_distance"] == pytest.approx(np.sqrt(2) * 1e200, rel=1e-6)
    _strict(dumps_strict(run.summary))


def test_strict_json_turns_non_finite_values_into_null():
    doc = _strict(
        dumps_strict({"a": float("inf"), "b": [np.float64("nan"), 1.5], "c": np.int64(3)})
    )
    assert doc == {"a": None, "b": [None, 1.5], "c": 3}


@pytest.mark.timeout(120)
@pytest.mark.parametrize("field", ["safety_distance", "avoidance__detection_radius", "radius"])
def test_huge_radii_do_not_stall_the_figure(tmp_path, hold_course, field):
    data = _with(hold_course, duration=1.0)
    if field == "radius":
        data["obstacles"][0]["radius"] = 1e300
    else:
        data = _with(data, **{field: 1e300})
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(data))
    res = runner.invoke(app, ["run", str(p), "--out", str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "o" / "run.png").stat().st_size > 10_000
    _strict((tmp_path / "o" / "summary.json").read_text())
