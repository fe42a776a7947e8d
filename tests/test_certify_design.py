"""Gain design: the optimiser's optimum is feasible, beats the dense grid and random search."""

from __future__ import annotations

import numpy as np
import pytest

from losavoid.certify import design, theorem
from losavoid.certify.spec import parse_spec

# docs/theory.md gap 4's robot
SMALL = {
    "robot": {
        "speed_min": 0.1,
        "speed_max": 0.3,
        "turn_rate_limit": 2.0,
        "tracking_turn_rate_bound": 0.02,
        "turn_rate_error": 0.01,
    },
    "obstacle": {"speed_max": 0.002},
    "safety_distance": 0.3,
    "detection_radius": 1.5,
}


# the small robot with a large tracking disturbance (b = 0.2 rad/s, dpsi = 0.05 rad/s)
LARGE_DISTURBANCE = {
    **SMALL,
    "robot": {
        **SMALL["robot"],
        "tracking_turn_rate_bound": 0.2,
        "turn_rate_error": 0.05,
        "speed_min": 0.2,
        "speed_max": 0.5,
    },
    "detection_radius": 2.0,
}


@pytest.fixture(scope="module")
def spec():
    return parse_spec(SMALL)


@pytest.mark.parametrize("version", ["as_printed", "corrected"])
def test_theorem_design_vo_max(spec, version):
    res = design.design_theorem(spec, version, "vo_max", grid_n=40, maxiter=150)
    assert res.law is not None and res.value > 0
    assert res.value >= res.grid_value
    # the designed gains satisfy every other condition, checked by theorem.evaluate,
    # and (2.21) holds just below the designed speed, fails just above
    for vo, ok in ((res.value * (1 - 1e-6), True), (res.value * (1 + 1e-6), False)):
        rep = theorem.evaluate(design.apply_design(spec.with_obstacle_speed(vo), res))
        assert rep.holds[version] is ok
    # no random feasible point in the box does better
    rng = np.random.default_rng(0)
    pts = [rng.uniform(lo, hi, 200_000) for lo, hi in design.BOUNDS_LOG10.values()]
    val, viol, _ = design.theorem_design_values(spec, *pts, version, "vo_max")
    assert np.max(np.where(viol <= 0, val, -np.inf)) <= res.value * (1 + 1e-9)


def test_corrected_never_beats_printed(spec):
    a = design.design_theorem(spec, "as_printed", "vo_max", grid_n=30, maxiter=100)
    b = design.design_theorem(spec, "corrected", "vo_max", grid_n=30, maxiter=100)
    assert b.value <= a.value


def test_theorem_design_eta0(spec):
    res = design.design_theorem(spec, "as_printed", "eta0", grid_n=40, maxiter=150)
    assert res.law is not None
    rep = theorem.evaluate(design.apply_design(spec, res))
    assert rep.holds["as_printed"]
    assert rep.conditions["2.18"]["as_printed"]["eta0_max"] == pytest.approx(res.value, rel=1e-9)
    assert res.value >= res.grid_value


def test_theorem_design_infeasible_for_large_disturbance():
    """b = 0.2 rad/s: (2.21) needs lambda_v > (b + dpsi)/cd, which (2.15) never allows here."""
    res = design.design_theorem(
        parse_spec(LARGE_DISTURBANCE), "as_printed", "vo_max", grid_n=30, maxiter=60
    )
    assert res.value == 0.0 and res.law is None


def test_reach_design_small_grid():
    spec = parse_spec(LARGE_DISTURBANCE)
    res = design.design_reach(
        spec,
        k_range=(0.5, 4.0),
        n_scan=4,
        coarse=(50, 90),
        final=(50, 90),
        tol=4e-3,
        refine_evals=2,
    )
    assert res.value >= max(res.details["scan_vo_max_coarse"]) - 1e-12
    assert res.value > 0
