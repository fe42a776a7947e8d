"""Theorem quantities against independent computations, and docs/theory.md's counterexamples."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from losavoid.certify.spec import SpecError, parse_spec
from losavoid.certify.theorem import (
    a_matrix,
    ball_counterexample,
    evaluate,
    p_matrix,
    remainder_fr,
    w_matrix,
)

BASE = {
    "robot": {
        "speed_min": 0.2,
        "speed_max": 0.5,
        "turn_rate_limit": 2.0,
        "tracking_turn_rate_bound": 0.2,
        "speed_error": 0.0,
        "turn_rate_error": 0.05,
    },
    "obstacle": {"speed_max": 0.05},
    "safety_distance": 0.3,
    "detection_radius": 2.0,
    "law": {"gain": 5.0, "dd": 0.5, "cd": 0.3, "lambda_v": 0.1},
}


def _spec(**law):
    data = {**BASE, "law": {**BASE["law"], **law}}
    return parse_spec(data)


def _independent(vmin, vmax, b, dpsi, vo, dsf, R, k, dd, cd, lv, eta0=0.0):
    """Straight from docs/theory.md, with a dense speed grid for lambda_min(W)."""
    p = k * dd / vmin
    P = np.array([[p, 1.0], [1.0, p]])
    ep = np.linalg.eigvalsh(P)
    speeds = np.linspace(vmin, vmax, 2001)
    lw = min(
        np.linalg.eigvalsh(np.array([[2 * k * k * dd / vmin - 2 * v / dd, k], [k, 2 * v / dd]]))[0]
        for v in speeds
    )
    lmax = ep[1]
    return {
        "lambda_max_P": lmax,
        "lambda_min_P": ep[0],
        "lambda_min_W": lw,
        "2.14": (cd / dd, 1 / dsf),
        "2.15": (cd**2 / dd, (lw - 2 * lv * lmax) / (2 * math.sqrt(2) * lmax * vmax)),
        "2.16": (lv, lw / (2 * lmax)),
        "2.18": ((eta0 / dd) ** 2 + 1 / R**2, (cd / dd) ** 2),
        "2.20": (k, max(2 * (vmax / dd) / math.sqrt(4 * vmax / vmin - 1), 1.0)),
        "2.21": (vo * cd * math.sqrt(1 + cd**2) / (lv * dd) + (b + dpsi) / lv, cd),
        "2.21c": math.sqrt((p - 1) / (p + 1)) * cd if p > 1 else 0.0,
    }


@settings(max_examples=40, deadline=None)
@given(
    k=st.floats(0.5, 50.0),
    dd=st.floats(0.01, 2.0),
    cd=st.floats(0.01, 1.0),
    lv=st.floats(0.01, 5.0),
    vmin=st.floats(0.05, 0.5),
    ratio=st.floats(1.0, 4.0),
)
def test_quantities_match_independent_computation(k, dd, cd, lv, vmin, ratio):
    data = {
        **BASE,
        "robot": {**BASE["robot"], "speed_min": vmin, "speed_max": vmin * ratio},
        "law": {"gain": k, "dd": dd, "cd": cd, "lambda_v": lv},
    }
    rep = evaluate(parse_spec(data))
    ref = _independent(vmin, vmin * ratio, 0.2, 0.05, 0.05, 0.3, 2.0, k, dd, cd, lv)
    for key in ("lambda_max_P", "lambda_min_P", "lambda_min_W"):
        assert getattr(rep, key) == pytest.approx(ref[key], rel=1e-9, abs=1e-9)
    for c in ("2.14", "2.15", "2.16", "2.18", "2.20", "2.21"):
        side = rep.conditions[c]["as_printed"]
        assert side["lhs"] == pytest.approx(ref[c][0], rel=1e-9, abs=1e-9)
        assert side["rhs"] == pytest.approx(ref[c][1], rel=1e-9, abs=1e-9)
    assert rep.conditions["2.21"]["corrected"]["rhs"] == pytest.approx(ref["2.21c"], rel=1e-9)


@settings(max_examples=30, deadline=None)
@given(
    k=st.floats(0.1, 100.0),
    dd=st.floats(0.01, 5.0),
    vmin=st.floats(0.05, 1.0),
    ratio=st.floats(1.0, 5.0),
)
def test_lyapunov_identity_and_gain_bound(k, dd, vmin, ratio):
    """A^T P + P A = -W exactly, and k > gain_bound iff W > 0 on the speed range."""
    vmax = vmin * ratio
    P = p_matrix(k, dd, vmin)
    for v in np.linspace(vmin, vmax, 5):
        A = a_matrix(k, dd, v)
        np.testing.assert_allclose(A.T @ P + P @ A, -w_matrix(k, dd, vmin, v), atol=1e-9 * k * k)
    data = {
        **BASE,
        "robot": {**BASE["robot"], "speed_min": vmin, "speed_max": vmax},
        "law": {"gain": k, "dd": dd, "cd": 0.1, "lambda_v": 0.1},
    }
    rep = evaluate(parse_spec(data))
    w_pos = all(
        np.linalg.eigvalsh(w_matrix(k, dd, vmin, v))[0] > 0 for v in np.linspace(vmin, vmax, 50)
    )
    if abs(k - rep.gain_bound) > 1e-6 * k:
        assert (k > rep.gain_bound) == w_pos


def test_corrected_eta0_interval_is_the_sublevel_set():
    spec = _spec(gain=5.0, dd=0.05, cd=0.2, lambda_v=1.0)
    rep = evaluate(spec)
    lo, hi = rep.conditions["2.18"]["corrected"]["eta0_range"]
    P = p_matrix(5.0, 0.05, 0.2)
    level = (rep.p - 1) * 0.2**2 / 0.05**2
    for e, inside in ((lo + 1e-6, True), (hi - 1e-6, True), (lo - 1e-4, False), (hi + 1e-4, False)):
        x = np.array([e / 0.05, 1 / 2.0])
        assert (x @ P @ x <= level) == inside


def test_ball_counterexample_leaves_ball_while_v_decreases():
    """docs/theory.md gap 2: peak ||x|| is about 1.043 x the ball radius, V decreasing."""
    res = ball_counterexample()
    assert res["V_decreasing"]
    assert 1.035 < res["peak_ratio"] < 1.05


def test_ball_counterexample_against_scipy():
    from scipy.integrate import solve_ivp

    k, dd, v = 0.6, 1.0, 0.3
    sol = solve_ivp(
        lambda t, s: [-v * np.sin(s[1]), -k * s[1] - v * np.cos(s[1]) / s[0]],
        [0, 30],
        [3.29, -0.066],
        max_step=0.01,
        rtol=1e-10,
        atol=1e-12,
    )
    n = np.hypot(sol.y[1] / dd, 1 / sol.y[0])
    assert ball_counterexample()["peak_ratio"] == pytest.approx(n.max() / n[0], rel=1e-5)


def test_remainder_bound_violated_at_reported_state():
    """docs/theory.md gap 1: recompute f_r at the reported state from (2.32)'s definition."""
    rep = evaluate(_spec())
    gap = rep.gaps[0]
    assert gap.applies
    d, eta = gap.data["d"], gap.data["eta"]
    dd, cd, v = 0.5, 0.3, 0.5
    x1, x2 = eta / dd, 1 / d
    # f_r = true robot-driven x' minus its linear part A x (2.30-2.31):
    x1dot_true = -v * x2 * np.cos(eta) / dd  # (2.26) without k, Vo, disturbances
    x2dot_true = x2**2 * v * np.sin(eta)
    A = a_matrix(0.0, dd, v)  # the Vr-part of A
    f = np.array([x1dot_true, x2dot_true]) - A @ np.array([x1, x2])
    r1, r2 = remainder_fr(x1, x2, v, dd)
    assert r1 == pytest.approx(f[0], rel=1e-9, abs=1e-15)
    assert r2 == pytest.approx(f[1], rel=1e-9, abs=1e-15)
    lhs = math.hypot(r1, r2)
    rhs = math.sqrt(2) * v * cd**2 / dd * math.hypot(x1, x2)
    assert lhs == pytest.approx(gap.data["lhs_norm_fr"], rel=1e-12)
    assert lhs > rhs
    assert math.hypot(x1, x2) <= cd / dd + 1e-12


def test_theory_example_remainder_violation_small_x2():
    """docs/theory.md: cd = 0.3, x2 near 0, ||f_r|| ~ Vr |x1| / dd far above the bound."""
    dd, cd, v = 1.0, 0.3, 0.3
    x1, x2 = 0.29, 1e-3
    r1, r2 = remainder_fr(x1, x2, v, dd)
    assert math.hypot(r1, r2) > 5 * math.sqrt(2) * v * cd**2 * abs(x1) / dd


@pytest.mark.parametrize(
    ("path", "value"),
    [(("robot", "speed_min"), -0.1), (("law", "gain"), 0.0), (("obstacle", "colour"), "red")],
)
def test_bad_spec_names_field(path, value):
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
    data[path[0]][path[1]] = value
    with pytest.raises(SpecError) as err:
        parse_spec(data)
    msg = str(err.value)
    assert ".".join(path) in msg and "\n" not in msg
