"""A compiled method from outside the package: one file plus one registration, used everywhere.

``tests/user_methods/slow_down.py`` registers ``slow-down`` (with a speed command); it runs
through ``losavoid run``, a sweep on two local processes, ``losavoid compare`` and a
``Supervisor`` replay of the engine's own trajectory.
"""

from __future__ import annotations

import importlib
import json
import os
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from helpers import scenario_with
from losavoid.cli.app import app
from losavoid.geometry import wrap_angle
from losavoid.laws.supervisor import Measurement, Pose, SupervisorState
from losavoid.methods import get_method, unregister_method
from losavoid.scenario import Scenario
from losavoid.scenario_records import supervisor_for
from losavoid.sim.engine import simulate

runner = CliRunner()
MODULE = "user_methods.slow_down"
TESTS = Path(__file__).resolve().parent


@pytest.fixture
def slow_down(monkeypatch):
    """``slow-down`` registered for one test (and for the sweep's worker processes)."""
    import losavoid.methods as methods

    methods.method_names()  # built-ins first
    if "slow-down" not in methods._REGISTRY:
        mod = importlib.import_module(MODULE)
        if "slow-down" not in methods._REGISTRY:  # imported before, unregistered since
            importlib.reload(mod)
    monkeypatch.setenv("LOSAVOID_METHODS", MODULE)
    path = os.environ.get("PYTHONPATH", "")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(p for p in (str(TESTS), path) if p))
    yield get_method("slow-down")
    unregister_method("slow-down")


def _scenario() -> Scenario:
    return scenario_with(
        "thesis-2",
        duration=20.0,
        avoidance={"method": "slow-down", "detection_radius": 2.0, "slow_factor": 0.4},
    )


def test_the_schema_takes_a_method_registered_after_import(slow_down):
    sc = _scenario()
    assert type(sc.avoidance) is slow_down.params and sc.avoidance.slow_factor == 0.4
    with pytest.raises(ValueError, match="slow_factor"):
        scenario_with("thesis-2", avoidance={"method": "slow-down", "slow_factor": 2.0})


def test_its_kernel_slows_and_the_supervisor_replays_it(slow_down):
    sc = _scenario()
    traj = simulate(sc, seeds=1).trajectory(0)
    on = traj["active"].to_numpy()
    assert on.any() and not on.all()
    cruise = sc.robot.speed
    assert np.all(traj["speed"][on] < cruise) and traj["speed"][~on].max() > 0.9 * cruise
    sup = supervisor_for(sc)
    state = SupervisorState()
    for row in traj.rename(columns={"lambda": "los"}).itertuples():
        bearing = wrap_angle(row.los - row.heading)
        cmd, state = sup.step(
            Pose(row.x, row.y, row.heading), Measurement(bearing, row.d), row.t, state
        )
        assert abs(cmd.turn_rate - row.turn_rate) < 1e-9
        assert abs(cmd.speed - row.speed) < 1e-9
        assert state.active == row.active
    assert state.method.steps_on == int(on.sum())


def test_its_generated_kernel_is_cached_on_disk(slow_down, tmp_path):
    from losavoid.sim import kernels

    kern = kernels.kernel_for(slow_down.unit)
    assert kern is kernels.kernel_for(slow_down.unit)
    path = Path(kern.py_func.__code__.co_filename)
    assert path.parent == kernels._writable(kernels.kernel_dir())
    assert "slow_command" in path.read_text() and kern._cache._impl.locator is not None
    simulate(_scenario())
    assert kern.stats.cache_hits or kern.stats.cache_misses  # compiled or loaded from disk
    assert list(kern._cache._cache_path and Path(kern._cache._cache_path).glob("*.nbi"))


def test_it_runs_through_run_sweep_and_compare(slow_down, tmp_path):
    sc = _scenario()
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(sc.model_dump(mode="json")))
    done = runner.invoke(app, ["run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "run")])
    assert done.exit_code == 0, done.output
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["avoidance_time"] > 0
    spec = {
        "name": "slow",
        "base": str(tmp_path / "s.yaml"),
        "fixed": {"duration": 12.0},
        "trials": 3,
        "seed": 5,
        "chunk_size": 3,
        "axes": {"avoidance.slow_factor": {"values": [0.3, 0.9]}},
    }
    (tmp_path / "sweep.yaml").write_text(yaml.safe_dump(spec))
    out = tmp_path / "sweep.parquet"
    done = runner.invoke(
        app, ["sweep", str(tmp_path / "sweep.yaml"), "--out", str(out), "--processes", "2"]
    )
    assert done.exit_code == 0, done.output
    import pandas as pd

    rows = pd.read_parquet(out)
    assert len(rows) == 6 and set(rows["avoidance.slow_factor"]) == {0.3, 0.9}
    slow, fast = (rows[rows["avoidance.slow_factor"] == v] for v in (0.3, 0.9))
    alone = [simulate(scenario_with(sc.model_dump(), duration=12.0,
                                    avoidance__slow_factor=v)).summary()
             for v in (0.3, 0.9)]  # fmt: skip
    for part, want in zip((slow, fast), alone, strict=True):  # each row its own factor
        assert part["min_distance"].tolist() == [want["min_distance"]] * 3
    assert alone[0]["min_distance"] != alone[1]["min_distance"]
    done = runner.invoke(
        app,
        ["compare", "--suite", "smoke", "--methods", "los,slow-down", "--out",
         str(tmp_path / "cmp"), "--no-progress"],
    )  # fmt: skip
    assert done.exit_code == 0, done.output
    assert "slow-down" in (tmp_path / "cmp" / "table.md").read_text()
