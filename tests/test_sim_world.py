"""SimWorld (the sim-ros2 robot) steps the engine's models: replaying the engine's commands
reproduces the engine's trajectory and summary."""

from __future__ import annotations

import numpy as np
import pytest

from losavoid.runs import run_scenario
from losavoid.scenario import load_scenario
from losavoid.sim.stepped_world import AVOIDANCE_KEYS, SimWorld


def _mixed():
    """Tracking errors, a constant and a pursuing obstacle: every branch of the step."""
    sc = load_scenario("thesis-3")
    data = sc.model_dump(mode="json")
    data["duration"] = 12.0
    data["robot"]["tracking_error"] = {"speed": 0.05, "turn_rate": 0.1, "kind": "random"}
    data["obstacles"].append(
        {"start": {"x": 8.0, "y": 1.0}, "kind": "pursuit", "speed": 0.2, "radius": 0.2}
    )
    return type(sc).model_validate(data)


def _accel_limited():
    """thesis-2 with the firmware's acceleration limits: the world step's rate limiter on."""
    sc = load_scenario("thesis-2")
    data = sc.model_dump(mode="json")
    data["robot"] |= {"accel_limit": 1.5, "turn_accel_limit": 3.0}
    return type(sc).model_validate(data)


@pytest.mark.parametrize(
    "scenario",
    [load_scenario("thesis-2"), _mixed(), _accel_limited()],
    ids=["t2", "mixed", "accel-limited"],
)
def test_replaying_the_engines_commands_gives_its_trajectory(scenario):
    run = run_scenario(scenario, seed=3)
    traj = run.trajectory
    world = SimWorld(scenario, seed=3)
    v, w, active = traj["speed"].to_numpy(), traj["turn_rate"].to_numpy(), traj["active"]
    xs, ys = [world.x], [world.y]
    obs = [list(world.ox)]
    for k in range(world.steps):
        world.step(v[k], w[k], bool(active.iloc[k]))
        xs.append(world.x)
        ys.append(world.y)
        obs.append(list(world.ox))
    world.observe(bool(active.iloc[-1]))
    assert world.done and world.t == pytest.approx(scenario.duration)
    np.testing.assert_allclose(xs, traj["x"], atol=1e-9)
    np.testing.assert_allclose(ys, traj["y"], atol=1e-9)
    np.testing.assert_allclose(np.array(obs)[:, 0], traj["obstacle0_x"], atol=1e-9)
    got = world.summary(active_known=True)
    for key in ("min_distance", "time_of_min_distance", "max_path_deviation", *AVOIDANCE_KEYS):
        want = run.summary[key]
        assert got[key] == (None if want is None else pytest.approx(want, abs=1e-9)), key
    assert set(run.summary) <= set(got)
    unknown = world.summary(active_known=False)
    assert all(unknown[k] is None for k in AVOIDANCE_KEYS)
