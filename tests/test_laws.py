"""Laws: the avoidance sign, triggers, follower anti-windup, supervisor = engine."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from helpers import scenario_with
from losavoid.geometry import HALF_PI, wrap_angle
from losavoid.laws.avoidance import los_avoidance_from_bearing, los_avoidance_turn_rate
from losavoid.laws.supervisor import (
    Measurement,
    Pose,
    SupervisorState,
)
from losavoid.laws.tracking import FollowerGains, path_follower
from losavoid.laws.triggers import TRIGGER_RANGE, TRIGGER_RANGE_AHEAD, avoidance_trigger
from losavoid.scenario import load_scenario
from losavoid.scenario_records import supervisor_for
from losavoid.sim.engine import simulate


def test_head_on_turns_right_and_abeam_left_needs_nothing():
    assert los_avoidance_from_bearing(0.0, 2.0) == -2.0 * HALF_PI  # obstacle dead ahead
    assert abs(los_avoidance_from_bearing(HALF_PI, 2.0)) < 1e-15  # on the left: eta = 0
    assert los_avoidance_from_bearing(1.0, 2.0) < 0  # left-front: still turn right
    assert los_avoidance_from_bearing(2.0, 2.0) > 0  # left-behind: turn back left


@given(st.floats(-np.pi, np.pi), st.floats(0.01, 10.0))
def test_law_is_minus_k_eta(eta, k):
    assert los_avoidance_turn_rate(eta, k) == -k * eta
    np.testing.assert_allclose(
        los_avoidance_turn_rate(np.array([eta, -eta]), k), [-k * eta, k * eta]
    )


def test_range_trigger_with_hysteresis():
    d = np.array([2.5, 1.9, 2.2, 2.6, 2.2])
    act = False
    seen = []
    for di in d:
        act = avoidance_trigger(TRIGGER_RANGE, di, 0.0, act, 2.0, 2.5)
        seen.append(bool(act))
    assert seen == [False, True, True, False, False]
    # no hysteresis: release radius = R
    assert not avoidance_trigger(TRIGGER_RANGE, 2.2, 0.0, True, 2.0, 2.0)
    # no measurement never triggers
    assert not avoidance_trigger(TRIGGER_RANGE, np.inf, 0.0, True, 2.0, 2.5)


def test_range_ahead_releases_when_obstacle_is_behind():
    assert avoidance_trigger(TRIGGER_RANGE_AHEAD, 1.0, 0.3, False, 2.0, 2.0)
    assert not avoidance_trigger(TRIGGER_RANGE_AHEAD, 1.0, HALF_PI + 0.01, True, 2.0, 2.0)
    assert not avoidance_trigger(TRIGGER_RANGE_AHEAD, 1.0, -2.0, True, 2.0, 2.0)
    # broadcasts over a batch
    out = avoidance_trigger(
        TRIGGER_RANGE_AHEAD,
        np.array([1.0, 3.0, 1.0]),
        np.array([0.0, 0.0, 3.0]),
        np.zeros(3, bool),
        2.0,
        2.0,
    )
    assert out.tolist() == [True, False, False]


def _gains():
    return FollowerGains(
        speed_p=1.0,
        speed_i=0.5,
        heading_p=2.0,
        lookahead=0.5,
        cross_i=0.0,
        turn_rate_limit=1.0,
        integrator_limit=100.0,
    )


def test_follower_integrator_does_not_wind_up_when_saturated():
    fp = _gains()
    ia = 0.0
    for _ in range(100):  # huge along-track error: speed saturates at 0.7
        speed, _, ia, _ = path_follower(
            10.0, 0.0, 0.0, 0.0, 0.5, 0.0, ia, 0.0, fp, 0.0, 0.7, 0.01, False
        )
    assert speed == 0.7 and ia == 0.0
    for _ in range(100):  # small error: integrates
        speed, _, ia, _ = path_follower(
            0.05, 0.0, 0.0, 0.0, 0.5, 0.0, ia, 0.0, fp, 0.0, 0.7, 0.01, False
        )
    assert ia > 0.0
    frozen = path_follower(0.05, 0.0, 0.0, 0.0, 0.5, 0.0, ia, 0.0, fp, 0.0, 0.7, 0.01, True)[2]
    assert frozen == ia


def test_follower_turns_toward_the_path():
    fp = _gains()
    # robot left of a +x path (e_cross > 0), heading +x: must turn right (negative)
    _, turn, _, _ = path_follower(0.0, 1.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, fp, 0.0, 1.0, 0.01, False)
    assert -1.0 <= turn < 0.0


@pytest.mark.parametrize(
    "sc",
    [
        load_scenario("thesis-3"),
        # range_ahead with a release radius: the engine skips the trigger beyond max(R, release)
        scenario_with("thesis-4", avoidance__release_radius=2.6, avoidance__detection_radius=1.8),
        scenario_with("thesis-1", avoidance__release_radius=2.5),
        scenario_with(
            "thesis-2", path={"kind": "waypoints", "points": [[0, 0], [4, 4], [8, 4], [12, 8]]}
        ),
    ],
    ids=["thesis-3", "thesis-4-release", "thesis-1-release", "thesis-2-waypoints"],
)
def test_supervisor_object_reproduces_the_engine_commands(sc):
    """The runtime's Supervisor and the compiled engine call the same functions."""
    traj = simulate(sc).trajectory(0)
    sup = supervisor_for(sc)
    state = SupervisorState()
    for row in traj.rename(columns={"lambda": "los"}).itertuples():
        bearing = wrap_angle(row.los - row.heading)  # body frame, as the sensor reports it
        cmd, state = sup.step(
            Pose(row.x, row.y, row.heading), Measurement(bearing, row.d), row.t, state
        )
        assert abs(cmd.turn_rate - row.turn_rate) < 1e-9
        assert abs(cmd.speed - row.speed) < 1e-9
        assert state.active == row.active


def test_supervisor_builds_from_a_scenario_without_the_simulator():
    """A robot process imports the supervisor, not the batch engine or pandas."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from losavoid.laws.supervisor import Measurement, Pose, Supervisor, SupervisorState\n"
        "from losavoid.scenario import load_scenario\n"
        "from losavoid.scenario_records import supervisor_for\n"
        "sup = supervisor_for(load_scenario('thesis-4'))\n"
        "state = SupervisorState()\n"
        "cmd, state = sup.step(Pose(0.0, 0.0, 0.0), Measurement(0.1, 1.0), 0.0, state)\n"
        "assert state.active and cmd.turn_rate < 0, (cmd, state)\n"
        "loaded = [m for m in ('losavoid.sim.engine', 'pandas') if m in sys.modules]\n"
        "assert not loaded, loaded\n"
        "assert not hasattr(sup, 'cp') and not hasattr(sup, 'fp')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
