"""Columnar trial set-up: the same batch, bit for bit, as one validated scenario per trial."""

from dataclasses import fields

import numpy as np
import pytest
import yaml

from losavoid.experiments import compute
from losavoid.experiments.columns import BadTrialError, columnar_batch
from losavoid.experiments.overrides import build_scenario
from losavoid.experiments.sweep_spec import SweepSpecError, parse_spec
from losavoid.experiments.trials import make_plan, trial_columns, trial_seeding
from losavoid.scenario import load_scenario
from losavoid.sim.engine import Batch
from test_sweep_common import TINY

U = {"uniform": {"low": -0.4, "high": 0.4}}
SPECS = {
    "tiny-drawn": TINY,
    "grid-only": {**TINY, "axes": {k: v for k, v in TINY["axes"].items() if "values" in v}},
    "heading-radius-choice": {
        **TINY,
        "axes": {
            "obstacles.0.heading": {"uniform": {"low": -3.14, "high": 3.14}},
            "avoidance.detection_radius": {"normal": {"mean": 2.0, "std": 0.2}},
            "robot.speed": {"choice": {"values": [0.4, 0.6]}},
            "avoidance.trigger": {"choice": {"values": ["range", "range_ahead"]}},
        },
    },
    "many-fields": {
        **TINY,
        "fixed": {
            "obstacles.0.collision_time": 2.0,
            "sensor.delay": 0.03,
            "follower.cross_i": 0.1,
        },
        "axes": {
            "avoidance.gain": {"uniform": {"low": 0.5, "high": 3.0}},
            "avoidance.release_radius": {"uniform": {"low": 2.1, "high": 3.0}},
            "follower.heading_p": {"values": [1.0, 2.0]},
            "robot.tracking_error.speed": {"uniform": {"low": 0.0, "high": 0.05}},
            "robot.turn_rate_limit": {"uniform": {"low": 1.0, "high": 3.0}},
            "obstacles.0.radius": {"uniform": {"low": 0.0, "high": 0.3}},
            "obstacles.0.speed": {"uniform": {"low": 0.1, "high": 0.6}},
            "duration": {"values": [1.5, 2.0]},
            "sensor.bearing_noise": {"uniform": {"low": 0.0, "high": 0.05}},
            "robot.speed": {"uniform": {"low": 0.3, "high": 0.7}},
        },
    },
    "hold-course-start": {
        **TINY,
        "base": "hold.yaml",  # the hold_course fixture, written beside the spec
        "fixed": {"duration": 2.0, "obstacles.0.velocity.y": 0.3, "obstacles.0.speed_ratio": 0.5},
        "axes": {
            "robot.start.heading": U,
            "robot.start.x": U,
            "obstacles.0.velocity.x": {"values": [0.1, -0.2]},
            "obstacles.0.collision_time": {"uniform": {"low": 1.0, "high": 3.0}},
            "obstacles.0.miss_distance": U,
        },
    },
}


def _chunk(plan, c):
    a, b = plan.chunk_bounds(c)
    trials = np.arange(a, b)
    _, gens = trial_seeding(plan.spec.seed, trials, generators=bool(plan.random_axes))
    return trials, trial_columns(plan, trials, gens)


@pytest.mark.parametrize("spec", SPECS.values(), ids=SPECS.keys())
def test_columnar_batch_is_the_per_trial_batch_bit_for_bit(spec, hold_course, tmp_path):
    (tmp_path / "hold.yaml").write_text(yaml.safe_dump(hold_course))
    plan = make_plan(parse_spec(spec), tmp_path)
    for c in range(plan.n_chunks):
        trials, columns = _chunk(plan, c)
        fast = compute._columnar(plan, columns, len(trials), int(trials[0]))
        assert fast is not None, "this spec is set up column by column"
        slow = compute._per_trial_batch(plan, columns, trials)
        for f in fields(Batch):
            got, want = getattr(fast, f.name), getattr(slow, f.name)
            if f.name in ("names", "unit"):
                assert got == want
                continue
            assert got.dtype == want.dtype and got.shape == want.shape, f.name
            for name in got.dtype.names or [None]:  # field by field: padding bytes are not data
                g, w = (got, want) if name is None else (got[name], want[name])
                assert np.ascontiguousarray(g).tobytes() == np.ascontiguousarray(w).tobytes(), (
                    f.name,
                    name,
                )


def test_a_parameter_outside_the_columns_keeps_the_per_trial_way():
    spec = {**TINY, "axes": {**TINY["axes"], "path.heading": {"values": [0.5, 0.7]}}}
    plan = make_plan(parse_spec(spec))
    trials, columns = _chunk(plan, 0)
    assert compute._columnar(plan, columns, len(trials), 0) is None


BASE = load_scenario("thesis-4")
BAD = [0.0, -1.0, np.nan, np.inf, 1e308]
CASES = [
    ("avoidance.gain", [*BAD, 0.5]),
    ("avoidance.detection_radius", [*BAD, 0.5]),
    ("avoidance.release_radius", [*BAD, 1.0, 2.5]),  # base detection radius 2 m
    ("sensor.bearing_noise", [*BAD, 0.02]),
    ("sensor.delay", [*BAD, 0.05]),
    ("duration", [*BAD, 0.001, 3.0]),  # dt 0.01 > 0.001
    ("robot.speed", [*BAD, 0.9, 0.4]),  # 0.9 > speed_limits max 0.7: refused by both
    ("robot.turn_rate_limit", [*BAD, 1.0]),
    ("robot.tracking_error.speed", [*BAD, 0.1]),
    ("follower.lookahead", [*BAD, 0.3]),
    ("follower.speed_i", [*BAD, 0.3]),
    ("safety_distance", [*BAD, 0.2]),
    ("rejoin_tolerance", [*BAD, 0.2]),
    ("obstacles.0.radius", [*BAD, 0.2]),
    ("obstacles.0.speed_ratio", [*BAD, 2.0]),
    ("obstacles.0.heading", [*BAD, 2.0]),
    ("obstacles.0.collision_time", [*BAD, 2.0]),
]


@pytest.mark.parametrize(("path", "values"), CASES, ids=[c[0] for c in CASES])
def test_column_checks_accept_exactly_what_the_scenario_accepts(path, values):
    for v in values:
        try:
            build_scenario(BASE, {path: v})
            valid = True
        except SweepSpecError:
            valid = False
        try:
            col = [values[-1], v]  # the last value is valid

            def row(j, col=col):
                return build_scenario(BASE, {path: col[j]})

            columnar_batch(BASE, BASE, {}, {path: col}, 2, row)
            ok = True
        except BadTrialError as bad:
            assert bad.index == 1
            ok = False
        except SweepSpecError:  # the net: the extreme rows' scenarios are validated too
            ok = False
        assert ok == valid, (path, v)


def test_a_bad_drawn_value_is_reported_by_its_trial_and_field():
    spec = {**TINY, "axes": {"avoidance.gain": {"uniform": {"low": -1.0, "high": 1.0}}}}
    plan = make_plan(parse_spec({**spec, "trials": 40, "chunk_size": 40}))
    with pytest.raises(
        SweepSpecError, match=r"trial \d+: avoidance\.gain: Input should be greater"
    ):
        compute.compute_chunk(plan, 0)


@pytest.mark.parametrize("root", [0, 11, 2**40 + 3])
def test_vectorised_uniform_draws_equal_numpy_generators(root):
    from losavoid.experiments import seeding

    trials = np.array([0, 1, 5, 99_999, 2**31 + 7, 2**32 - 1])
    u = seeding.uniform_doubles(seeding.trial_states(root, trials, 4), 3)
    for j, t in enumerate(trials):
        rng = np.random.default_rng(np.random.SeedSequence(root, spawn_key=(int(t),)))
        assert rng.random(3).tolist() == u[j].tolist()
        rng = np.random.default_rng(np.random.SeedSequence(root, spawn_key=(int(t),)))
        assert rng.uniform(-3.1, 2.0) == -3.1 + (2.0 - -3.1) * u[j, 0]
