"""Per-method reachability certificates computed from the per-entry output."""

import math

import numpy as np

from losavoid.certify import reach
from losavoid.certify.spec import load_spec
from losavoid.certify.variants import near_entries, variant_certificates


def small_spec():
    spec = load_spec("examples/certify-small-robot.yaml")
    return spec.model_copy(
        update={"reach": spec.reach.model_copy(update={"n_d": 100, "n_eta": 180})}
    )


def test_near_entries_are_the_cells_meeting_a_right_angle():
    edges = np.linspace(-math.pi, math.pi, 9)  # 45-degree cells
    assert near_entries(edges).tolist() == [False, True, True, True, True, True, True, False]


def test_each_method_gets_its_certificate_and_los_near_covers_fewer_entries():
    spec = small_spec()
    rows = {r["method"]: r for r in variant_certificates(spec, spec.law.gain, tol=2e-3)}
    assert set(rows) == {"los", "los-side", "los-near", "los-size", "los-ahead"}
    assert rows["los-ahead"]["max_obstacle_speed"] is None
    v_all, v_near = rows["los"]["max_obstacle_speed"], rows["los-near"]["max_obstacle_speed"]
    assert rows["los-side"]["max_obstacle_speed"] == v_all == rows["los-size"]["max_obstacle_speed"]
    assert v_near >= v_all > 0
    # the answers are what the per-entry output says at those speeds
    res = reach.solve(spec, spec.law.gain, v_near, 100, 180)
    ok = res.entry_value >= res.safety_distance
    assert ok[near_entries(res.eta_edges)].all()
    if v_near < spec.robot.speed_min:
        worse = reach.solve(spec, spec.law.gain, v_near + 4e-3, 100, 180)
        assert not (worse.entry_value >= worse.safety_distance)[near_entries(worse.eta_edges)].all()
