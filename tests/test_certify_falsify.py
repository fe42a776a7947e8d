"""Falsification in the simulator against the reachability certificate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import small_robot_spec
from losavoid.certify import falsify, reach
from losavoid.certify.spec import parse_spec

SPEC = small_robot_spec(obstacle_speed=0.02, gain=1.2)
GAIN = 1.2


@pytest.fixture(scope="module")
def certified():
    spec = parse_spec(SPEC)
    vo, res = reach.max_safe_obstacle_speed(spec, GAIN, n_d=100, n_eta=180, hi=0.2, tol=2e-3)
    assert res is not None and res.all_entries_safe and vo > 0
    return spec.with_obstacle_speed(vo), res


def test_scenario_starts_at_requested_state():
    spec = parse_spec(SPEC)
    s = falsify._scenario(
        spec,
        GAIN,
        1.3,
        0.4,
        falsify.RobotSetting(0.2, 0, 0.05),
        {"kind": "constant"},
        0.1,
        0.01,
        1.0,
    )
    o = s.obstacles[0].start
    lam = math.atan2(o.y, o.x)
    assert math.hypot(o.x, o.y) == pytest.approx(1.3)
    eta = (s.robot.start.heading - lam + math.pi / 2 + math.pi) % (2 * math.pi) - math.pi
    assert eta == pytest.approx(0.4)


def test_certified_states_survive_falsification(certified):
    """(a): a few hundred points of certified cells; no attack beats the certificate."""
    spec, res = certified
    assert falsify.zoh_margin(spec, GAIN, spec.obstacle.speed_max, 0.005) < 0.2
    rng = np.random.default_rng(3)
    i, j = np.nonzero(res.safe)
    pick = rng.choice(len(i), size=200, replace=False)
    i, j = i[pick], j[pick]
    d0 = rng.uniform(res.d_edges[i], res.d_edges[i + 1])
    e0 = rng.uniform(res.eta_edges[j], res.eta_edges[j + 1])
    out = falsify.falsify_states(
        spec, d0, e0, GAIN, dt=0.005, duration=20.0, ce_iterations=1, ce_population=4, seed=1
    )
    bound = np.minimum(res.value[i, j], res.entry_value.min())  # re-entries are new encounters
    assert np.all(bound >= spec.safety_distance)
    assert np.all(out.min_distance >= bound - 1e-6)


def test_falsifier_finds_violation_when_fast(certified):
    """The attacks have teeth: a much faster obstacle gets within dsf from some entry angle."""
    spec, _ = certified
    out = falsify.falsify_entries(spec, GAIN, 0.15, n_angles=8, duration=20.0, ce_iterations=0)
    assert out.violated(spec.safety_distance).any()
    assert out.b_sim == pytest.approx(0.2 - falsify.zoh_margin(spec, GAIN, 0.15, 0.005))
