"""Sweep files: validation (one line naming the field), parameters, derived axes, seeding."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from losavoid.cli.app import app
from losavoid.experiments.sweep import (
    apply_overrides,
    build_scenario,
    compute_chunk,
    load_plan,
    make_plan,
    trial_parameters,
    trial_seed,
)
from losavoid.experiments.sweep_spec import SweepSpecError, parse_spec
from losavoid.scenario import load_scenario
from losavoid.sim.engine import simulate
from test_sweep_common import TINY, write_spec


def _with(**changes):
    return {**TINY, **changes}


BAD = [
    # (change to TINY, text the error line must contain)
    (
        {"axes": {"avoidance.gian": {"values": [1.0]}}},
        "axes.avoidance.gian: unknown parameter path",
    ),
    ({"axes": {"obstacles.3.speed_ratio": {"values": [1.0]}}}, "axes.obstacles.3.speed_ratio"),
    ({"axes": {"avoidance.gain": {"values": []}}}, "axes.avoidance.gain: empty axis"),
    ({"axes": {"avoidance.gain": {"choice": {"values": []}}}}, "axes.avoidance.gain.choice"),
    ({"axes": {}}, "axes: "),
    ({"trials": -3}, "trials: Input should be greater than or equal to 1 (got -3)"),
    ({"seed": -1}, "seed: "),
    ({"chunk_size": 0}, "chunk_size: "),
    ({"axes": {"avoidance.gain": {"values": [1.0, -2.0]}}}, "axes.avoidance.gain: value -2.0"),
    ({"axes": {"avoidance.gain": {"uniform": {"low": 2, "high": 1}}}}, "axes.avoidance.gain"),
    (
        {"axes": {"avoidance.gain": {"values": [1], "uniform": {"low": 1, "high": 2}}}},
        "exactly one",
    ),
    ({"axes": {"avoidance": {"values": [1.0]}}}, "axes.avoidance: unknown parameter path"),
    ({"fixed": {"robot.sped": 1.0}}, "fixed.robot.sped: unknown parameter path"),
    ({"seeds": 3}, "seeds: Extra inputs are not permitted"),
    ({"base": "thesis-9"}, "base: cannot load scenario 'thesis-9'"),
    ({"axes": {"avoidance.gain": {"values": [1, "a"]}}}, "axes.avoidance.gain: values mixes"),
]


@pytest.mark.parametrize(("change", "expected"), BAD)
def test_bad_sweep_files_give_one_line_naming_the_field(tmp_path, change, expected):
    path = write_spec(tmp_path, **change)
    with pytest.raises(SweepSpecError) as info:
        load_plan(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert expected in msg, msg
    assert msg.startswith(str(path))


def test_cli_reports_bad_file_on_one_line_and_exit_code_2(tmp_path):
    path = write_spec(tmp_path, trials=-1)
    result = CliRunner().invoke(app, ["sweep", str(path), "--out", str(tmp_path / "r.parquet")])
    assert result.exit_code == 2
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "trials" in lines[0], result.output
    assert not (tmp_path / "r.parquet").exists()


def test_grid_points_and_trial_layout():
    plan = make_plan(parse_spec(_with()))
    assert plan.grid_shape == (2, 2) and plan.n_points == 4
    assert plan.n_trials == 4 * TINY["trials"] and plan.n_chunks == math.ceil(24 / 5)
    cols, overrides = trial_parameters(plan, np.arange(plan.n_trials))
    # the last grid axis varies fastest; trial i belongs to point i // trials
    assert cols["obstacles.0.speed_ratio"][:12] == [0.5] * 12
    assert cols["avoidance.gain"][:6] == [1.0] * 6 and cols["avoidance.gain"][6:12] == [2.0] * 6
    assert overrides[0]["duration"] == 2.0  # fixed overrides go with every trial


def test_drawn_parameters_and_seeds_depend_only_on_trial_index():
    plan = make_plan(parse_spec(_with()))
    all_cols, _ = trial_parameters(plan, np.arange(plan.n_trials))
    some = np.array([17, 3, 9])
    cols, _ = trial_parameters(plan, some)
    want = [all_cols["obstacles.0.miss_distance"][i] for i in some]
    assert list(cols["obstacles.0.miss_distance"]) == want
    # the draw is the first of default_rng(SeedSequence(root, spawn_key=(i,)))
    rng = np.random.default_rng(np.random.SeedSequence(TINY["seed"], spawn_key=(17,)))
    assert want[0] == rng.uniform(-0.4, 0.4)


def test_chunking_does_not_change_rows():
    small = make_plan(parse_spec(_with(chunk_size=5)))
    big = make_plan(parse_spec(_with(chunk_size=24)))
    whole = compute_chunk(big, 0).to_pandas()
    parts = [compute_chunk(small, c).to_pandas() for c in range(small.n_chunks)]
    import pandas as pd

    pd.testing.assert_frame_equal(pd.concat(parts, ignore_index=True), whole)


GRID_ONLY = {k: v for k, v in TINY["axes"].items() if "values" in v}


@pytest.mark.parametrize("axes", [TINY["axes"], GRID_ONLY], ids=["drawn", "grid-tiled"])
def test_batched_rows_equal_single_runs_to_1e12(axes):
    plan = make_plan(parse_spec(_with(axes=axes, trials=3)))
    table = compute_chunk(plan, 1).to_pandas()
    assert table["point"].nunique() >= 2  # the chunk spans grid points
    _, overrides = trial_parameters(plan, table["trial"].to_numpy())
    for row, over in zip(table.itertuples(index=False), overrides, strict=True):
        scenario = build_scenario(plan.base, over)
        single = simulate(scenario, seeds=[trial_seed(TINY["seed"], row.trial)], record=False)
        for name, value in single.metrics.items():
            got, want = getattr(row, name), value[0]
            if isinstance(want, np.bool_):
                assert got == want
            elif np.isnan(want):
                assert np.isnan(got)
            else:
                assert abs(got - want) <= 1e-12, name
        assert row.seed == trial_seed(TINY["seed"], row.trial).generate_state(1, np.uint64)[0]


def test_speed_ratio_keeps_heading_and_uses_trial_robot_speed():
    base = load_scenario("thesis-4").model_dump(mode="json")
    out = apply_overrides(base, {"robot.speed": 0.4, "obstacles.0.speed_ratio": 1.5})
    v = out["obstacles"][0]["velocity"]
    assert math.hypot(v["x"], v["y"]) == pytest.approx(0.6)
    assert math.atan2(v["y"], v["x"]) == pytest.approx(-math.pi / 2)
    out = apply_overrides(base, {"obstacles.0.heading": 0.3, "obstacles.0.speed": 2.0})
    v = out["obstacles"][0]["velocity"]
    assert (v["x"], v["y"]) == pytest.approx((2 * math.cos(0.3), 2 * math.sin(0.3)))
    assert base["obstacles"][0]["velocity"]["y"] == -0.25  # the base is not touched


def test_collision_course_placement_meets_the_robot():
    base = load_scenario("thesis-4").model_dump(mode="json")
    t = 6.0
    out = apply_overrides(
        base,
        {
            "obstacles.0.heading": 2.0,
            "obstacles.0.collision_time": t,
            "obstacles.0.miss_distance": 0.2,
        },
    )
    r, ob = out["robot"], out["obstacles"][0]
    psi = r["start"]["heading"]
    rx = r["start"]["x"] + r["speed"] * t * math.cos(psi)
    ry = r["start"]["y"] + r["speed"] * t * math.sin(psi)
    ox = ob["start"]["x"] + ob["velocity"]["x"] * t
    oy = ob["start"]["y"] + ob["velocity"]["y"] * t
    # the obstacle passes 0.2 m to the robot's left of where the robot would be
    assert (ox - rx, oy - ry) == pytest.approx((-0.2 * math.sin(psi), 0.2 * math.cos(psi)))


def test_speed_ratio_of_a_static_obstacle_needs_a_heading(tmp_path):
    path = write_spec(
        tmp_path,
        base="thesis-2",
        fixed={"duration": 2.0},
        axes={"obstacles.0.speed_ratio": {"values": [0.5]}},
    )
    with pytest.raises(SweepSpecError, match=r"obstacles\.0\.heading"):
        load_plan(path)
    data = yaml.safe_load(path.read_text())
    data["fixed"]["obstacles.0.heading"] = 1.0
    path.write_text(yaml.safe_dump(data))
    assert load_plan(path).n_trials == TINY["trials"]


def test_drawn_value_that_breaks_the_scenario_names_its_path():
    spec = parse_spec(_with(axes={"avoidance.gain": {"normal": {"mean": 0.0, "std": 1.0}}}))
    with pytest.raises(SweepSpecError, match=r"avoidance\.gain: Input should be greater than 0"):
        plan = make_plan(spec)  # trial 0 is checked up front; the others when they run
        for c in range(plan.n_chunks):
            compute_chunk(plan, c)


@pytest.mark.parametrize("root", [0, 11, 2**32 + 5, 2**70 + 3])
def test_vectorised_seeding_equals_numpy_seedsequence(root):
    from losavoid.experiments import seeding
    from losavoid.experiments.sweep import trial_seeding

    trials = np.array([0, 1, 7, 4096, 123_456, 2**32 - 1])
    keys = seeding.trial_keys(root, trials)
    gens = seeding.TrialGenerators(root, trials)
    for j, t in enumerate(trials):
        seq = np.random.SeedSequence(root, spawn_key=(int(t),))
        assert keys[j] == seq.generate_state(1, np.uint64)[0]
        want = np.random.default_rng(seq)
        got = gens[j]
        assert got.uniform(-1, 2) == want.uniform(-1, 2)
        assert got.normal(0.5, 2.0) == want.normal(0.5, 2.0)
        assert got.choice(5, p=[0.1, 0.2, 0.3, 0.2, 0.2]) == want.choice(
            5, p=[0.1, 0.2, 0.3, 0.2, 0.2]
        )
    # beyond 2**32 trials the vectorised path declines and numpy's objects are used
    big = np.array([2**32, 2**40 + 1])
    assert not seeding.check_against_numpy(root, big)
    k, g = trial_seeding(root, big)
    seq = np.random.SeedSequence(root, spawn_key=(2**40 + 1,))
    assert k[1] == seq.generate_state(1, np.uint64)[0]
    assert g[1].random() == np.random.default_rng(seq).random()


def test_building_over_the_base_scenario_equals_full_validation():
    from losavoid.scenario import Scenario

    base = load_scenario("thesis-4")
    tree = base.model_dump(mode="json")
    over = {"avoidance.gain": 2.5, "obstacles.0.speed_ratio": 1.2, "obstacles.0.heading": 0.4}
    fast = build_scenario(base, over)
    full = Scenario.model_validate(apply_overrides(tree, over))
    assert fast == full and fast.model_dump() == full.model_dump()
    # validators of the changed model and of the whole scenario still run
    with pytest.raises(SweepSpecError, match="speed_limits"):
        build_scenario(base, {"robot.speed_limits": [1.0, 0.5]})
    with pytest.raises(SweepSpecError, match=r"dt 0\.01 > duration 0\.001"):
        build_scenario(base, {"duration": 0.001})
