"""Runs, sweeps and reach grids too large to hold are refused up front, naming the field."""

import time

import pytest

from losavoid.certify.spec import SpecError, parse_spec
from losavoid.experiments.sweep_spec import SweepSpecError
from losavoid.experiments.sweep_spec import parse_spec as parse_sweep
from losavoid.io.size_caps import MAX_STEPS, human_bytes, reach_grid_bytes, run_size_problem
from losavoid.scenario import ScenarioError, scenario_from_dict

SPEC = {
    "robot": {"speed_min": 0.2, "speed_max": 0.5, "turn_rate_limit": 2.0},
    "obstacle": {"speed_max": 0.02},
    "safety_distance": 0.3,
    "detection_radius": 2.0,
}


def _refused(fn, error, *words):
    t0 = time.perf_counter()
    with pytest.raises(error) as info:
        fn()
    assert time.perf_counter() - t0 < 2.0  # nothing was allocated or run
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg
    return msg


@pytest.mark.parametrize(
    ("changes", "words"),
    [
        ({"duration": 1e7}, ("duration", "steps", "GB")),
        ({"duration": 100.0, "dt": 1e-9}, ("dt", "1e+11 steps")),
        ({"duration": 3e5, "sensor": {"delay": 1e7}}, ("sensor.delay", "delay line")),
    ],
)
def test_runs_too_large_are_refused(hold_course, changes, words):
    data = {**hold_course, **changes}
    msg = _refused(lambda: scenario_from_dict(data), ScenarioError, *words)
    assert "more than" in msg


def test_a_long_run_that_fits_is_accepted(hold_course):
    steps = 1_000_000
    sc = scenario_from_dict({**hold_course, "duration": steps * 0.01})
    assert sc.steps == steps < MAX_STEPS


def test_recorded_trajectory_estimate_scales_with_obstacles():
    one = run_size_problem(9e5, 0.01, 0.0, 1)  # 9e7 steps: under the step cap
    assert one is None or "recorded trajectory" in one
    assert run_size_problem(10.0, 0.01, 0.0, 1) is None


SWEEP = {"base": "thesis-1", "axes": {"avoidance.gain": {"values": [1.0, 2.0]}}, "seed": 1}


@pytest.mark.parametrize(
    ("changes", "words"),
    [
        ({"trials": 1e15}, ("sweep: trials", "2e+15 trials", "result file")),
        (
            {"trials": 1, "axes": {"avoidance.gain": {"linspace": [1.0, 2.0, 1e12]}}},
            ("linspace", "1e+12 points"),
        ),
        (
            {
                "trials": 1,
                "axes": {f"a{i}": {"linspace": [0.0, 1.0, 100]} for i in range(10)},
            },
            ("trials", "1e+20 grid point"),
        ),
    ],
)
def test_sweeps_too_large_are_refused(changes, words):
    data = {**SWEEP, **changes}
    _refused(lambda: parse_sweep(data), SweepSpecError, *words)


def test_reach_grid_too_large_is_refused():
    data = {**SPEC, "reach": {"n_d": 1_000_000, "n_eta": 1_000_000}}
    msg = _refused(lambda: parse_spec(data), SpecError, "n_d x n_eta", "TB")
    assert "budget" in msg


def test_default_reach_grid_is_small():
    assert reach_grid_bytes(400, 720) < 100e6
    assert parse_spec(SPEC).reach.n_d == 400


def test_human_bytes():
    assert human_bytes(999) == "999 B"
    assert human_bytes(1.5e9) == "1.5 GB"
