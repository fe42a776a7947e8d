"""The world step (sim.world): acceleration limits, off by default, and N worlds at once."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import scenario_with
from losavoid.sim.engine import Batch, simulate
from losavoid.sim.world import World


def _world(n: int = 1, **robot) -> World:
    sc = scenario_with("thesis-2", robot={**scenario_with("thesis-2").robot.model_dump(), **robot})
    return World.from_batch(Batch.tile(sc, n), np.arange(n, dtype=np.uint64))


def test_the_acceleration_limit_ramps_the_achieved_command():
    world = _world(accel_limit=1.5, turn_accel_limit=3.0)
    dt = world.dt
    v0 = float(world.prev_cmd[0, 0])  # the start: cruising, not turning
    got = []
    for _ in range(200):
        world.step([[2.0, 2.5]])
        got.append(world.achieved[0].copy())
    v, w = np.array(got).T
    assert np.all(np.abs(np.diff(np.r_[v0, v])) <= 1.5 * dt * (1 + 1e-12))
    assert np.all(np.abs(np.diff(np.r_[0.0, w])) <= 3.0 * dt * (1 + 1e-12))
    assert v[0] == pytest.approx(v0 + 1.5 * dt) and w[0] == pytest.approx(3.0 * dt)
    assert v[-1] == 2.0 and w[-1] == 2.5  # reached, then held


def test_without_limits_the_command_is_applied_at_once():
    world = _world()
    world.step([[2.0, 2.5]])
    assert world.achieved[0].tolist() == [2.0, 2.5]


def test_the_limit_changes_an_encounter_and_off_changes_nothing():
    base = scenario_with("thesis-2")
    on = scenario_with("thesis-2", robot={**base.robot.model_dump(), "turn_accel_limit": 0.5})
    free, limited = simulate(base).summary(), simulate(on).summary()
    assert limited["min_distance"] != free["min_distance"]
    assert simulate(base).summary() == free


def test_n_worlds_step_as_each_alone():
    many = _world(3, tracking_error={"speed": 0.05, "turn_rate": 0.1, "kind": "random"})
    ones = [
        World.from_batch(
            Batch.tile(
                scenario_with(
                    "thesis-2",
                    robot={
                        **scenario_with("thesis-2").robot.model_dump(),
                        "tracking_error": {"speed": 0.05, "turn_rate": 0.1, "kind": "random"},
                    },
                ),
                1,
            ),
            np.array([i], np.uint64),
        )
        for i in range(3)
    ]
    cmd = np.array([[0.5, 0.3], [0.4, -0.2], [0.6, 0.0]])
    for _ in range(50):
        many.step(cmd)
        for i, one in enumerate(ones):
            one.step(cmd[i : i + 1])
    for i, one in enumerate(ones):
        assert many.pose[i].tolist() == one.pose[0].tolist()
        assert many.obs[i].tolist() == one.obs[0].tolist()
