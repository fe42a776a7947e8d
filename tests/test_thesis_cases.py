"""The thesis's four cases (Figures 3.2-3.5) do what the figures show."""

import numpy as np
import pytest

from losavoid.scenario import load_scenario
from losavoid.sim.engine import simulate

CASES = ["thesis-1", "thesis-2", "thesis-3", "thesis-4"]


@pytest.fixture(scope="module")
def results():
    scs = [load_scenario(n) for n in CASES]
    return scs, simulate(scs, record=True)


@pytest.mark.parametrize("i", range(4))
def test_case_leaves_the_path_keeps_the_safety_distance_and_comes_back(results, i):
    scs, res = results
    m = {k: v[i] for k, v in res.metrics.items()}
    assert not m["safety_violation"]
    assert m["min_distance"] >= scs[i].safety_distance
    assert m["avoidance_time"] > 1.0
    assert m["max_path_deviation"] > 0.5  # it really left the path around the obstacle
    assert m["final_path_deviation"] <= 0.1
    assert np.isfinite(m["time_to_rejoin"])


@pytest.mark.parametrize("i", range(4))
def test_without_avoidance_the_case_collides(results, i):
    scs, _ = results
    data = scs[i].model_dump()
    data["avoidance"]["detection_radius"] = 1e-6
    sc = type(scs[i]).model_validate(data)
    assert simulate(sc, record=False).metrics["safety_violation"][0]


def test_moving_obstacle_cases_move(results):
    _, res = results
    for i in (2, 3):
        traj = res.trajectory(i)
        assert (
            np.hypot(
                traj["obstacle0_x"].iloc[-1] - traj["obstacle0_x"].iloc[0],
                traj["obstacle0_y"].iloc[-1] - traj["obstacle0_y"].iloc[0],
            )
            > 5.0
        )
