"""The law jumps at eta = +-pi: a slow-turning robot reaches the jump above dsf.

Spec: turn-rate limit 0.6 rad/s, speeds 0.2-0.3 m/s, so eta can increase through pi at every
d below the crossing radius (0.3 + Vo)/(0.6 - dpsi) = 0.517 m > dsf = 0.3 m. There, bounding
the saturated term on unwrapped angles (turn rate -0.6 beyond pi) misses the trajectories that
the law turns the other way (+0.6 once wrapped): the unwrapped enclosure is unsound. The guard
models the jump; its certificate survives the falsifier, which integrates the wrapped law.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from losavoid.certify import adversary, reach
from losavoid.certify.enclosure import cell_enclosure, crossing_radius, support_normals
from losavoid.certify.spec import parse_spec

SLOW = {
    "robot": {
        "speed_min": 0.2,
        "speed_max": 0.3,
        "turn_rate_limit": 0.6,
        "tracking_turn_rate_bound": 0.02,
        "turn_rate_error": 0.01,
    },
    "obstacle": {"speed_max": 0.005},
    "safety_distance": 0.3,
    "detection_radius": 2.0,
    "law": {"gain": 1.0, "dd": 0.5, "cd": 0.3, "lambda_v": 0.1},
}
K = 1.0


def _true_end_states(spec, d0, e0, horizon, rng, n=4000, dt=1e-3):
    """Euler on the (d, eta) model with the wrapped law; eta kept continuous (unwrapped)."""
    r = spec.robot
    vo = spec.obstacle.speed_max
    d = rng.uniform(*d0, n)
    e = rng.uniform(*e0, n)
    vr = rng.choice([r.speed_min, r.speed_max], n)
    beta = rng.choice([-1.0, 1.0], n) * r.tracking_turn_rate_bound
    eps = rng.choice([-1.0, 1.0], n) * r.turn_rate_error
    phi = rng.uniform(-math.pi, math.pi, n)
    for _ in range(int(round(horizon / dt))):
        wrapped = (e + math.pi) % (2 * math.pi) - math.pi
        om = np.clip(-K * wrapped + beta, -r.turn_rate_limit, r.turn_rate_limit) + eps
        d, e = (
            d + dt * (-vr * np.sin(e) + vo * np.sin(phi)),
            e + dt * (om + (-vr * np.cos(e) + vo * np.cos(phi)) / d),
        )
    return d, e


def _box(spec, cell, guard, horizon=0.2):
    m = reach.model_record(spec, K, spec.obstacle.speed_max, 0.075, 0.025, guard)
    tube, box = np.zeros(1), np.zeros((1, 4))
    h, st = np.zeros((1, 6)), np.zeros(1, np.int8)
    (dl, dh), (el, eh) = cell
    normals = support_normals(0.5 * (dl + dh), 0.5 * (el + eh))
    cell_enclosure(dl, dh, el, eh, m, np.array([horizon]), normals, tube, box, h, st)
    assert st[0] == 0
    return box[0]


def test_crossing_radius_above_dsf():
    spec = parse_spec(SLOW)
    m = reach.model_record(spec, K, spec.obstacle.speed_max)
    assert crossing_radius(m) > spec.safety_distance
    assert crossing_radius(m) == (0.3 + 0.005) / (0.6 - 0.01)


def test_unwrapped_enclosure_misses_wrapped_trajectories_guard_does_not():
    spec = parse_spec(SLOW)
    cell = ((0.40, 0.42), (math.pi - 0.03, math.pi - 1e-9))
    d, e = _true_end_states(spec, *cell, horizon=0.2, rng=np.random.default_rng(0))
    g = _box(spec, cell, True)
    u = _box(spec, cell, False)
    assert e.max() > math.pi  # trajectories cross the jump
    tol = 2e-3  # Euler error of the reference
    inside = (d >= g[0] - tol) & (d <= g[1] + tol) & (e >= g[2] - tol) & (e <= g[3] + tol)
    assert inside.all()
    assert (e > u[3] + 0.05).any()  # the unwrapped bound is wrong by far more than the error


def test_guarded_certificate_survives_the_falsifier_on_the_slow_turner():
    spec = parse_spec(SLOW)
    res = reach.solve(spec, K, n_d=40, n_eta=72)
    assert res.params["wrap_guard"] and res.params["crossing_radius"] > spec.safety_distance
    rng = np.random.default_rng(4)
    i, j = np.nonzero(res.safe & (res.eta_edges[None, 1:] > 1.5))
    pick = rng.choice(len(i), size=12, replace=False)
    i, j = i[pick], j[pick]
    d0 = rng.uniform(res.d_edges[i], res.d_edges[i + 1])
    e0 = rng.uniform(res.eta_edges[j], res.eta_edges[j + 1])
    out = adversary.attack_states(
        spec,
        d0,
        e0,
        K,
        spec.obstacle.speed_max,
        free_entry=False,
        duration=40.0,
        estimate_grid=(40, 72),
        ce_starts=2,
        ce_iterations=3,
        ce_population=16,
    )
    assert np.all(out.entry_minima >= res.value[i, j] - 1e-6)


def test_crossing_radius_uses_the_unsaturated_turn_of_a_low_gain():
    """k = 0.25 never saturates at eta = pi (k pi - b = 0.585 < 2 rad/s): the crossing radius is
    (Vr_max + Vo)/(k pi - b - dpsi) = 0.97 m, not (Vr_max + Vo)/(w_max - dpsi) = 0.27 m; and the
    solver's own test (eta' >= 0 just below pi) changes sign there."""
    import math

    from helpers import small_robot_spec

    spec = parse_spec(small_robot_spec(obstacle_speed=0.02))
    low = reach.model_record(spec, 0.25, 0.02)
    want = (0.5 + 0.02) / (0.25 * math.pi - 0.2 - 0.05)
    assert crossing_radius(low) == pytest.approx(want, rel=1e-12)
    assert crossing_radius(reach.model_record(spec, 1.0, 0.02)) == pytest.approx(0.52 / 1.95)

    def rate_below_pi(d):  # the largest eta' just below pi, as enclosure._branch bounds it
        return -0.25 * math.pi + 0.2 + 0.05 + 0.52 / d

    assert rate_below_pi(0.99 * want) > 0.0 > rate_below_pi(1.01 * want)
