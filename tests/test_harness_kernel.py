"""The compiled harness loop steps a baseline as the Python loop does, on the same trials.

``simulate_scenarios(..., compiled=False)`` runs the same compiled step of each method
from the harness's Python loop (numpy sensing, ``sim.world.World``); the compiled loop
must give the same trajectories and metrics. Both share the method's step, so what is
compared is the loop: sensing (noise, delay, several obstacles of several kinds), the
follower, the limits, the metrics and the world step. Bits may differ where numpy's array
sine and arctangent (SIMD) and libm's differ in the last place: the bound is 1e-9 m.
"""

import math

import numpy as np
import pytest

from losavoid.experiments.baselines.harness import simulate_scenarios
from losavoid.experiments.baselines.harness_kernel import compiled_form
from losavoid.experiments.overrides import build_scenario
from losavoid.experiments.suite import base_scenario
from losavoid.methods import get_method


def _trials(method: str, n: int = 6, **avoidance):
    """Crossings from several headings, two obstacles (one a pursuer), bearing noise, a delay
    of 3 steps and actuator errors, on a line path."""
    base = base_scenario(method)
    base["avoidance"].update(avoidance)
    base["obstacles"].append(
        {"start": {"x": 9.0, "y": 2.0}, "radius": 0.25, "kind": "pursuit", "speed": 0.2}
    )
    base["path"] = {"kind": "line", "start": {"x": 0.0, "y": 0.0}, "heading": 0.0}
    base["duration"] = 20.0
    base["robot"]["tracking_error"] = {"speed": 0.02, "turn_rate": 0.05}  # the actuator's draws
    rng = np.random.default_rng(7)
    out = []
    for h, miss in zip(rng.uniform(-math.pi, math.pi, n), rng.uniform(-0.4, 0.4, n), strict=True):
        out.append(
            build_scenario(
                base,
                {
                    "obstacles.0.heading": float(h),
                    "obstacles.0.speed_ratio": 0.8,
                    "obstacles.0.collision_time": 10.0,
                    "obstacles.0.closest_approach": float(miss),
                    "sensor.bearing_noise": 0.05,
                    "sensor.delay": 0.03,
                },
            )
        )
    return out


@pytest.mark.parametrize(
    "method, avoidance",
    [("none", {}), ("apf", {}), ("vo", {}), ("vo", {"weight": 0.0}), ("cbf", {})],
    ids=["none", "apf", "vo", "vo-weight-0", "cbf"],
)
def test_the_compiled_loop_steps_as_the_python_loop(method, avoidance):
    scs = _trials(method, **avoidance)
    assert compiled_form(scs[0].avoidance) is not None
    fast = simulate_scenarios(scs, seeds=11, record=True)
    slow = simulate_scenarios(scs, seeds=11, record=True, compiled=False)
    assert fast.traj.shape == slow.traj.shape
    np.testing.assert_allclose(fast.traj, slow.traj, rtol=0, atol=1e-9)
    for name in ("min_distance", "avoidance_time", "max_path_deviation"):
        np.testing.assert_allclose(fast.metrics[name], slow.metrics[name], rtol=0, atol=1e-9)
    assert (fast.metrics["safety_violation"] == slow.metrics["safety_violation"]).all()
    if method != "none" and avoidance.get("weight") != 0.0:  # (vo with weight 0: never on)
        assert fast.traj[:, :, 9].any()  # the case is one that needs the method
    quiet = simulate_scenarios(scs, seeds=11, record=False)  # and without the trajectory
    np.testing.assert_array_equal(quiet.metrics["min_distance"], fast.metrics["min_distance"])


@pytest.mark.parametrize("method", ["apf", "vo", "cbf"])
def test_the_compiled_loop_is_blind_outside_the_field_of_view_as_the_python_loop(method):
    narrow = [s.with_changes({"sensor.field_of_view": 0.5}) for s in _trials(method)]
    fast = simulate_scenarios(narrow, seeds=11, record=True)
    slow = simulate_scenarios(narrow, seeds=11, record=True, compiled=False)
    np.testing.assert_allclose(fast.traj, slow.traj, rtol=0, atol=1e-9)
    wide = simulate_scenarios(_trials(method), seeds=11, record=True)
    assert np.abs(fast.traj - wide.traj).max() > 1e-3  # the view hid something that mattered


def test_only_compiled_steps_take_the_compiled_loop():
    assert compiled_form(get_method("orca").params()) is None  # pyrvo: a Python callback
    assert compiled_form(get_method("cbf").params(solver="osqp")) is None
    assert compiled_form(get_method("vo-cam").params()) is None  # the camera's tracker
    assert compiled_form(get_method("cbf").params()) is not None
