"""Streaming metrics: folding steps one at a time equals the whole-array definitions."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from losavoid.laws.records import record_array
from losavoid.sim.metrics import Accumulators, finish_metrics, init_metrics, update_metrics

DT = 0.1
TOL = 0.2
SAFETY = 0.3

steps = st.lists(
    st.tuples(
        st.floats(0.0, 5.0),  # separation (m)
        st.booleans(),  # avoidance on
        st.floats(0.0, 1.0),  # path deviation (m)
    ),
    min_size=1,
    max_size=60,
)


def _streamed(seq) -> dict:
    acc = init_metrics()
    for k, (sep, active, dev) in enumerate(seq):
        acc = update_metrics(acc, k * DT, sep, active, dev, TOL)
    return {
        k: v[0]
        for k, v in finish_metrics(
            record_array(Accumulators, [acc]), SAFETY, np.array([DT]), TOL
        ).items()
    }


def _reference(seq) -> dict:
    """The metrics' definitions (module docstring of losavoid.sim.metrics) on whole arrays."""
    sep, active, dev = (np.array(c) for c in zip(*seq, strict=True))
    t = np.arange(len(sep)) * DT
    on = np.flatnonzero(active)
    releases = np.flatnonzero(active[:-1] & ~active[1:]) + 1
    outside = np.flatnonzero(dev > TOL)
    if not len(on):
        rejoin = 0.0
    else:
        last_release = t[releases[-1]] if len(releases) else -1.0
        last_outside = t[outside[-1]] if len(outside) else -1.0
        rejoin = max(last_outside + DT - last_release, 0.0)
    if dev[-1] > TOL or active[-1]:
        rejoin = np.nan
    return {
        "min_distance": sep.min(),
        "time_of_min_distance": t[np.argmin(sep)],
        "safety_violation": sep.min() < SAFETY,
        "contact": sep.min() <= 0.0,
        "avoidance_time": DT * np.count_nonzero(active[:-1]),  # the last sample starts no step
        "detection_time": t[on[0]] if len(on) else np.nan,
        "max_path_deviation": dev.max(),
        "final_path_deviation": dev[-1],
        "time_to_rejoin": rejoin,
    }


@given(steps)
def test_streamed_metrics_equal_their_definitions(seq):
    got, want = _streamed(seq), _reference(seq)
    assert got.keys() == want.keys()
    for name, value in want.items():
        np.testing.assert_allclose(got[name], value, rtol=1e-12, atol=1e-12, err_msg=name)


def test_rejoin_time_counts_from_the_last_release():
    # on for two steps, off, then 3 steps off the path, then back within tolerance
    seq = [(1.0, True, 0.0), (1.0, True, 0.5), (1.0, False, 0.5), (1.0, False, 0.5)]
    seq += [(1.0, False, 0.5), (1.0, False, 0.1), (1.0, False, 0.0)]
    m = _streamed(seq)
    assert m["detection_time"] == 0.0
    assert m["time_to_rejoin"] == pytest.approx(0.3, abs=1e-12)  # off at t = 0.2; last out at 0.4
    assert np.isnan(_streamed(seq[:-2])["time_to_rejoin"])  # still off the path at the end


def test_a_large_batch_is_finished_block_by_block_to_the_same_metrics():
    from losavoid.sim import metrics

    rng = np.random.default_rng(3)
    n = metrics._BLOCK * 2 + 7
    acc = np.zeros(n, record_array(Accumulators, [init_metrics()]).dtype)
    acc["min_separation"] = rng.uniform(-0.1, 2.0, n)
    acc["time_of_min"] = rng.integers(0, 100, n) * DT
    acc["detection_time"] = np.where(rng.random(n) < 0.5, -1.0, rng.integers(0, 50, n) * DT)
    acc["release_time"] = rng.integers(0, 100, n) * DT
    acc["outside_time"] = rng.integers(0, 100, n) * DT
    acc["final_deviation"] = rng.uniform(0, 0.3, n)
    acc["max_deviation"] = rng.uniform(0, 0.5, n)
    dt = np.full(n, DT)
    whole = metrics._finish_block(acc, SAFETY, dt, TOL)
    blocks = finish_metrics(acc, SAFETY, dt, TOL)
    assert list(blocks) == list(whole)
    for name, values in whole.items():
        np.testing.assert_array_equal(blocks[name], values, err_msg=name)


def test_avoidance_on_for_a_whole_run_is_the_duration_not_one_step_more():
    """A 10 s run with the obstacle always inside the detection radius avoids for 10 s: the
    final sample (t = duration) starts no step (it once read 10.01 s)."""
    from losavoid.runs import run_scenario
    from losavoid.scenario import scenario_from_dict

    sc = scenario_from_dict(
        {
            "duration": 10.0,
            "dt": 0.01,
            "robot": {"start": {"x": 0, "y": 0}, "speed": 0.3, "speed_limits": [0.1, 0.5]},
            "avoidance": {"gain": 1.5, "detection_radius": 100.0},
            "obstacles": [{"start": {"x": 3, "y": 0.5}}],
        }
    )
    s = run_scenario(sc).summary
    assert s["avoidance_time"] == 10.0
    assert s["detection_time"] == 0.0
