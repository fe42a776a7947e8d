"""`losavoid certify` on a scenario: one robot, one file; the designed gain written back."""

import json
import math
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from losavoid.certify import command as certify_command_mod
from losavoid.certify import design, theorem
from losavoid.certify.scenario_spec import (
    load_certify_input,
    obstacle_speed_max,
    proof_constants,
    spec_from_scenario,
    write_gain,
)
from losavoid.certify.spec import SpecError
from losavoid.cli import app
from losavoid.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parents[1]
FIRST_HOUR = ROOT / "examples" / "first-hour-l-path.yaml"
SPEC = ROOT / "examples" / "certify-small-robot.yaml"
runner = CliRunner()


def test_spec_from_scenario_takes_each_quantity_from_its_key():
    sc = load_scenario(FIRST_HOUR)
    spec = spec_from_scenario(sc)
    r = spec.robot
    assert (r.speed_min, r.speed_max) == tuple(sc.robot.speed_limits)
    assert r.turn_rate_limit == sc.robot.turn_rate_limit
    assert r.tracking_turn_rate_bound == sc.follower.turn_rate_limit == 0.5
    assert r.turn_rate_error == r.speed_error == 0.0
    assert spec.obstacle.speed_max == 0.4  # the walker; the disc is static
    assert spec.safety_distance == sc.safety_distance
    assert spec.detection_radius == sc.avoidance.detection_radius
    assert spec.law.gain == sc.avoidance.gain


def test_obstacle_speed_max_over_kinds():
    sc = load_scenario("thesis-3")  # constant velocity (0.176777, -0.176777)
    assert obstacle_speed_max(sc) == pytest.approx(0.25, abs=1e-6)


def test_proof_constants_keep_the_gain_and_find_a_feasible_point_when_one_exists():
    """The spec example's robot without tracking disturbance (b = dpsi = 0): at k = 5 1/s the
    printed theorem is feasible, and the constants chosen for that k certify a positive Vo_max,
    which theorem.evaluate confirms at half that speed."""
    from losavoid.certify.spec import load_spec

    spec = load_spec(SPEC)
    quiet = spec.robot.model_copy(update={"tracking_turn_rate_bound": 0.0, "turn_rate_error": 0.0})
    spec = spec.model_copy(update={"robot": quiet})
    law = proof_constants(spec, 5.0, n=121)
    assert law.gain == 5.0 and law.dd > 0 and law.cd > 0 and law.lambda_v > 0
    val, viol, _ = design.theorem_design_values(
        spec, math.log10(5.0), math.log10(law.dd), math.log10(law.cd), "as_printed", "vo_max"
    )
    assert float(viol) <= 0 and float(val) > 0  # feasible, certifies a moving obstacle
    rep = theorem.evaluate(spec.with_obstacle_speed(0.5 * float(val)), law).to_dict()
    assert rep["holds"]["as_printed"], rep["conditions"]


def test_cli_certifies_a_scenario_file(tmp_path):
    res = runner.invoke(app, ["certify", str(FIRST_HOUR), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["law"]["gain"] == 1.5 and "conditions" in out


def test_cli_spec_files_still_work():
    res = runner.invoke(app, ["certify", str(SPEC), "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["law"]["gain"] == 1.2


def test_builtin_with_zero_minimum_speed_names_the_field():
    res = runner.invoke(app, ["certify", "thesis-3"])
    assert res.exit_code == 2
    assert "thesis-3: robot.speed_limits: certify needs a minimum speed > 0" in res.output
    assert "[0.0, 0.7]" in res.output


def test_unknown_source_is_one_line():
    with pytest.raises(SpecError, match="no such file or built-in scenario"):
        load_certify_input("nope.yaml")


def test_write_gain_keeps_comments_and_layout(tmp_path):
    path = tmp_path / "s.yaml"
    shutil.copy(FIRST_HOUR, path)
    before = path.read_text().splitlines()
    write_gain(path, 2.75)
    after = path.read_text().splitlines()
    assert load_scenario(path).avoidance.gain == 2.75
    changed = [(a, b) for a, b in zip(before, after, strict=True) if a != b]
    assert len(changed) == 1 and "gain: 2.75" in changed[0][1]
    assert [p.name for p in tmp_path.iterdir()] == ["s.yaml"]


def test_write_gain_that_breaks_the_scenario_loses_nothing(tmp_path):
    path = tmp_path / "s.yaml"
    shutil.copy(FIRST_HOUR, path)
    original = path.read_bytes()
    with pytest.raises(ScenarioError, match=r"avoidance\.gain"):
        write_gain(path, -1.0)
    assert path.read_bytes() == original
    assert [p.name for p in tmp_path.iterdir()] == ["s.yaml"]


def test_cli_design_writes_the_reach_gain_back(tmp_path, monkeypatch):
    """The wiring: --design --write-gain puts the reachability design's k into the file.

    The (slow, separately tested) searches are replaced by small real ones.
    """
    real_theorem, real_reach = design.design_theorem, design.design_reach
    monkeypatch.setattr(
        design,
        "design_theorem",
        lambda spec, v, o: real_theorem(spec, v, o, grid_n=10, maxiter=20),
    )
    monkeypatch.setattr(
        design,
        "design_reach",
        lambda spec: real_reach(spec, n_scan=3, coarse=(24, 48), final=(24, 48), refine_evals=1),
    )
    assert certify_command_mod.design_mod is design
    path = tmp_path / "s.yaml"
    shutil.copy(FIRST_HOUR, path)
    res = runner.invoke(app, ["certify", str(path), "--design", "--write-gain", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    k = out["design"]["reach"]["law"]["gain"]
    assert out["wrote_gain"] == {"file": str(path), "gain": k, "certificate": "reach"}
    assert load_scenario(path).avoidance.gain == pytest.approx(k)


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--write-gain"], "--write-gain: needs --design"),
        (["--write-gain", "--design"], "is not a scenario file"),
    ],
)
def test_write_gain_refuses_what_it_cannot_write(args, words):
    res = runner.invoke(app, ["certify", str(SPEC), *args])
    assert res.exit_code == 2 and words in res.output
