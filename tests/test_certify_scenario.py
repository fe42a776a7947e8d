"""`losavoid certify` on a scenario: one robot, one file; the designed gain written back."""

import json
import math
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from helpers import scenario_with
from losavoid.certify import design, theorem
from losavoid.certify import run as certify_command_mod
from losavoid.certify.scenario_spec import (
    load_certify_input,
    proof_constants,
    scenario_obstacle_speed,
    spec_from_scenario,
    speed_floor,
    write_gain,
)
from losavoid.certify.spec import SpecError
from losavoid.cli.app import app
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
    assert scenario_obstacle_speed(sc) == pytest.approx(0.25, abs=1e-6)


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
    assert json.loads(res.output)["law"]["gain"] == 0.997  # examples/certify-small-robot.yaml


def test_a_robot_that_may_stop_is_certified_with_a_named_speed_floor():
    """thesis-3 (speed_limits [0, 0.7], a line path) once stopped with "certify needs a minimum
    speed > 0"; now the verdict says how the minimum speed is treated and the spec uses it."""
    res = runner.invoke(app, ["certify", "thesis-3", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert "robot.speed_limits [0.25, 0.7]" in out["speed_floor"]
    sc = load_scenario("thesis-3")
    assert spec_from_scenario(sc).robot.speed_min == 0.25
    hold = scenario_with("thesis-3", path={"kind": "none"})
    floor, note = speed_floor(hold)
    assert floor == 0.5 and "sound for this scenario" in note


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


SMALL_ROBOT = FIRST_HOUR.parent / "small-robot.yaml"


def _small_designs(monkeypatch, grid):
    """Replace the (slow, separately tested) searches by small real ones on ``grid`` cells."""
    real_theorem, real_reach = design.design_theorem, design.design_reach
    monkeypatch.setattr(
        design,
        "design_theorem",
        lambda spec, v, o: real_theorem(spec, v, o, grid_n=10, maxiter=20),
    )
    monkeypatch.setattr(
        design,
        "design_reach",
        lambda spec, **kw: real_reach(
            spec, k_range=(0.5, 2.0), n_scan=2, coarse=grid, final=grid, refine_evals=1, **kw
        ),
    )
    assert certify_command_mod.design_mod is design


def test_write_gain_writes_a_gain_only_when_its_certificate_covers_the_scenario(
    tmp_path, monkeypatch
):
    """--design --write-gain writes the reachability design's k when that certificate covers the
    scenario's obstacles (here a static disc) at every entry angle, and says what it covers."""
    _small_designs(monkeypatch, (60, 120))
    path = tmp_path / "s.yaml"
    shutil.copy(SMALL_ROBOT, path)
    res = runner.invoke(app, ["certify", str(path), "--design", "--write-gain", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    d = out["design"]["reach"]
    assert d["details"]["certified"] and d["value"] >= 0.0
    k = d["law"]["gain"]
    assert out["wrote_gain"]["gain"] == k and out["wrote_gain"]["certificate"] == "reach"
    assert "every entry angle" in out["wrote_gain"]["covers"]
    assert load_scenario(path).avoidance.gain == pytest.approx(k)


def test_write_gain_refuses_a_gain_that_certifies_nothing(tmp_path, monkeypatch):
    """The first-hour scenario: no gain certifies even a static obstacle (its b is too wide):
    the file is left as it was, one error line says why, exit code 1 (it once wrote k = 0.1)."""
    _small_designs(monkeypatch, (24, 48))
    path = tmp_path / "s.yaml"
    shutil.copy(FIRST_HOUR, path)
    before = path.read_bytes()
    res = runner.invoke(app, ["certify", str(path), "--design", "--write-gain"])
    assert res.exit_code == 1, res.output
    errors = [line for line in res.output.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "not changed" in errors[0], res.output
    assert "none certifies even a static obstacle" in res.output
    assert "Design: no gain in [0.5, 2] 1/s certifies even a static obstacle." in res.output
    assert path.read_bytes() == before
    assert "wrote avoidance.gain" not in res.output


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


def test_write_gain_keeps_a_file_whose_lists_start_at_their_keys_column(tmp_path):
    """yaml.safe_dump writes ``obstacles:\\n- start: ...`` (dash at the key's column): writing
    the gain once produced a file with every mapping at indent 0 (robot: None)."""
    import yaml

    from losavoid.certify.scenario_spec import write_gain

    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(load_scenario(FIRST_HOUR).model_dump(mode="json")))
    write_gain(path, 0.8)
    sc = load_scenario(path)
    assert sc.avoidance.gain == 0.8 and sc.robot.speed == 0.5 and len(sc.obstacles) == 2
