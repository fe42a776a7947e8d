"""Swarm worlds: contacts and gaps counted right, deadlock, one robot = the engine, swaps."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as hst

from losavoid.scenario import scenario_from_dict
from losavoid.sim.engine import simulate
from losavoid.swarm.spec import world_from_dict
from losavoid.swarm.world import run_world


def _pair(y_offset: float, method: str = "none", **extra) -> dict:
    """Two robots head-on along x, ``2 y_offset`` apart across (m)."""
    return {
        "name": "pair",
        "duration": 12.0,
        "dt": 0.05,
        "robots": {
            "pattern": {
                "kind": "list",
                "robots": [
                    {"start": {"x": -2.0, "y": y_offset, "heading": 0.0}, "goal": [2.0, y_offset]},
                    {"start": {"x": 2.0, "y": -y_offset, "heading": np.pi},
                     "goal": [-2.0, -y_offset]},
                ],
            },
            "radius": 0.2,
        },
        "avoidance": {"method": method},
        **extra,
    }  # fmt: skip


def test_head_on_without_avoidance_is_one_contact_each():
    """Two robots through each other: gap -2r at the crossing, one contact event each, both
    arrive (contacts are counted, not resolved)."""
    r = run_world(world_from_dict(_pair(0.0)), 0).robots
    assert r["rr_contact"].all() and r["rr_violation"].all()
    assert (r["contact_events"] == 1).all()
    assert r["rr_min"].to_numpy() == pytest.approx(-0.4, abs=1e-9)
    assert r["arrived"].all() and not r["deadlock"].any()
    assert np.isinf(r["ro_min"]).all() and not r["ro_contact"].any()


def test_passing_lanes_gap_is_exact_and_no_contact():
    """Lanes 0.7 m apart (centres): the least gap is 0.7 - 2 r = 0.3 m, no contact."""
    r = run_world(world_from_dict(_pair(0.35)), 0).robots
    assert r["rr_min"].to_numpy() == pytest.approx(0.3, abs=1e-9)
    assert not r["rr_contact"].any() and not r["rr_violation"].any()
    assert (r["contact_events"] == 0).all()


def test_wall_contact_and_orca_deadlock_at_a_wall():
    """A wall across the way: without avoidance the robot crosses it (one wall contact);
    ORCA stops at it and is deadlocked, not arrived."""
    one = {
        "name": "wall",
        "duration": 30.0,
        "robots": {
            "pattern": {"kind": "list",
                        "robots": [{"start": {"x": 0.0, "y": 0.0}, "goal": [4.0, 0.0]}]},
            "radius": 0.2,
        },
        "walls": [[2.0, -10.0, 2.0, 10.0]],
        "avoidance": {"method": "none"},
        "deadlock": {"after": 5.0, "progress": 0.1},
    }  # fmt: skip
    r = run_world(world_from_dict(one), 0).robots.iloc[0]
    assert r["ro_contact"] and r["contact_events"] == 1 and r["arrived"]
    assert r["ro_min"] == pytest.approx(-0.2, abs=0.03)
    one["avoidance"] = {"method": "orca"}
    r = run_world(world_from_dict(one), 0).robots.iloc[0]
    assert not r["arrived"] and r["deadlock"] and not r["ro_contact"]
    assert 0.0 < r["ro_min"] < 0.3


@pytest.mark.parametrize("method", ["los", "los-ttc"])
def test_one_robot_is_the_engine_bit_for_bit(method):
    """A world of one robot of radius 0 (a goal, one static obstacle, ``los`` or the camera-only
    ``los-ttc``) moves exactly as the one-robot engine moves the same scenario: the world's loop
    runs the engine's law code (its method unit), not a copy."""
    sc = scenario_from_dict({
        "name": "one", "duration": 20.0, "dt": 0.05,
        "robot": {"start": {"x": 0.0, "y": 0.1, "heading": 0.0}, "speed": 0.5,
                  "speed_limits": [0.0, 0.75]},
        "path": {"kind": "waypoints", "points": [[0.0, 0.1], [30.0, 0.1]]},
        "obstacles": [{"start": {"x": 4.0, "y": 0.0}, "radius": 0.3}],
        "avoidance": {"method": method},
    })  # fmt: skip
    eng = simulate(sc, record=True).trajectory(0)
    w = world_from_dict({
        "name": "one", "duration": 20.0, "dt": 0.05,
        "robots": {"pattern": {"kind": "list", "robots": [
            {"start": {"x": 0.0, "y": 0.1, "heading": 0.0}, "goal": [30.0, 0.1]}]},
            "radius": 0.0, "speed": 0.5, "speed_limits": [0.0, 0.75]},
        "obstacles": [{"start": {"x": 4.0, "y": 0.0}, "radius": 0.3}],
        "safety_distance": 0.3, "avoidance": {"method": method},
    })  # fmt: skip
    res = run_world(w, 0, record_every=1)
    traj = res.traj[:, 0, :]
    assert traj.shape[0] == len(eng)
    np.testing.assert_array_equal(traj[:, 0], eng["x"].to_numpy())
    np.testing.assert_array_equal(traj[:, 1], eng["y"].to_numpy())
    np.testing.assert_array_equal(traj[:, 2], eng["heading"].to_numpy())
    np.testing.assert_array_equal(traj[:, 3].astype(bool), eng["active"].to_numpy().astype(bool))
    assert eng["active"].any()  # the obstacle was avoided, not missed
    assert res.robots["ro_min"].iloc[0] == pytest.approx(eng["d"].min(), abs=1e-12)


def _swap(n: int, method: str, rule: str) -> dict:
    return run_world(world_from_dict({
        "name": f"swap-{n}", "duration": 60.0,
        "robots": {"pattern": {"kind": "circle_swap", "n": n, "radius": 3.0}, "jitter": 0.0},
        "avoidance": {"method": method}, "selection": rule,
    }), 0).summary  # fmt: skip


@pytest.mark.parametrize("n", [2, 4])
def test_symmetric_swap_orbits_on_nearest_and_the_ttc_rule_breaks_it(n):
    """The thesis's law reacting to the nearest robot: a perfectly symmetric swap does not end
    (the robots orbit each other and avoidance never releases: of 2 none arrives, of 4 at
    most one; the rest deadlocked, none touched). Reacting only to what is closing (``ttc``:
    apparent size growing) breaks it: every robot arrives, none deadlocked, no contact."""
    s = _swap(n, "los", "nearest")
    assert not s["all_arrived"] and s["arrived"] <= n // 4
    assert s["deadlocked_robots"] == n - s["arrived"] and s["contact_robots"] == 0
    s = _swap(n, "los", "ttc")
    assert s["all_arrived"] and s["deadlocked_robots"] == 0 and s["contact_robots"] == 0
    assert s["rr_min"] > 0.5


def test_trials_are_seeded_and_repeatable():
    """The same seed gives the same trial; another seed another layout (jitter)."""
    w = world_from_dict(
        {
            "name": "c",
            "duration": 10.0,
            "robots": {"pattern": {"kind": "circle_swap", "n": 6, "radius": 3.0}},
        }
    )
    a, b, c = run_world(w, 1), run_world(w, 1), run_world(w, 2)
    cols = ["rr_min", "path_length"]
    assert a.robots[cols].equals(b.robots[cols])
    assert not a.robots[cols].equals(c.robots[cols])


def test_a_record_too_large_is_thinned_in_time(monkeypatch):
    """``record_every`` grows so that at most MAX_RECORD poses are kept (no memory blow-up)."""
    import losavoid.swarm.world as sw

    monkeypatch.setattr(sw, "MAX_RECORD", 100)
    w = world_from_dict(
        {
            "name": "c",
            "duration": 10.0,
            "robots": {"pattern": {"kind": "circle_swap", "n": 10, "radius": 3.0}},
        }
    )
    r = run_world(w, 0, record_every=1)
    assert r.every == 21 and r.traj.shape == (10, 10, 4)
    assert r.traj.shape[0] * r.traj.shape[1] <= 100


def test_results_do_not_depend_on_the_neighbour_lists_skin():
    """The neighbour lists kept over steps (any skin) give the run of lists rebuilt at every
    step (skin 0) bit for bit: robots, a moving and a static obstacle, a wall, sensor noise,
    the ``ttc`` rule (whose memory follows the lists' order). A list that missed a neighbour
    after some body moved would change a gap, a pick or a pose."""
    w = world_from_dict({
        "name": "mix", "duration": 15.0, "dt": 0.05,
        "robots": {"pattern": {"kind": "random", "n": 40, "density": 0.4}, "radius": 0.2},
        "obstacles": [{"start": {"x": 0.5, "y": 0.5}, "radius": 0.4,
                       "velocity": {"x": 0.3, "y": -0.2}},
                      {"start": {"x": -2.0, "y": 1.0}, "radius": 0.6}],
        "walls": [[-5.0, -3.0, 5.0, -2.5]],
        "sensor": {"bearing_noise": 0.02}, "selection": "ttc",
        "avoidance": {"method": "los-size", "detection_radius": 2.0, "diameter": 0.4},
    })  # fmt: skip
    ref = run_world(w, 3, skin=0.0)
    assert ref.robots["rr_violation"].any() and np.isfinite(ref.robots["ro_min"]).any()
    for skin in (0.3, 2.0):
        got = run_world(w, 3, skin=skin)
        pd.testing.assert_frame_equal(got.robots, ref.robots)
        np.testing.assert_array_equal(got.final_pose, ref.final_pose)


@pytest.mark.parametrize("offset", [0.0, 0.3])
def test_camera_only_law_resolves_a_head_on_pair(offset):
    """Two robots head-on (``2 offset`` m apart across), the camera-only ``los-ttc`` on both:
    both arrive and neither touches the other (where ``los``, reacting to the nearest, orbits
    and never arrives)."""
    r = run_world(world_from_dict(_pair(offset, "los-ttc")), 0).robots
    assert r["arrived"].all() and not r["rr_contact"].any()
    assert (r["rr_min"] > 0.5).all()
    assert not run_world(world_from_dict(_pair(offset, "los")), 0).robots["arrived"].any()


@given(
    hst.floats(-5.0, 5.0), hst.floats(-5.0, 5.0), hst.floats(0.0, 0.6), hst.floats(0.0, 0.3),
    hst.sampled_from([0.0, 1e-13, -1e-13, 1e-9]),
)  # fmt: skip
def test_the_scans_range_stands_in_only_where_no_radius_is_near(dx, dy, rj, ri, nudge):
    """Where ``range_decided`` lets the scan's gap (a square root) stand in for the sensor's
    range (``np.hypot``), every comparison with the unit's radii comes out the same; a radius
    at the gap itself is never decided, radii clear of it always are."""
    from losavoid.sim.sensors import range_to_surface
    from losavoid.swarm.kernel import range_decided

    gap = np.sqrt(dx * dx + dy * dy) - rj - ri
    exact = range_to_surface(dx, dy, rj) - ri
    radii = (gap + nudge, 2.0, max(gap, 2.0) + 0.5)
    decided = range_decided(gap, rj, ri, radii)
    if decided:
        for r in radii:
            assert (gap <= r) == (exact <= r) and (gap < r) == (exact < r)
    if nudge == 0.0:
        assert not decided  # a radius at the gap itself: the sensor's range is computed
    if nudge == 1e-9 and abs(gap - 2.0) > 1e-9:
        assert decided  # clear of every radius: the shortcut is taken
    assert range_decided(gap, -1.0, ri, radii)  # a wall's gap is the sensor's range already
