"""The barrier-curve certificate: teeth of its check, soundness against the falsifier, monotone."""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np

from losavoid.certify import adversary, barrier, reach
from losavoid.certify.spec import parse_spec

SPEC = {
    "robot": {
        "speed_min": 0.2,
        "speed_max": 0.5,
        "turn_rate_limit": 2.0,
        "tracking_turn_rate_bound": 0.2,
        "turn_rate_error": 0.05,
    },
    "obstacle": {"speed_max": 0.03},
    "safety_distance": 0.3,
    "detection_radius": 2.0,
    "law": {"gain": 1.0, "dd": 0.5, "cd": 0.3, "lambda_v": 0.1},
}
LATTICE = {"n_d": 500, "n_eta": 900}
SMALL = {
    "duration": 40.0,
    "estimate_grid": (40, 72),
    "ce_starts": 2,
    "ce_iterations": 3,
    "ce_population": 16,
}


@functools.cache
def _certified(vo: float) -> barrier.BarrierResult:
    spec = parse_spec(SPEC)
    m = reach.model_record(spec, 1.0, vo)
    return barrier.certify(m, spec.safety_distance, spec.detection_radius, **LATTICE)


def test_a_curve_is_found_and_verified_and_certifies_more_than_the_cells():
    spec = parse_spec(SPEC)
    res = _certified(0.03)
    assert res.ok and res.check.min_rate > 0.0
    assert spec.safety_distance <= res.guaranteed_separation and res.curve.max() <= 2.0
    cells = reach.solve(spec, 1.0, 0.03, 100, 180)
    assert not cells.all_entries_safe  # the barrier shows what the cells cannot at this grid


def test_the_check_has_teeth():
    """A flat curve at dsf is not invariant (heading at the obstacle closes in); a verified
    curve fails at a much faster obstacle; a slow-turning robot's wrap is caught at eta = pi."""
    spec = parse_spec(SPEC)
    res = _certified(0.03)
    m = reach.model_record(spec, 1.0, 0.03)
    flat = barrier.verify_curve(m, res.eta, np.full_like(res.curve, 0.3), 2.0)
    assert not flat.ok and flat.min_rate < 0.0
    fast = barrier.verify_curve(reach.model_record(spec, 1.0, 0.15), res.eta, res.curve, 2.0)
    assert not fast.ok
    slow = reach.model_record(spec, 1.0, 0.03)._replace(turn_limit=0.6)
    wrap = barrier.verify_curve(slow, res.eta, np.full_like(res.curve, 0.5), 2.0)
    assert wrap.rate_below_pi >= 0.0 and not wrap.ok  # (0.5 + 0.03) / 0.5 > 0.6 - 0.05


def test_monotone_in_obstacle_speed():
    """A curve verified at one speed is verified at every slower one, with a larger margin."""
    spec = parse_spec(SPEC)
    res = _certified(0.03)
    rates = [
        barrier.verify_curve(reach.model_record(spec, 1.0, vo), res.eta, res.curve, 2.0)
        for vo in (0.0, 0.01, 0.02, 0.03)
    ]
    assert all(r.ok for r in rates)
    assert all(a.min_rate >= b.min_rate for a, b in itertools.pairwise(rates))


def test_states_above_the_curve_survive_the_time_varying_falsifier():
    """Soundness: points with d >= g(eta), attacked from where they are, never go below min g,
    and entries at d = R neither."""
    spec = parse_spec(SPEC)
    res = _certified(0.03)
    rng = np.random.default_rng(3)
    e0 = rng.uniform(-math.pi, math.pi, 16)
    g0 = np.interp(e0, res.eta, res.curve)
    d0 = g0 + rng.uniform(0.0, 0.02, 16) * (2.0 - g0)
    d0 = np.concatenate([d0, np.full(8, 2.0)])
    e0 = np.concatenate([e0, np.linspace(-3.0, 3.0, 8)])
    out = adversary.attack_states(spec, d0, e0, 1.0, 0.03, free_entry=False, **SMALL)
    assert np.all(out.entry_minima >= res.guaranteed_separation - 1e-9)
