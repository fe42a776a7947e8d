"""The bearing-only variants of the LOS law: side choice, entry eta, size trigger, one code path."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from losavoid.experiments.baselines.harness import simulate_scenarios
from losavoid.experiments.overrides import build_scenario
from losavoid.experiments.suite import base_scenario
from losavoid.geometry import wrap_angle
from losavoid.laws.avoidance import SIDE_LEFT, SIDE_LOS_RATE, SIDE_NEAR, orbit_eta, orbit_side
from losavoid.laws.los_size import apparent_size, range_from_size
from losavoid.laws.supervisor import Measurement, Pose, SupervisorState
from losavoid.scenario_records import supervisor_for


def encounter(method, heading, ratio, c, noise=0.0, radius=None, **avoidance):
    base = base_scenario(method)
    base["avoidance"].update(avoidance)
    over = {
        "obstacles.0.heading": heading,
        "obstacles.0.speed_ratio": ratio,
        "obstacles.0.collision_time": 12.0,
        "obstacles.0.closest_approach": c,
        "sensor.bearing_noise": noise,
    }
    if radius is not None:
        over["obstacles.0.radius"] = radius
    return build_scenario(base, over)


def min_sep(sc, seed=0):
    return float(simulate_scenarios([sc], seeds=seed, record=False).metrics["min_distance"][0])


def test_los_side_passes_behind_a_crossing_from_the_left_where_los_turns_into_it():
    left = -math.pi / 2
    assert min_sep(encounter("los", left, 1.0, 0.0)) < 0.3  # the fixed side's weak spot
    side = min_sep(encounter("los-side", left, 1.0, 0.0, lookout=1.0))  # the suite sets 0
    mirror = min_sep(encounter("los", math.pi / 2, 1.0, 0.0))  # from the right: los is fine
    assert side >= 0.3
    assert side == pytest.approx(mirror, abs=0.05)


def _seps(method, c, noise, n=8, **avoidance):
    scs = [encounter(method, -math.pi / 2, 1.0, c, noise, **avoidance)] * n
    keys = np.arange(n, dtype=np.uint64) + np.uint64(1000)
    return simulate_scenarios(scs, seeds=keys, record=False).metrics["min_distance"]


def test_los_side_with_bearing_noise_mostly_still_passes_behind():
    """Passing ahead at 0.3 m (c > 0): los turns into it every time; los-side rarely does."""
    noise = math.radians(2)
    assert (_seps("los", 0.3, noise) < 0.3).all()
    assert (_seps("los-side", 0.3, noise, lookout=1.0) >= 0.3).mean() >= 0.75


@given(
    eta=st.floats(-math.pi, math.pi, exclude_max=True),
    rate=st.floats(-2, 2),
    prev=st.sampled_from([-1.0, 1.0]),
)
@settings(max_examples=200, deadline=None)
def test_orbit_side_rules(eta, rate, prev):
    assert orbit_side(SIDE_LEFT, True, prev, eta, rate) == 1.0
    near = orbit_side(SIDE_NEAR, True, prev, eta, rate)
    assert abs(orbit_eta(eta, near)) <= math.pi / 2 + 1e-12  # entry |eta| <= pi/2
    assert orbit_side(SIDE_LOS_RATE, True, prev, eta, rate) == (1.0 if rate >= 0 else -1.0)
    for mode in (SIDE_NEAR, SIDE_LOS_RATE):  # latched: no new choice without a rising edge
        assert orbit_side(mode, False, prev, eta, rate) == prev
    right = orbit_eta(eta, -1.0)  # eta_R = wrap(psi - (lambda + pi/2)) = wrap(eta_L - pi)
    assert math.isclose(math.cos(right), -math.cos(eta), abs_tol=1e-12)
    assert math.isclose(right, wrap_angle(eta - math.pi), abs_tol=1e-9)


@given(rng=st.floats(0.0, 50.0), d=st.floats(0.05, 2.0))
def test_size_and_range_are_inverse_for_the_assumed_diameter(rng, d):
    assert range_from_size(apparent_size(rng, d / 2), d) == pytest.approx(rng, abs=1e-6, rel=1e-9)


def _detection_time(sc):
    return float(simulate_scenarios([sc], record=False).metrics["detection_time"][0])


def test_los_size_triggers_where_los_does_for_the_assumed_size_and_earlier_for_a_larger_one():
    h = math.pi
    t_los = _detection_time(encounter("los", h, 0.5, 0.3))
    t_size = _detection_time(encounter("los-size", h, 0.5, 0.3))
    assert t_size == pytest.approx(t_los, abs=0.051)  # one step
    bigger = _detection_time(encounter("los-size", h, 0.5, 0.3, radius=0.4))
    assert bigger < t_size - 0.5
    point = simulate_scenarios([encounter("los-size", h, 0.5, 0.3, radius=0.0)], record=False)
    assert np.isnan(point.metrics["detection_time"][0])  # a point is never seen by size


@pytest.mark.parametrize(
    "method, heading, extra",
    [
        ("los-side", -math.pi / 2, {}),
        ("los-near", math.radians(120), {}),
        ("los-size", math.pi, {}),
    ],
)
def test_supervisor_object_reproduces_the_engine_for_each_variant(method, heading, extra):
    sc = encounter(method, heading, 0.75, 0.2, **extra)
    traj = simulate_scenarios([sc], record=True).trajectory(0)
    sup = supervisor_for(sc)
    state = SupervisorState()
    r = sc.obstacles[0].radius
    for row in traj.rename(columns={"lambda": "los"}).itertuples():
        bearing = wrap_angle(row.los - row.heading)
        size = apparent_size(row.d, r)
        meas = Measurement(bearing, np.inf if method == "los-size" else row.d, size)
        cmd, state = sup.step(Pose(row.x, row.y, row.heading), meas, row.t, state)
        assert abs(cmd.turn_rate - row.turn_rate) < 1e-9
        assert state.active == row.active
