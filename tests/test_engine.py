"""The batched engine: against an independent ODE solution, batching, seeds, motion models."""

import numba
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from helpers import scenario_with
from losavoid.geometry import eta_from_los, los_angle
from losavoid.scenario import Scenario
from losavoid.sim.engine import Batch, simulate, simulate_batch
from losavoid.sim.models import half_step_rotation


def _reference_min_distance(sc: Scenario) -> float:
    """psi' = clip(-k eta, +-L) while d <= R, else 0, at constant speed: solve_ivp with events."""
    r, ob = sc.robot, sc.obstacles[0]
    k, lim, R = sc.avoidance.gain, r.turn_rate_limit, sc.avoidance.detection_radius
    v, ovx, ovy = r.speed, ob.velocity.x, ob.velocity.y

    def obstacle(t):
        return ob.start.x + ovx * t, ob.start.y + ovy * t

    def dist(t, s):
        ox, oy = obstacle(t)
        return np.hypot(ox - s[0], oy - s[1])

    def rhs(inside):
        def f(t, s):
            ox, oy = obstacle(t)
            eta = eta_from_los(s[2], los_angle(s[0], s[1], ox, oy))
            w = np.clip(-k * eta, -lim, lim) if inside else 0.0
            return [v * np.cos(s[2]), v * np.sin(s[2]), w]

        return f

    def crossing(t, s):
        return dist(t, s) - R

    crossing.terminal = True
    t, s = 0.0, np.array([r.start.x, r.start.y, r.start.heading])
    d_min = dist(0.0, s)
    while t < sc.duration - 1e-12:
        inside = dist(t, s) <= R
        sol = solve_ivp(
            rhs(inside),
            (t, sc.duration),
            s,
            events=crossing,
            rtol=1e-11,
            atol=1e-12,
            max_step=0.01,
            dense_output=True,
        )
        ts = np.linspace(t, sol.t[-1], max(2, int((sol.t[-1] - t) / 1e-4)))
        d_min = min(d_min, min(dist(tt, sol.sol(tt)) for tt in ts))
        t, s = sol.t[-1], sol.y[:, -1]
        if sol.status == 1:  # crossed R: step just past the event
            s = sol.sol(t + 1e-9)
            t += 1e-9
    return d_min


@pytest.mark.parametrize("velocity", [(0.0, 0.0), (-0.2, 0.05)])
def test_closed_loop_matches_solve_ivp(hold_course, velocity):
    hold_course["dt"] = 0.001
    hold_course["obstacles"][0]["velocity"] = {"x": velocity[0], "y": velocity[1]}
    sc = Scenario.model_validate(hold_course)
    res = simulate(sc)
    ref = _reference_min_distance(sc)
    assert res.metrics["avoidance_time"][0] > 1.0  # the law really acted
    assert abs(res.metrics["min_distance"][0] - ref) < 1e-3


def test_hold_course_turn_rate_is_exactly_the_saturated_law(hold_course):
    sc = Scenario.model_validate(hold_course)
    traj = simulate(sc).trajectory(0)
    k, lim = sc.avoidance.gain, sc.robot.turn_rate_limit
    inside = traj["d"] <= sc.avoidance.detection_radius
    expected = np.where(inside, np.clip(-k * traj["eta"], -lim, lim), 0.0)
    np.testing.assert_allclose(traj["turn_rate"], expected, atol=1e-12)
    np.testing.assert_allclose(traj["speed"], sc.robot.speed)


def test_straight_and_arc_motion_are_exact(hold_course):
    hold_course["obstacles"][0]["start"] = {"x": 100.0, "y": 100.0}
    hold_course["robot"]["tracking_error"] = {"turn_rate": 0.4, "kind": "bias"}
    sc = Scenario.model_validate(hold_course)
    traj = simulate(sc).trajectory(0)
    # turn rate 0 commanded, +0.4 rad/s bias: a circle of radius v / w through the origin
    v, w = 0.5, 0.4
    t = traj["t"].to_numpy()
    np.testing.assert_allclose(traj["x"], v / w * np.sin(w * t), atol=1e-9)
    np.testing.assert_allclose(traj["y"], v / w * (1 - np.cos(w * t)), atol=1e-9)


def test_batch_results_equal_single_runs():
    scs = [
        scenario_with(
            "thesis-3",
            sensor__bearing_noise=0.02,
            robot__tracking_error={"speed": 0.05, "turn_rate": 0.1},
        ),
        scenario_with("thesis-1"),
        scenario_with("thesis-4", avoidance__gain=2.5),
        scenario_with(  # more obstacles, other kinds, a polyline: the batch pads all of it
            "thesis-3",
            path={"kind": "waypoints", "points": [[0, 0], [5, 5], [10, 5]]},
            sensor__delay=0.05,
            obstacles=[
                {
                    "kind": "waypoints",
                    "start": {"x": 8.0, "y": 2.0},
                    "waypoints": [[2.0, 8.0], [0.0, 0.0]],
                    "speed": 0.3,
                },
                {"kind": "pursuit", "start": {"x": 1.0, "y": 9.0}, "speed": 0.2, "radius": 0.4},
                {"start": {"x": 3.0, "y": 3.0}},
            ],
        ),
    ]
    seeds = [11, 12, 13, 14]
    both = simulate(scs, seeds=seeds, record=False)
    for i, (sc, seed) in enumerate(zip(scs, seeds, strict=True)):
        one = simulate(sc, seeds=[seed], record=False)
        for name, values in both.metrics.items():
            np.testing.assert_allclose(
                values[i], one.metrics[name][0], rtol=0, atol=1e-12, err_msg=name
            )
    # order does not matter either
    rev = simulate(scs[::-1], seeds=seeds[::-1], record=False)
    np.testing.assert_array_equal(rev.metrics["min_distance"][::-1], both.metrics["min_distance"])


def test_recording_changes_no_result(hold_course):
    """The kernel compiled without the recording code gives the same numbers, bit for bit."""
    scs = [
        scenario_with({**hold_course, "sensor": {"bearing_noise": 0.03}}),
        scenario_with("thesis-1", sensor__bearing_noise=0.02),
        scenario_with("thesis-3", robot__tracking_error={"speed": 0.05, "turn_rate": 0.1}),
    ]
    batch = Batch.from_scenarios(scs)
    keys = np.array([3, 5, 7], np.uint64)
    plain = simulate_batch(batch, keys, record=False)
    recorded = simulate_batch(batch, keys, record=[1])
    assert plain.traj.shape[0] == 0 and recorded.traj.shape[0] == 1
    for name, values in plain.metrics.items():
        np.testing.assert_array_equal(values, recorded.metrics[name], err_msg=name)
    traj = recorded.trajectory(1)
    assert traj["d"].min() == pytest.approx(recorded.metrics["min_distance"][1], abs=1e-12)
    with pytest.raises(KeyError, match="trial 0 was not recorded"):
        recorded.trajectory(0)


def test_lazy_range_gives_the_exact_ranges_metrics(hold_course):
    """One obstacle, no delay, nothing recorded: the range enclosure changes no bit.

    Recording turns the enclosure off (every range is np.hypot's), so the two runs
    compare the lazy range against the exact one, over radii, triggers with and
    without hysteresis, moving obstacles and tracking errors.
    """
    sc = scenario_with({**hold_course, "sensor": {"bearing_noise": 0.03}})
    n = 120
    batch = Batch.tile(sc, n)
    rng = np.random.default_rng(11)
    batch.obs_radius[:, 0] = rng.choice([0.0, 0.2, 0.5, 2.5], n)
    batch.obs_vel[:, 0] = rng.uniform(-0.4, 0.4, (n, 2))
    batch.method["detection_radius"][:] = rng.choice([0.3, 1.0, 1.5, 4.0], n)
    batch.method["release_radius"][:] = batch.method["detection_radius"] * rng.choice([1.0, 1.5], n)
    batch.method["kind"][:] = rng.choice([0, 1], n)
    batch.actuator["turn_error"][::3] = 0.2
    keys = np.arange(n, dtype=np.uint64)
    lazy = simulate_batch(batch, keys, record=False)
    exact = simulate_batch(batch, keys, record=True)
    assert lazy.metrics["avoidance_time"].max() > 0.0  # some trials do avoid
    for name, values in lazy.metrics.items():
        assert values.tobytes() == exact.metrics[name].tobytes(), name


def test_coasting_gives_the_full_steps_metrics(hold_course):
    """Steps beyond every radius coast (poses and running minimum only): no bit changes.

    Recording turns coasting off too, so the two runs compare it against the full step,
    over encounters from every direction at several miss distances (some never trigger,
    so their minimum comes from coasted steps), obstacle radii, release radii, the
    orbit-side rules (``los-side`` reads bearings beyond R), a biased speed error and a
    robot that turns (never coasts).
    """
    sc = scenario_with({**hold_course, "duration": 16.0, "sensor": {"bearing_noise": 0.03}})
    n = 160
    batch = Batch.tile(sc, n)
    rng = np.random.default_rng(12)
    heading = rng.uniform(-np.pi, np.pi, n)
    miss = rng.choice([0.0, 0.5, 1.4, 2.0, 3.0, 6.0], n)
    v_o = rng.choice([0.0, 0.3, 0.8], n)
    vel = v_o[:, None] * np.c_[np.cos(heading), np.sin(heading)]
    meet = np.c_[0.5 * 8.0 - miss * np.sin(heading), miss * np.cos(heading)]
    batch.obs0[:, 0] = meet - 8.0 * vel  # at t = 8 s the obstacle passes `miss` from the robot
    batch.obs_vel[:, 0] = vel
    batch.obs_radius[:, 0] = rng.choice([0.0, 0.2, 1.0], n)
    batch.method["detection_radius"][:] = rng.choice([0.5, 1.5, 2.5], n)
    batch.method["release_radius"][:] = batch.method["detection_radius"] * rng.choice([1.0, 1.3], n)
    batch.method["side_mode"][:] = rng.choice([0, 1, 2], n)
    batch.method["lookout"][:] = np.where(batch.method["side_mode"] == 1, 0.5, 0.0)
    batch.actuator["speed_error"][::4] = 0.05
    batch.actuator["bias"][::4] = True
    batch.actuator["turn_error"][1::8] = 0.1
    keys = np.arange(n, dtype=np.uint64)
    lazy = simulate_batch(batch, keys, record=False)
    exact = simulate_batch(batch, keys, record=True)
    never = lazy.metrics["avoidance_time"] == 0.0
    assert never.sum() > 10 and (~never).sum() > 10  # both kinds of trial are there
    for name, values in lazy.metrics.items():
        assert values.tobytes() == exact.metrics[name].tobytes(), name


def test_noise_depends_on_seed_only():
    sc = scenario_with("thesis-3", sensor__bearing_noise=0.05)
    a = simulate([sc, sc], seeds=[1, 2], record=False).metrics["min_distance"]
    b = simulate([sc, sc], seeds=[1, 2], record=False).metrics["min_distance"]
    np.testing.assert_array_equal(a, b)
    assert a[0] != a[1]


def test_tile_matches_from_scenarios():
    sc = scenario_with("thesis-2", sensor__bearing_noise=0.03)
    keys = np.arange(5, dtype=np.uint64) * np.uint64(7919)
    a = simulate_batch(Batch.tile(sc, 5), keys).metrics["min_distance"]
    b = simulate_batch(Batch.from_scenarios([sc] * 5), keys).metrics["min_distance"]
    np.testing.assert_array_equal(a, b)
    assert len(set(a.tolist())) == 5


def test_sensor_delay_shifts_the_reaction(hold_course):
    sc0 = Scenario.model_validate(hold_course)
    hold_course["sensor"] = {"delay": 0.5}
    sc1 = Scenario.model_validate(hold_course)
    t0 = simulate(sc0).trajectory(0)
    t1 = simulate(sc1).trajectory(0)
    first0 = t0["t"][t0["active"]].iloc[0]
    first1 = t1["t"][t1["active"]].iloc[0]
    assert first1 == pytest.approx(first0 + 0.5, abs=1e-9)


def test_obstacle_motion_models(hold_course):
    hold_course["duration"] = 4.0
    hold_course["obstacles"] = [
        {"start": {"x": 5.0, "y": 5.0}, "velocity": {"x": 0.1, "y": -0.2}},
        {
            "start": {"x": 5.0, "y": -5.0},
            "kind": "waypoints",
            "waypoints": [[6.0, -5.0]],
            "speed": 0.5,
        },
        {
            "start": {"x": -5.0, "y": -5.0},
            "kind": "schedule",
            "schedule_times": [0.0, 1.0],
            "schedule_velocities": [[1.0, 0.0], [0.0, 1.0]],
        },
        {"start": {"x": -6.0, "y": 6.0}, "kind": "pursuit", "speed": 0.3},
    ]
    traj = simulate(Scenario.model_validate(hold_course)).trajectory(0)
    end = traj.iloc[-1]
    assert (end["obstacle0_x"], end["obstacle0_y"]) == pytest.approx((5.4, 4.2))
    assert (end["obstacle1_x"], end["obstacle1_y"]) == pytest.approx((6.0, -5.0))  # stopped
    assert (end["obstacle2_x"], end["obstacle2_y"]) == pytest.approx((-4.0, -2.0))
    start = traj.iloc[0]
    d0 = np.hypot(start["obstacle3_x"] - start["x"], start["obstacle3_y"] - start["y"])
    d1 = np.hypot(end["obstacle3_x"] - end["x"], end["obstacle3_y"] - end["y"])
    assert d1 < d0 - 0.3 * 4.0 + 0.5 * 4.0 + 1e-9  # closes at its speed at least relative


def test_intercept_obstacle_hits_a_robot_that_does_not_avoid(hold_course):
    hold_course["avoidance"]["detection_radius"] = 1e-3  # avoidance effectively off
    hold_course["obstacles"] = [{"start": {"x": 3.0, "y": 4.0}, "kind": "intercept", "speed": 0.45}]
    res = simulate(Scenario.model_validate(hold_course), record=False)
    assert res.metrics["min_distance"][0] < 0.02
    hold_course["obstacles"][0]["kind"] = "pursuit"  # slower than the robot: never catches it
    res = simulate(Scenario.model_validate(hold_course), record=False)
    assert res.metrics["min_distance"][0] > 1.0


def test_tracking_error_stays_within_bounds(hold_course):
    hold_course["obstacles"][0]["start"] = {"x": 100.0, "y": 0.0}
    hold_course["robot"]["tracking_error"] = {"speed": 0.1, "turn_rate": 0.2}
    traj = simulate(Scenario.model_validate(hold_course), seeds=3).trajectory(0)
    step = np.hypot(np.diff(traj["x"]), np.diff(traj["y"])) / 0.01
    assert step.max() <= 0.6 + 1e-9 and step.min() >= 0.4 - 1e-9
    assert step.std() > 0.01  # it is really random
    turn = np.diff(np.unwrap(traj["heading"])) / 0.01
    assert np.abs(turn).max() <= 0.2 + 1e-9


def test_reported_eta_and_lambda_follow_the_conventions(hold_course):
    traj = simulate(Scenario.model_validate(hold_course)).trajectory(0)
    row = traj.iloc[0]
    assert row["lambda"] == pytest.approx(np.arctan2(0.1, 4.0))
    assert row["eta"] == pytest.approx(np.pi / 2 - np.arctan2(0.1, 4.0))
    # the robot ends up passing with the obstacle on its left: it turned right (clockwise)
    assert traj["turn_rate"][traj["active"]].iloc[0] < 0


@numba.njit
def _compiled_half_step_rotation(half):
    return half_step_rotation(half)


@given(st.one_of(st.just(0.0), st.floats(-1e-7, 1e-7), st.floats(-1.5, 1.5)))
def test_compiled_half_step_rotation_equals_the_numpy_version(half):
    """The engine's branchy version (a straight step skips the trigonometry) changes no value."""
    got = _compiled_half_step_rotation(half)
    assert got == tuple(float(v) for v in half_step_rotation(half))


def test_kernel_cache_is_stamped_with_every_source_file(tmp_path):
    """An edit to a law in another module must recompile the cached kernel, not reuse it."""
    from losavoid.sim import jitcache, kernel

    locator = kernel.kernel._cache._impl.locator
    assert isinstance(locator, jitcache.PackageInTreeLocator | jitcache.PackageUserDirLocator)
    assert locator.get_source_stamp() == jitcache.source_stamp(jitcache.PACKAGE_DIR)
    (tmp_path / "laws").mkdir()
    law = tmp_path / "laws" / "avoidance.py"
    law.write_text("def law(eta, k):\n    return -k * eta\n")
    before = jitcache.source_stamp(tmp_path)
    assert jitcache.source_stamp(tmp_path) == before
    law.write_text("def law(eta, k):\n    return k * eta\n")
    assert jitcache.source_stamp(tmp_path) != before


def test_read_only_install_falls_back_to_a_stamped_user_cache(monkeypatch, tmp_path):
    """No writable __pycache__: the user-wide cache, still stamped with the whole package."""
    from numba.core import caching

    from losavoid.sim import jitcache, kernel

    def unwritable(self):
        raise OSError("read-only file system")

    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(caching.config, "CACHE_DIR", "")
    monkeypatch.setattr(caching.InTreeCacheLocator, "ensure_cache_path", unwritable)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setenv("HOME", str(tmp_path))
    locator = caching.CompileResultCacheImpl(kernel.kernel.py_func).locator
    assert isinstance(locator, jitcache.PackageUserWideLocator)
    assert locator.get_source_stamp() == jitcache.package_source_stamp()


def test_batch_packs_each_trial_like_its_own_supervisor():
    """Trials sharing sub-objects (as a sweep's do) still get their own parameter vectors."""
    from losavoid import scenario_records as rec
    from losavoid.experiments.overrides import build_scenario

    base = scenario_with("thesis-4")
    changes = [
        {},
        {"avoidance.gain": 2.5},
        {"avoidance.trigger": "range"},
        {"avoidance.release_radius": 2.5},
        {"avoidance.detection_radius": 1.2},
        {"robot.speed": 0.3},
        {"follower.heading_p": 0.7},
        {"path.heading": 0.3},
        {},
    ]
    scs = [build_scenario(base, c) for c in changes]
    assert scs[1].path is scs[0].path  # shared, as in a sweep: the case the packing reuses
    batch = Batch.from_scenarios(scs)
    for i, s in enumerate(scs):
        for name, pack in [
            ("method", rec.method_record),
            ("limits", rec.limits),
            ("follower", rec.follower_gains),
            ("path", rec.path_params),
        ]:
            assert batch.__dict__[name][i].tolist() == tuple(pack(s)), (name, changes[i])


def _other_values(name, info, a) -> list:
    """Valid values of avoidance field ``name`` other than ``a``'s, from its annotation."""
    import typing

    now = getattr(a, name)
    ann = info.annotation
    options = typing.get_args(ann) if typing.get_origin(ann) is typing.Literal else None
    if options is not None:
        return [v for v in options if v != now]
    if now is None:  # an optional radius: beyond the detection radius
        return [a.detection_radius + 1.0]
    if isinstance(now, bool):
        return [not now]
    if isinstance(now, int | float):
        return [type(now)(now * 1.5 + 1)]
    raise AssertionError(f"no other value for {name}={now!r}: teach this test its type")


def test_batch_packs_every_parameter_of_every_method():
    """A batch whose trials differ in any one parameter of any compiled method, sharing every
    other sub-object as a sweep's trials do, packs each trial as that trial alone does."""
    from losavoid.methods import get_method, method_names
    from losavoid.sim.engine import engine_methods

    base = scenario_with("thesis-2")
    tested = []
    for name in method_names():
        if get_method(name).runs_in != "engine":
            continue
        assert name in engine_methods()
        model = get_method(name).params
        a0 = model(detection_radius=base.avoidance.detection_radius)
        s0 = base.model_copy(update={"avoidance": a0})
        scs = [s0]
        for field, info in model.model_fields.items():
            if field == "method":
                continue
            for value in _other_values(field, info, a0):
                a = model.model_validate({**a0.model_dump(), field: value})
                scs.append(s0.model_copy(update={"avoidance": a}))  # path, robot shared
                tested.append((name, field))
        batch = Batch.from_scenarios(scs)
        for i, s in enumerate(scs):
            alone = Batch.from_scenarios([s])
            for rec in batch.records()._fields:
                assert getattr(batch, rec)[i].tolist() == getattr(alone, rec)[0].tolist(), (
                    name,
                    rec,
                    s.avoidance,
                )
    fields = {f for _, f in tested}
    assert {"gain", "rate_window", "lookout", "diameter", "release_radius"} <= fields


def test_a_lookout_axis_runs_each_value():
    """The case that hid: a los-side sweep over lookout [0, 3] ran its 3 m rows with 0."""
    from losavoid.laws.los_side import LosSideParams

    base = scenario_with("thesis-2")
    a0 = LosSideParams(detection_radius=base.avoidance.detection_radius, lookout=0.0)
    scs = [base.model_copy(update={"avoidance": a0.model_copy(update={"lookout": v})})
           for v in (0.0, 3.0)]  # fmt: skip
    assert Batch.from_scenarios(scs).method["lookout"].tolist() == [0.0, 3.0]
