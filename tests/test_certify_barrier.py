"""The barrier-curve certificate: teeth of its check, soundness against the falsifier, monotone."""

from __future__ import annotations

import functools
import itertools
import math
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from helpers import SMALL_ADVERSARY, small_robot_spec
from losavoid.certify import adversary, barrier, reach
from losavoid.certify.spec import load_spec, parse_spec

SPEC = small_robot_spec(obstacle_speed=0.03)
LATTICE = {"n_d": 500, "n_eta": 900}
SMALL = SMALL_ADVERSARY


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


_FLOATS = {
    "d": st.floats(0.05, 3.0),
    "e": st.floats(-math.pi, math.pi),
    "margin": st.floats(0.0, 5e-3),
    "vo": st.one_of(st.just(0.0), st.floats(0.0, 0.3)),
    "gain": st.floats(0.1, 3.0),
    "tracking": st.floats(0.0, 0.5),
    "turn_error": st.floats(0.0, 0.2),
    "turn_limit": st.floats(0.3, 3.0),
    "speed_min": st.floats(0.05, 0.4),
    "spread": st.floats(0.0, 0.5),
}


@settings(max_examples=300, deadline=None)
@given(**_FLOATS)
def test_slope_intervals_are_exactly_where_the_rate_clears_the_margin(
    d, e, margin, vo, gain, tracking, turn_error, turn_limit, speed_min, spread
):
    """The closed-form interval against the rate itself, sampled densely on [-S, S]: inside it
    the rate exceeds the margin, outside it does not, and a finite end inside (-S, S) is a
    crossing (the interval is neither shrunk nor widened)."""
    spec = parse_spec(SPEC)
    m = reach.model_record(spec, gain, vo)._replace(
        tracking=tracking,
        turn_error=turn_error,
        turn_limit=turn_limit,
        speed_min=speed_min,
        speed_max=speed_min + spread,
    )
    lo, hi = (float(x[0]) for x in barrier.slope_intervals(m, np.array([d]), e, margin))
    s = np.linspace(-barrier.S_BOUND, barrier.S_BOUND, 4001)
    f = barrier.rate_min(m, d, e, s)
    tol = 1e-9
    if math.isnan(lo):
        assert math.isnan(hi) and np.all(f <= margin + tol)
        return
    assert -barrier.S_BOUND <= lo < hi <= barrier.S_BOUND
    inside = (s > lo) & (s < hi)
    assert np.all(f[inside] > margin - tol) and np.all(
        f[~inside & ((s < lo) | (s > hi))] <= margin + tol
    )
    for end in (lo, hi):
        if abs(end) < barrier.S_BOUND:
            assert abs(float(barrier.rate_min(m, d, e, end)) - margin) < 1e-7
    mid = float(barrier.rate_min(m, d, e, 0.5 * (lo + hi)))
    assert mid > margin


EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "certify-small-robot.yaml"
# The time-varying falsifier's witness at its first violation speed for the example (found by
# `losavoid certify examples/certify-small-robot.yaml --reach --falsify`): three phases of
# (segments, [speed m/s, tracking rad/s, turn error rad/s, obstacle heading rad]), 0.25 s each.
WITNESS = {
    "d0": 1.999998,
    "eta0": 0.020147062645272218,
    "obstacle_speed": 0.06458740234374999,
    "gain": 0.997,
    "segment": 0.25,
    "dt": 0.025,
    "min_distance": 0.29979,
    "t_min": 86.025,
    "t_exit": None,
}
WITNESS_PHASES = (
    (5, [0.5, 0.14417321642950462, 0.05, 0.7800248256098672]),
    (25, [0.26371977952392583, 0.2, 0.04538135511313773, 0.5273830645238]),
    (316, [0.2, 0.2, 0.05, 0.49435555119493735]),
)


def test_the_example_all_entry_speed_is_close_below_a_replayed_violation():
    """The example's barrier bisection, on the lattice its reach grid gives, from 0 up to a
    speed where a replayed trajectory goes below dsf: that speed is not certified (soundness),
    the certified one is at least 0.85 of it (sharpness), and its curve verifies on its own."""
    spec = load_spec(EXAMPLE)
    controls = np.concatenate([np.tile(u, (n, 1)) for n, u in WITNESS_PHASES])
    attack = adversary.Attack.from_dict({**WITNESS, "controls": controls.tolist()})
    dsf, radius = spec.safety_distance, spec.detection_radius
    assert adversary.replay(spec, attack)["min_distance"] < dsf  # a real violation
    v_bad = attack.obstacle_speed
    n_d, n_eta = barrier.lattice_for(spec.reach.n_d, spec.reach.n_eta)
    best, res = barrier.max_speed(
        lambda vo: reach.model_record(spec, spec.law.gain, vo),
        dsf,
        radius,
        0.0,
        v_bad,
        1e-3,
        n_d=n_d,
        n_eta=n_eta,
    )
    assert res is not None and res.ok and res.obstacle_speed == best
    assert 0.85 * v_bad <= best < v_bad
    check = barrier.verify_curve(
        reach.model_record(spec, spec.law.gain, best), res.eta, res.curve, radius
    )
    assert (
        check.ok and check.min_rate > 0.0 and res.curve.min() >= dsf and res.curve.max() <= radius
    )
