"""Baselines keep the safety distance in simple cases; every method passes the same contract."""

import math

import numpy as np
import pytest

from losavoid.experiments.baselines.cbf import CbfParams, _Cbf
from losavoid.experiments.baselines.harness import (
    Observation,
    Setup,
    _observation,
    simulate_scenarios,
)
from losavoid.experiments.overrides import build_scenario
from losavoid.experiments.suite import base_scenario
from losavoid.methods import method_names
from losavoid.sim.engine import TRAJ_COLUMNS


def encounter(method: str, heading: float, ratio: float, offset: float, noise: float = 0.0):
    """The suite's robot and obstacle: closest approach ``offset`` m at 12 s without avoidance."""
    return build_scenario(
        base_scenario(method),
        {
            "obstacles.0.heading": heading,
            "obstacles.0.speed_ratio": ratio,
            "obstacles.0.collision_time": 12.0,
            "obstacles.0.closest_approach": offset,
            "sensor.bearing_noise": noise,
        },
    )


@pytest.mark.parametrize("method", ["orca", "vo", "cbf"])
@pytest.mark.parametrize(
    "heading, ratio, offset",
    [(0.0, 0.0, 0.05), (0.0, 0.0, -0.1), (math.pi, 0.5, 0.05), (math.pi, 1.0, -0.05)],
    ids=["static-left", "static-right", "head-on-half", "head-on-equal"],
)
def test_position_baselines_keep_the_safety_distance(method, heading, ratio, offset):
    sc = encounter(method, heading, ratio, offset)
    none = simulate_scenarios([encounter("none", heading, ratio, offset)], record=False)
    assert none.metrics["safety_violation"][0]  # the case needs avoiding
    res = simulate_scenarios([sc], record=False)
    assert res.metrics["min_distance"][0] >= sc.safety_distance
    assert res.metrics["max_path_deviation"][0] < 2.5  # and it did not run away


def test_closest_approach_places_the_obstacle_as_asked():
    for heading, ratio, c in [(math.pi, 0.5, 0.7), (-math.pi / 2, 1.0, -0.4), (0.0, 0.0, 0.9)]:
        res = simulate_scenarios([encounter("none", heading, ratio, c)], record=True)
        traj = res.trajectory(0)
        centre = traj["d"] + 0.2
        k = int(np.argmin(centre.to_numpy()))
        assert centre.iloc[k] == pytest.approx(abs(c), abs=0.02)
        assert traj["t"].iloc[k] == pytest.approx(12.0, abs=0.1)


def _contract_cases(method):
    return [
        encounter(method, math.pi, 0.5, 0.1, noise=math.radians(2)),
        encounter(method, -math.pi / 2, 1.0, 0.2, noise=math.radians(2)),
        encounter(method, math.radians(120), 0.75, -0.3),
    ]


@pytest.mark.parametrize("method", method_names())
def test_every_method_is_deterministic_finite_and_within_limits(method):
    cases = _contract_cases(method)
    a = simulate_scenarios(cases, seeds=7, record=True)
    b = simulate_scenarios(cases, seeds=7, record=True)
    np.testing.assert_array_equal(a.traj, b.traj)
    assert np.isfinite(a.traj).all()
    sc = cases[0]
    speed = a.traj[:, :, TRAJ_COLUMNS.index("speed")]
    turn = a.traj[:, :, TRAJ_COLUMNS.index("turn_rate")]
    lo, hi = sc.robot.speed_limits
    assert speed.min() >= lo - 1e-12 and speed.max() <= hi + 1e-12
    assert np.abs(turn).max() <= sc.robot.turn_rate_limit + 1e-12
    c = simulate_scenarios(cases, seeds=8, record=True)
    if method != "none":  # bearing noise: another seed, another run
        assert not np.array_equal(a.traj, c.traj)


def _obs_arrays():
    b, m = 2, 1
    z = np.zeros(b)
    dx, dy = np.array([[1.0], [2.0]]), np.array([[0.5], [-0.5]])
    vel = np.zeros((b, m))
    return (z, z, z, z + 0.5, z + 0.5, z, dx, dy, vel, vel, np.full((b, m), 0.2),
            np.ones((b, m), bool))  # fmt: skip


def test_an_observation_holds_only_what_the_method_senses():
    args = _obs_arrays()
    pos = _observation("position+velocity", *args)
    assert pos.rel_pos.shape == (2, 1, 2) and pos.bearing is None
    bearing = _observation("bearing", *args)
    assert bearing.rel_pos is None and bearing.obs_vel is None and bearing.radius is None
    np.testing.assert_allclose(bearing.bearing, np.arctan2([0.5, -0.5], [1.0, 2.0]))
    blind = _observation("nothing", *args)
    assert blind.rel_pos is None and blind.bearing is None


def test_cbf_closed_form_and_osqp_agree_when_no_limit_binds():
    b = 3
    setup = Setup(
        n=b,
        n_obs=1,
        dt=0.05,
        speed_min=np.full(b, -5.0),
        speed_max=np.full(b, 5.0),
        turn_limit=np.full(b, 50.0),
        heading_gain=np.full(b, 2.0),
        safety=np.full(b, 0.3),
        params=CbfParams(),
    )
    obs = Observation(
        x=np.zeros(b),
        y=np.zeros(b),
        heading=np.array([0.0, 0.3, -0.2]),
        speed=np.full(b, 0.5),
        speed_nominal=np.full(b, 0.5),
        turn_nominal=np.array([0.0, 0.1, -0.1]),
        rel_pos=np.array([[[1.0, 0.1]], [[0.9, 0.4]], [[1.2, -0.3]]]),
        obs_vel=np.array([[[-0.3, 0.0]], [[0.0, -0.2]], [[0.0, 0.0]]]),
        radius=np.full((b, 1), 0.2),
        visible=np.ones((b, 1), bool),
    )
    v1, w1, act1 = _Cbf(CbfParams(), setup).step(obs)
    v2, w2, act2 = _Cbf(CbfParams(solver="osqp"), setup).step(obs)
    assert act1.all() and (act1 == act2).all()
    np.testing.assert_allclose(v1, v2, atol=1e-4)
    np.testing.assert_allclose(w1, w2, atol=1e-3)


def test_losavoid_run_takes_a_baseline_method(tmp_path):
    import json

    import yaml
    from typer.testing import CliRunner

    from losavoid.cli.app import app

    sc = base_scenario("cbf")
    sc["obstacles"][0].update(start={"x": 6.0, "y": 0.05}, velocity={"x": 0.0, "y": 0.0})
    path = tmp_path / "cbf.yaml"
    path.write_text(yaml.safe_dump(sc))
    done = CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "out")])
    assert done.exit_code == 0, done.output
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["min_distance"] >= 0.3 and not summary["safety_violation"]


def test_the_harness_applies_the_engines_acceleration_limits():
    """A harness method and an engine method see the same actuator: the speed command changes
    at most accel_limit * dt per step (here: none braking from 0.5 m/s faster than 1 m/s^2)."""
    from losavoid.experiments.baselines.harness import simulate_scenarios

    sc = encounter("cbf", 0.0, 0.0, 0.0)
    limited = sc.model_copy(
        update={"robot": sc.robot.model_copy(update={"accel_limit": 1.0, "turn_accel_limit": 2.0})}
    )
    free = simulate_scenarios([sc], record=True).trajectory(0)
    slow = simulate_scenarios([limited], record=True).trajectory(0)
    dx = np.diff(slow["x"].to_numpy())
    dt = sc.dt
    accel = np.diff(np.hypot(dx, np.diff(slow["y"].to_numpy())) / dt) / dt
    assert np.max(np.abs(accel)) <= 1.0 + 1e-6
    assert not np.allclose(free["x"].to_numpy(), slow["x"].to_numpy())
