"""The sensing field of view (``sensor.field_of_view``): one test, the same for every method."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from losavoid.experiments.baselines.harness import simulate_scenarios
from losavoid.scenario import ScenarioError, scenario_from_dict
from losavoid.sim.sensors import ALL_ROUND, in_view

finite = st.floats(-50.0, 50.0, allow_nan=False)
angles = st.floats(-10.0, 10.0, allow_nan=False)


@given(finite, finite, angles, st.floats(1e-3, math.pi))
def test_in_view_is_the_bearing_within_the_half_angle(dx, dy, heading, half):
    if math.hypot(dx, dy) < 1e-6:
        return
    bearing = math.degrees(math.atan2(dy, dx) - heading)
    bearing = (bearing + 180.0) % 360.0 - 180.0  # degrees, an independent wrap
    if abs(abs(bearing) - math.degrees(half)) < 1e-6:  # on the edge: either answer
        return
    assert bool(in_view(dx, dy, heading, half)) == (abs(bearing) < math.degrees(half))
    # a mirror image is seen alike, and all round everything is seen
    mirrored = in_view(
        dx * math.cos(2 * heading) + dy * math.sin(2 * heading),
        dx * math.sin(2 * heading) - dy * math.cos(2 * heading),
        heading,
        half,
    )
    assert bool(mirrored) == bool(in_view(dx, dy, heading, half))
    assert in_view(dx, dy, heading, ALL_ROUND)


def test_in_view_broadcasts_over_trials_and_obstacles():
    dx = np.array([[1.0, -1.0, 0.0], [1.0, 1.0, -1.0]])
    dy = np.array([[0.0, 0.0, 1.0], [1.0, -1.0, 0.0]])
    heading = np.array([[0.0], [math.pi / 4]])
    got = in_view(dx, dy, heading, np.array([[1.0], [0.2]]))
    assert got.tolist() == [[True, False, False], [True, False, False]]


def _beside(method: str, fov: float | None, delay: float = 0.0) -> dict:
    """A static obstacle 0.6 m beside the path: inside R only at bearings above 15 deg."""
    data = {
        "duration": 16.0,
        "dt": 0.05,
        "robot": {"start": {"x": 0, "y": 0}, "speed": 0.5, "speed_limits": [0.0, 0.7]},
        "path": {"kind": "line"},
        "avoidance": {"method": method, "detection_radius": 2.0},
        "obstacles": [{"start": {"x": 4.0, "y": 0.6}, "radius": 0.2}],
        "sensor": {"delay": delay},
    }
    if fov is not None:
        data["sensor"]["field_of_view"] = fov
    return data


@pytest.mark.parametrize("method", ["los", "los-ttc", "orca", "cbf-cam"])
def test_an_obstacle_outside_the_field_of_view_is_not_seen_by_any_method(method):
    """Engine laws and harness baselines alike: all round they react, 10 deg they never see."""
    runs = {}
    for fov in (None, math.radians(10)):
        sc = scenario_from_dict(_beside(method, fov))
        runs[fov] = simulate_scenarios([sc], seeds=1, record=False).metrics
    assert runs[None]["detection_time"][0] < 16.0
    assert runs[None]["avoidance_time"][0] > 0.0, method
    if method != "orca":  # orca sees it all round but has no conflict at 0.4 m: it holds course
        assert runs[None]["max_path_deviation"][0] > 0.01, method
    narrow = runs[math.radians(10)]
    assert not narrow["detection_time"][0] < 16.0  # never seen: never detected
    assert narrow["avoidance_time"][0] == 0.0
    assert narrow["max_path_deviation"][0] < 1e-9


@pytest.mark.parametrize("method", ["los", "orca"])
def test_a_delayed_reading_is_tested_in_the_heading_of_then(method):
    sc = scenario_from_dict(_beside(method, math.radians(10), delay=0.2))
    m = simulate_scenarios([sc], seeds=1, record=False).metrics
    assert m["avoidance_time"][0] == 0.0 and m["max_path_deviation"][0] < 1e-9
    sc = scenario_from_dict(_beside(method, None, delay=0.2))
    assert simulate_scenarios([sc], seeds=1, record=False).metrics["avoidance_time"][0] > 0.0


def test_an_obstacle_ahead_is_detected_at_the_same_step_as_all_round():
    """Head-on on the path: a 60 deg half-angle sees it when all round does, then loses it."""
    data = _beside("los", None)
    data["obstacles"] = [
        {"start": {"x": 8.0, "y": 0.05}, "radius": 0.2, "velocity": {"x": -0.3, "y": 0}}
    ]
    wide = simulate_scenarios([scenario_from_dict(data)], seeds=1, record=False).metrics
    data["sensor"]["field_of_view"] = math.radians(60)
    narrow = simulate_scenarios([scenario_from_dict(data)], seeds=1, record=False).metrics
    assert narrow["detection_time"][0] == wide["detection_time"][0] < 16.0
    # it turns away until the obstacle leaves the view: from then on the runs differ
    assert narrow["avoidance_time"][0] != wide["avoidance_time"][0]


def test_the_nearest_obstacle_in_view_is_the_one_read():
    """A nearer obstacle behind the robot is read all round, and hidden by a 60 deg view."""
    data = _beside("los", None)
    ahead = {"start": {"x": 3.0, "y": 0.05}, "radius": 0.2}
    data["obstacles"] = [{"start": {"x": -0.5, "y": 0.0}, "radius": 0.2}, ahead]
    cols = ["x", "y", "heading"]

    def path(d):
        return simulate_scenarios([scenario_from_dict(d)], seeds=1).trajectory(0)[cols].to_numpy()

    all_round = path(data)
    data["sensor"]["field_of_view"] = math.radians(60)
    both = path(data)
    data["obstacles"] = [ahead]
    alone = path(data)
    np.testing.assert_array_equal(both, alone)  # the one behind is never read
    assert np.abs(all_round - alone).max() > 0.01  # all round, it is (the law turns at once)


@pytest.mark.parametrize("bad", [0.0, -1.0, 4.0, 90.0])
def test_a_field_of_view_outside_zero_to_pi_is_refused_with_the_field(bad):
    with pytest.raises(ScenarioError, match=r"sensor\.field_of_view"):
        scenario_from_dict(_beside("los", bad))
