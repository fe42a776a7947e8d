"""The reachability certificate: soundness against the model, monotonicity, tightness."""

from __future__ import annotations

import math

import numpy as np
import pytest

from losavoid.certify import reach
from losavoid.certify.spec import parse_spec

ROBOT = {
    "speed_min": 0.2,
    "speed_max": 0.5,
    "turn_rate_limit": 2.0,
    "tracking_turn_rate_bound": 0.2,
    "turn_rate_error": 0.05,
}


def _spec(vo=0.02, **robot):
    return parse_spec(
        {
            "robot": {**ROBOT, **robot},
            "obstacle": {"speed_max": vo},
            "safety_distance": 0.3,
            "detection_radius": 2.0,
            "law": {"gain": 1.0, "dd": 0.5, "cd": 0.3, "lambda_v": 0.1},
        }
    )


def _model_min_distance(d0, e0, spec, k, rng, duration=25.0, dt=2e-3, switch=0.5):
    """Euler on docs/theory.md's (d, eta) model with random bang-bang / pursuit adversaries.

    Returns the min of d until the first exit d > R (inf-free: exit keeps the min so far).
    """
    r = spec.robot
    vo, R = spec.obstacle.speed_max, spec.detection_radius
    n = d0.size
    d, e = d0.copy(), e0.copy()
    dmin = d.copy()
    alive = np.ones(n, bool)
    steps = int(duration / dt)
    per = int(switch / dt)
    for s in range(steps):
        if s % per == 0:
            vr = rng.choice([r.speed_min, r.speed_max], n)
            beta = rng.choice([-1.0, 1.0], n) * r.tracking_turn_rate_bound
            eps = rng.choice([-1.0, 1.0], n) * r.turn_rate_error
            mode = rng.integers(0, 3, n)  # 0 closing, 1 random heading, 2 closing + push eta up
            phi_rand = rng.uniform(-math.pi, math.pi, n)
        phi = np.where(mode == 0, -0.5 * math.pi, np.where(mode == 1, phi_rand, -0.25 * math.pi))
        w1, w2 = vo * np.sin(phi), vo * np.cos(phi)
        om = np.clip(-k * e + beta, -r.turn_rate_limit, r.turn_rate_limit) + eps
        dd = -vr * np.sin(e) + w1
        de = om + (-vr * np.cos(e) + w2) / d
        d = d + dt * dd * alive
        e = e + dt * de * alive
        dmin = np.where(alive, np.minimum(dmin, d), dmin)
        alive &= d <= R
        if not alive.any():
            break
    return dmin


@pytest.fixture(scope="module")
def solved():
    spec = _spec(vo=0.01)
    return spec, reach.solve(spec, gain=1.0, n_d=80, n_eta=144)


def test_value_bounded_by_distance_and_nonnegative(solved):
    _, res = solved
    assert np.all(res.value <= res.d_edges[:-1, None] + 1e-12)
    assert np.all(res.value >= 0.0)


def test_certified_states_survive_random_model_adversaries(solved):
    """Sample points inside certified cells; the model's trajectories never go below the value."""
    spec, res = solved
    rng = np.random.default_rng(1)
    i, j = np.nonzero(res.safe)
    pick = rng.choice(len(i), size=min(300, len(i)), replace=False)
    i, j = i[pick], j[pick]
    d0 = rng.uniform(res.d_edges[i], res.d_edges[i + 1])
    e0 = rng.uniform(res.eta_edges[j], res.eta_edges[j + 1])
    assert len(i) == 300
    dmin = _model_min_distance(d0, e0, spec, 1.0, rng)
    # Euler at 2 ms on the model itself: allow 1 mm of integration error
    assert np.all(dmin >= res.value[i, j] - 1e-3)


def test_monotone_in_obstacle_speed():
    spec = _spec()
    a = reach.solve(spec, gain=1.0, obstacle_speed=0.01, n_d=40, n_eta=72)
    b = reach.solve(spec, gain=1.0, obstacle_speed=0.04, n_d=40, n_eta=72)
    assert np.all(b.value <= a.value + 1e-12)
    assert b.value.mean() < a.value.mean()


def test_tight_for_deterministic_static_case():
    """No adversary at all: the certificate is below, and close to, the exact minimum."""
    spec = _spec(
        vo=0.0, speed_min=0.3, speed_max=0.3, tracking_turn_rate_bound=0.0, turn_rate_error=0.0
    )
    res = reach.solve(spec, gain=1.0, n_d=100, n_eta=180)
    fine = reach.solve(spec, gain=1.0, n_d=200, n_eta=360)
    etas = np.linspace(-1.5, 1.5, 13)
    from scipy.integrate import solve_ivp

    k, v, R = 1.0, 0.3, 2.0
    exact = []
    for e0 in etas:
        ev = lambda t, s: s[0] - R - 1e-9  # noqa: E731
        ev.terminal, ev.direction = True, 1
        sol = solve_ivp(
            lambda t, s: [-v * np.sin(s[1]), np.clip(-k * s[1], -2, 2) - v * np.cos(s[1]) / s[0]],
            [0, 60],
            [R - 1e-9, e0],
            max_step=0.01,
            events=ev,
        )
        exact.append(sol.y[0].min())
    exact = np.array(exact)
    cert = res.value_at(np.full_like(etas, R), etas)
    cert_fine = fine.value_at(np.full_like(etas, R), etas)
    assert np.all(cert <= exact + 1e-9) and np.all(cert_fine <= exact + 1e-9)
    # the slack is the cell look-up loss: it is small, and it halves under refinement
    assert np.all(exact - cert < 0.25)
    assert np.max(exact - cert_fine) < 0.6 * np.max(exact - cert)


def test_max_safe_speed_is_certified_and_next_is_not():
    spec = _spec()
    vo, res = reach.max_safe_obstacle_speed(spec, gain=1.0, n_d=80, n_eta=144, tol=4e-3)
    assert res is not None and res.all_entries_safe
    above = reach.solve(spec, gain=1.0, obstacle_speed=vo + 4e-3, n_d=80, n_eta=144)
    assert not above.all_entries_safe


def test_headline_mentions_speed(solved):
    _, res = solved
    assert f"{res.obstacle_speed:.4g}" in res.headline()


def test_certificate_below_non_sound_estimate():
    """The sound value sits below the semi-Lagrangian estimate of the same value function."""
    spec = _spec(vo=0.01)
    cert = reach.solve(spec, gain=1.0, n_d=60, n_eta=108)
    est = reach.estimate(spec, gain=1.0, n_d=60, n_eta=108)
    assert est.iterations < 5000
    assert est.entry_value.mean() >= cert.entry_value.mean()
    assert np.mean(est.value >= cert.value - 0.02) > 0.95


def test_entry_segments_at_least_the_top_row_and_warm_start_same_fixpoint():
    spec = _spec(vo=0.02)
    slow = reach.solve(spec, gain=1.0, obstacle_speed=0.01, n_d=40, n_eta=72)
    cold = reach.solve(spec, gain=1.0, n_d=40, n_eta=72)
    warm = reach.solve(spec, gain=1.0, n_d=40, n_eta=72, start=slow.value)
    assert np.array_equal(cold.value, warm.value)
    assert warm.iterations <= cold.iterations
    assert np.all(cold.entry_value >= cold.value[-1] - 1e-12)
    assert np.all(cold.entry_value <= spec.detection_radius + 1e-12)


def test_model_record_names_the_spec_fields():
    spec = _spec(vo=0.03)
    m = reach.model_record(spec, 1.5, 0.03, 0.1, 0.02)
    assert m.gain == 1.5 and m.obstacle_speed == 0.03 and m.d_floor == 0.1
    assert (m.speed_min, m.speed_max, m.turn_limit) == (0.2, 0.5, 2.0)
    assert (m.tracking, m.turn_error, m.radius, m.substep) == (0.2, 0.05, 2.0, 0.02)
    assert m.wrap_guard


def test_bisection_reports_progress_and_is_monotone():
    spec = _spec()
    seen = []
    vo, res = reach.max_safe_obstacle_speed(
        spec, 1.0, 80, 144, tol=8e-3, progress=lambda s, a, b: seen.append((s, a, b))
    )
    done = [a for _, a, _ in seen]
    assert done == sorted(done) and seen[-1][1] == seen[-1][2]
    assert all("Vo" in s for s, _, _ in seen[:-1])
    assert res is not None and res.obstacle_speed == vo and vo > 0


def test_the_problem_resolves_every_default_once():
    from losavoid.certify.problem import ReachProblem, default_step

    spec = _spec(vo=0.03)
    p = ReachProblem.resolve(spec, n_d=20, n_eta=36)
    assert (p.gain, p.obstacle_speed) == (spec.law.gain, 0.03)
    assert p.shape == (20, 36) and p.d_min == pytest.approx(0.25 * spec.safety_distance)
    assert (p.step, p.substep) == default_step(36) and p.steps == (p.step,)
    faster = p.with_speed(0.05)
    assert faster.obstacle_speed == 0.05 and p.obstacle_speed == 0.03  # a copy
    assert faster.model().obstacle_speed == 0.05
    with pytest.raises(ValueError, match="d_edges: edges must increase strictly"):
        p.with_edges(p.d_edges[::-1], p.eta_edges)
    lawless = spec.model_copy(update={"law": None})
    with pytest.raises(ValueError, match=r"no gain: give law\.gain"):
        ReachProblem.resolve(lawless)
    assert ReachProblem.resolve(lawless, gain=2.0).gain == 2.0


def test_solving_the_spec_is_solving_its_problem():
    from losavoid.certify.problem import ReachProblem

    spec = _spec(vo=0.02)
    by_spec = reach.solve(spec, n_d=24, n_eta=48, refine=0)
    by_problem = reach.solve_problem(ReachProblem.resolve(spec, n_d=24, n_eta=48))
    assert np.array_equal(by_spec.value, by_problem.value)
    assert np.array_equal(by_spec.entry_value, by_problem.entry_value)
    refined = reach.refine_problem(ReachProblem.resolve(spec, n_d=24, n_eta=48), levels=1)
    assert np.array_equal(refined.value, reach.refined_solve(spec, None, None, 24, 48).value)
