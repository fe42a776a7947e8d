"""The time-varying falsifier: replay agreement, teeth, and soundness of the certificate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import SMALL_ADVERSARY, attack_certified_cells, small_robot_spec
from losavoid.certify import adversary, reach
from losavoid.certify.progress import available_cpus, configure_threads
from losavoid.certify.spec import parse_spec

SPEC = small_robot_spec()
SMALL = SMALL_ADVERSARY


def test_replay_agrees_with_the_search_integrator():
    """A random schedule: RK4 in the search and solve_ivp in replay give the same minimum."""
    spec = parse_spec(SPEC)
    m = reach.model_record(spec, 1.0, 0.05)
    rng = np.random.default_rng(0)
    n = 40
    u = np.column_stack(
        [
            rng.uniform(0.2, 0.5, n),
            rng.uniform(-0.2, 0.2, n),
            rng.uniform(-0.05, 0.05, n),
            rng.uniform(-math.pi, math.pi, n),
        ]
    )
    dmin, tmin, texit = adversary._simulate(1.2, 2.5, u, m, 0.25, 0.025, 10.0)
    att = adversary.Attack(1.2, 2.5, 0.05, 1.0, 0.25, 0.025, u, dmin, tmin, texit)
    back = adversary.Attack.from_dict(att.to_dict())
    rep = adversary.replay(spec, back)
    # the search samples d at its steps, the replay minimises the dense output between them
    assert dmin - 1e-4 <= rep["min_distance"] <= dmin + 1e-9
    d = np.hypot(*(rep["obstacle"] - rep["robot"][:, :2]).T)
    assert d[0] == pytest.approx(1.2)
    assert np.all(d >= rep["min_distance"] - 1e-9)


def test_schedule_search_finds_a_violation_when_fast():
    """Teeth: at 0.15 m/s an attack gets within dsf, and the replay confirms it."""
    spec = parse_spec(SPEC)
    res = adversary.attack_entries(spec, 1.0, 0.15, n_angles=8, **SMALL)
    assert res.violated(spec.safety_distance)
    rep = adversary.replay(spec, res.best)
    assert rep["min_distance"] < spec.safety_distance
    assert rep["min_distance"] <= res.best.min_distance + 1e-9


def test_certified_states_survive_the_time_varying_falsifier():
    """(a) Points of certified cells, attacked from where they are: never below the value."""
    spec = parse_spec(SPEC)
    res = reach.solve(spec, gain=1.0, n_d=60, n_eta=108)
    attack_certified_cells(spec, res, res.safe, seed=2)


def test_threads_sized_to_the_machine():
    import numba

    n = configure_threads()
    assert n == min(available_cpus(), numba.config.NUMBA_NUM_THREADS)
    assert numba.get_num_threads() == n
    assert configure_threads(limit=1) == 1 and numba.get_num_threads() == 1
    configure_threads()


def test_stage_progress_bars():
    import io

    from rich.console import Console
    from rich.progress import Progress

    from losavoid.certify.progress import StageProgress, stage_progress

    with stage_progress(True) as sp:  # pytest's stderr is not a terminal: no bars
        assert sp is None
    buf = io.StringIO()
    prog = Progress(console=Console(file=buf, force_terminal=True, width=100))
    with prog:
        cb = StageProgress(prog).callback("reach")
        cb("Vo = 0.0100 m/s safe", 1, 4)
        cb("Vo = 0.0200 m/s not safe", 4, 4)
        (task,) = prog.tasks
        assert task.completed == 4 and task.total == 4 and task.finished
        assert task.description == "reach: Vo = 0.0200 m/s not safe"
    assert "reach" in buf.getvalue()
