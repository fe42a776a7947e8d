"""The camera's tracker, the predicted-miss cues, ``los-ttc`` and the camera-fed baselines."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from losavoid.experiments.baselines.harness import simulate_scenarios
from losavoid.experiments.overrides import build_scenario
from losavoid.experiments.suite import base_scenario
from losavoid.laws.camera_track import CameraTracker, TrackerParams
from losavoid.laws.los_ttc import encounter_cues, predicted_miss


def _readings(radius, t, p0, v_rel):
    """Bearing (robot heading 0) and apparent size of a disc at p0 + v_rel t."""
    p = p0 + v_rel * t
    rho = math.hypot(*p)
    return math.atan2(p[1], p[0]), 2.0 * math.asin(radius / rho)


@pytest.mark.parametrize("scale", [1.0, 1.3, 0.7])
def test_tracker_finds_the_motion_up_to_the_size_priors_scale(scale):
    """An obstacle ``scale`` times the prior is seen ``scale`` times farther: position and
    relative velocity come out divided by ``scale``; the cues do not depend on it."""
    dt, r0 = 0.05, 0.2
    own = np.array([0.5, 0.0])
    vo = np.array([-0.1, -0.3])
    p0 = np.array([4.0, 2.5])
    trk = CameraTracker(1, dt, TrackerParams(radius_prior=r0, bearing_sigma=1e-3))
    for k in range(60):
        b, s = _readings(scale * r0, k * dt, p0, vo - own)
        track = trk.step(np.zeros(1), np.full(1, 0.5), np.full(1, b), np.full(1, s))
    p_true = p0 + (vo - own) * 59 * dt
    assert track.rel_pos[0] == pytest.approx(p_true / scale, rel=0.02, abs=0.02)
    w_est = track.velocity[0] - own
    assert w_est == pytest.approx((vo - own) / scale, abs=0.03)
    tau_t, rate_t, miss_t = encounter_cues(p_true, vo - own, scale * r0)
    tau_e, rate_e, miss_e = encounter_cues(track.rel_pos[0], w_est, r0)
    assert tau_e == pytest.approx(tau_t, rel=0.05)
    assert rate_e == pytest.approx(rate_t, abs=0.005)
    assert miss_e == pytest.approx(miss_t, rel=0.05, abs=0.05)


def test_tracker_drops_a_track_after_lost_after_seconds_without_readings():
    trk = CameraTracker(1, 0.1, TrackerParams(lost_after=0.5))
    trk.step(np.zeros(1), np.zeros(1), np.full(1, 0.1), np.full(1, 0.2))
    nan = np.full(1, np.nan)
    alive = [bool(trk.step(np.zeros(1), np.zeros(1), nan, nan).alive[0]) for _ in range(8)]
    assert alive[:4] == [True] * 4 and not alive[-1]


@settings(max_examples=60, deadline=None)
@given(
    st.floats(1.0, 6.0), st.floats(-math.pi, math.pi), st.floats(0.05, 1.0),
    st.floats(-0.4, 0.4),
)  # fmt: skip
def test_predicted_miss_in_sizes_is_the_closed_form_of_los_rate_tau_and_size(rho, lam, speed, off):
    """miss / D = |lambda' tau| / (theta sqrt(1 + (lambda' tau)^2)) for a small theta."""
    r0 = 0.01  # a small disc: theta ~ 2 r0 / rho
    p = rho * np.array([math.cos(lam), math.sin(lam)])
    w = -speed * np.array([math.cos(lam + off), math.sin(lam + off)])  # approaching
    dmin, _t_star, _side = predicted_miss(p, w, 1e9)
    tau, _rate, miss_sizes = encounter_cues(p, w, r0)
    assert tau == pytest.approx(rho / (speed * math.cos(off)), rel=1e-9)
    assert dmin == pytest.approx(rho * abs(math.sin(off)), abs=1e-9)
    assert miss_sizes == pytest.approx(dmin / (2 * r0), rel=1e-3)


def _crossing(method, offset, ratio=1.0, angle=90.0, noise=2.0, **avoid):
    sc = build_scenario(
        base_scenario(method),
        {
            "obstacles.0.heading": -math.radians(angle),  # from the left
            "obstacles.0.speed_ratio": ratio,
            "obstacles.0.collision_time": 12.0,
            "obstacles.0.closest_approach": offset,
            "sensor.bearing_noise": math.radians(noise),
        },
    )
    if avoid:
        sc = sc.model_copy(update={"avoidance": sc.avoidance.model_copy(update=avoid)})
    return sc


OFFSETS = [-0.6, -0.3, -0.1, 0.0, 0.1, 0.3, 0.6]


def test_los_ttc_keeps_dsf_crossing_from_the_left_at_equal_speed_where_los_does_not():
    seeds = np.arange(len(OFFSETS))
    los = simulate_scenarios([_crossing("los", c) for c in OFFSETS], seeds, record=False)
    assert np.any(los.metrics["safety_violation"])
    ttc = simulate_scenarios([_crossing("los-ttc", c) for c in OFFSETS], seeds, record=True)
    assert not np.any(ttc.metrics["safety_violation"])
    assert np.all(ttc.metrics["min_distance"] >= 0.3)
    # and it is back on the path by the end (released on a predicted clear miss)
    assert np.all(np.abs(ttc.traj[:, -1, 2]) < 0.1)


def test_camera_fed_baseline_sees_only_its_estimate():
    """orca-cam with a size prior twice too small places the obstacle at half its distance."""
    from losavoid.experiments.baselines import camera_fed

    seen = []
    orig = camera_fed.CameraFed.step

    def spy(self, obs):
        assert obs.rel_pos is None and obs.obs_vel is None  # no true state reaches it
        out = orig(self, obs)
        seen.append(self.tracker.track.rel_pos[0].copy())
        return out

    camera_fed.CameraFed.step = spy
    try:
        sc = _crossing("orca-cam", 0.0, noise=0.0, diameter=0.2, bearing_sigma=1e-3)
        res = simulate_scenarios([sc], record=True)
    finally:
        camera_fed.CameraFed.step = orig
    traj = res.traj[0]
    k = next(i for i, p in enumerate(seen) if np.hypot(*p) > 0 and i > 10 and traj[i, 6] < 1.8)
    true = traj[k, 12:14] - traj[k, 1:3]
    assert np.hypot(*seen[k]) == pytest.approx(0.5 * np.hypot(*true), rel=0.1)


@pytest.mark.parametrize("case", [1, 2, 3, 4])
def test_los_ttc_keeps_dsf_in_the_thesis_cases_with_a_sized_obstacle(case):
    from losavoid.runs import run_scenario
    from losavoid.scenario import Scenario, load_scenario

    data = load_scenario(f"thesis-{case}").model_dump(mode="json")
    data["obstacles"][0]["radius"] = 0.2
    data["avoidance"] = {"method": "los-ttc", "detection_radius": 2.0}
    run = run_scenario(Scenario.model_validate(data))
    assert run.summary["min_distance"] >= data["safety_distance"]
    # back on the path soon after (it releases; thesis-4 rejoins after 5.1 s: the law keeps
    # clear of every likely obstacle velocity while the track is young)
    assert run.summary["time_to_rejoin"] is not None and run.summary["time_to_rejoin"] < 6.0


def test_runtime_measures_the_apparent_size_from_the_poses():
    from losavoid.robot.mocap import BodyPose
    from losavoid.robot.runtime import measure

    robot = BodyPose("robot", 0.0, 0.0, 0.0, 0.0, True, 0.0, 0.0)
    near = BodyPose("obstacle_0", 2.0, 0.0, 0.0, 0.0, True, 0.0, 0.0)
    m = measure(robot, [(near, 0.2)])
    assert m["size"] == pytest.approx(2 * math.asin(0.2 / 2.0))
    assert math.isnan(measure(robot, [(near, 0.0)])["size"])  # a point has no size
    assert math.isnan(measure(robot, [])["size"])


def test_ttc_supervisor_steps_the_law_on_one_robot_as_the_harness_does():
    """The robot's supervisor, in a plain closed loop (ideal unicycle), keeps dsf in thesis-4."""
    from pathlib import Path

    from losavoid.laws.supervisor import Measurement, Pose, SupervisorState
    from losavoid.robot.runtime import make_supervisor
    from losavoid.scenario import load_scenario

    sc = load_scenario(Path(__file__).parent.parent / "examples" / "thesis-4-ttc.yaml")
    sv = make_supervisor(sc)
    state = SupervisorState()
    x, y, psi = sc.robot.start.x, sc.robot.start.y, sc.robot.start.heading
    ob = sc.obstacles[0]
    ox, oy, vx, vy = ob.start.x, ob.start.y, ob.velocity.x, ob.velocity.y
    dt, dmin = 0.02, np.inf
    for k in range(int(sc.duration / dt)):
        rng = math.hypot(ox - x, oy - y) - ob.radius
        dmin = min(dmin, rng)
        size = 2 * math.asin(ob.radius / (rng + ob.radius))
        bearing = math.atan2(oy - y, ox - x) - psi
        meas = Measurement(bearing, math.inf, size)  # the law must not need the range
        cmd, state = sv.step(Pose(x, y, psi), meas, k * dt, state)
        x += cmd.speed * math.cos(psi) * dt
        y += cmd.speed * math.sin(psi) * dt
        psi += cmd.turn_rate * dt
        ox, oy = ox + vx * dt, oy + vy * dt
    assert dmin >= sc.safety_distance
    assert not state.active


@pytest.mark.parametrize("method", ["cbf", "los-ttc"])
def test_a_sensor_delay_hands_the_harness_methods_the_reading_of_then(method):
    """With a 0.5 s delay a method first acts half a second later on the same encounter."""
    base = _crossing(method, 0.05, ratio=0.0, angle=90.0, noise=0.0)
    delayed = base.model_copy(update={"sensor": base.sensor.model_copy(update={"delay": 0.5})})
    now = simulate_scenarios([base], record=False).metrics["detection_time"][0]
    late = simulate_scenarios([delayed], record=False).metrics["detection_time"][0]
    assert late - now == pytest.approx(0.5, abs=0.1)


@settings(max_examples=80, deadline=None)
@given(
    st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.floats(1e-4, 1.0), st.floats(1e-4, 1.0),
    st.floats(-0.99, 0.99), st.floats(0.0, 3.0),
)  # fmt: skip
def test_velocity_hypotheses_lie_k_standard_deviations_out_on_the_principal_axes(
    vx, vy, s1, s2, corr, k
):
    """Each of the four is the mean moved k sigma (Mahalanobis) both ways along an axis."""
    from losavoid.laws.ttc_unit import velocity_hypotheses

    p22, p33, p23 = s1 * s1, s2 * s2, corr * s1 * s2
    hyp = velocity_hypotheses(vx, vy, p22, p23, p33, k)
    assert hyp[0] == pytest.approx([vx, vy])
    cov = np.array([[p22, p23], [p23, p33]])
    inv = np.linalg.inv(cov)
    d = hyp[1:] - hyp[0]
    maha = np.einsum("ni,ij,nj->n", d, inv, d)
    assert maha == pytest.approx(np.full(4, k * k), rel=1e-5, abs=1e-9)
    assert d[0] == pytest.approx(-d[1], abs=1e-12) and d[2] == pytest.approx(-d[3], abs=1e-12)
    assert float(d[0] @ d[2]) == pytest.approx(0.0, abs=1e-9)  # the principal axes
    # the first pair is the long axis: the variance along it is the covariance's largest
    if k > 1e-3:
        e = d[0] / np.linalg.norm(d[0])
        assert e @ cov @ e == pytest.approx(np.linalg.eigvalsh(cov)[-1], rel=1e-6, abs=1e-12)


def test_los_ttc_clears_the_likely_obstacle_velocities_in_a_fast_head_on_with_a_small_obstacle():
    """Head-on at equal speed, an obstacle 30 % smaller than the prior, first seen at R:
    planning on the tracker's mean velocity alone (``velocity_margin = 0``: the track starts
    at rest and the looming takes about a second to show the approach) runs into it; clearing
    one standard deviation of the velocity keeps dsf."""
    from losavoid.experiments.suite import SuiteSpec, suite_cells

    suite = SuiteSpec(name="t", trials=1, noise_deg=2.0, obstacle_radius=0.14, size_prior=0.4,
                      families=("crossing",), angles=(90,), ratios=(1.0,))  # fmt: skip
    cell = next(c for c in suite_cells(suite) if c.encounter == "head-on")
    offsets = np.tile(np.linspace(-0.3, 0.3, 8), 4)
    seeds = np.arange(len(offsets))

    def run(margin):
        base = base_scenario("los-ttc", suite, cell)
        base["avoidance"]["velocity_margin"] = margin
        fixed = {"obstacles.0.collision_time": cell.meeting_time(0.14),
                 "obstacles.0.heading": cell.heading, "obstacles.0.speed_ratio": 1.0}  # fmt: skip
        from losavoid.scenario import Scenario

        sc = Scenario.model_validate(base)
        scs = [build_scenario(sc, {**fixed, "obstacles.0.closest_approach": c}) for c in offsets]
        return simulate_scenarios(scs, seeds, record=False).metrics

    assert np.any(run(0.0)["safety_violation"])
    kept = run(1.0)
    assert not np.any(kept["safety_violation"]), np.asarray(kept["min_distance"])


def test_los_ttc_lets_a_fast_obstacle_from_behind_pass_on_the_side_it_is_seen_on():
    """Overtaken at twice the robot's speed, the obstacle passing 0.6-1 m to either side (it
    misses without avoidance). While the likely velocities disagree on the side, the law keeps
    the obstacle on the side it is seen on; for one behind, which approaches moving forward,
    that is the other sign of the LOS rotation than for one ahead. With the sign of one ahead,
    the robot crossed in front of it (0.205 of the standard suite's trials under dsf)."""
    from losavoid.experiments.suite import SuiteSpec, suite_cells
    from losavoid.scenario import Scenario

    suite = SuiteSpec(name="t", trials=1, noise_deg=2.0, families=("overtaken",),
                      overtaken_ratios=(2.0,))  # fmt: skip
    (cell,) = suite_cells(suite)
    offsets = np.tile([-1.0, -0.9, -0.8, -0.7, -0.6, 0.6, 0.7, 0.8, 0.9, 1.0], 2)
    sc = Scenario.model_validate(base_scenario("los-ttc", suite, cell))
    fixed = {"obstacles.0.collision_time": cell.meeting_time(0.2),
             "obstacles.0.heading": cell.heading, "obstacles.0.speed_ratio": 2.0}  # fmt: skip
    scs = [build_scenario(sc, {**fixed, "obstacles.0.closest_approach": c}) for c in offsets]
    m = simulate_scenarios(scs, np.arange(len(offsets)), record=False).metrics
    assert not np.any(m["safety_violation"]), np.asarray(m["min_distance"])
