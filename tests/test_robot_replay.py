"""A log's summary is the simulator's: the same metrics code over the same trajectory."""

from __future__ import annotations

import math

import pytest

from losavoid.robot.log import RunLog
from losavoid.robot.replay import log_summary, path_deviation, replay_controller
from losavoid.runs import run_scenario
from losavoid.scenario import load_scenario


def _log_from_sim(name: str) -> tuple[RunLog, dict, object]:
    sc = load_scenario(name)
    run = run_scenario(sc)
    log = RunLog()
    for r in run.trajectory.to_dict("records"):
        log.measurements.append(
            {
                "ts": r["t"],
                "x": r["x"],
                "y": r["y"],
                "heading": r["heading"],
                "range": r["d"],
                "lambda": r["lambda"],
                "bearing": math.remainder(r["lambda"] - r["heading"], 2 * math.pi),
                "eta": r["eta"],
                "active": r["active"],
                "ox": r["obstacle0_x"],
                "oy": r["obstacle0_y"],
            }
        )
        log.commands.append({"ts": r["t"], "speed": r["speed"], "turn_rate": r["turn_rate"]})
    return log, run.summary, sc


@pytest.mark.parametrize("name", ["thesis-1", "thesis-3-wiggly"])
def test_log_summary_equals_the_simulators(name):
    log, sim, sc = _log_from_sim(name)
    got = log_summary(log, sc)
    for key in (
        "min_distance",
        "time_of_min_distance",
        "safety_violation",
        "contact",
        "detection_time",
    ):
        assert got[key] == pytest.approx(sim[key]), key
    assert got["avoidance_time"] == pytest.approx(sim["avoidance_time"], abs=2 * sc.dt)
    assert got["max_path_deviation"] == pytest.approx(sim["max_path_deviation"], rel=1e-6)


def test_replayed_controller_matches_the_simulators_commands():
    """The simulator's own states and measurements through the runtime's supervisor."""
    log, _, sc = _log_from_sim("thesis-2")
    check = replay_controller(log, sc)
    assert check["commands"] == len(log.commands)
    assert check["max_turn_error"] < 1e-9 and check["max_speed_error"] < 1e-9


def test_path_deviation_by_kind():
    import numpy as np

    line = load_scenario("thesis-2")  # y = x
    assert path_deviation(line, np.array([1.0]), np.array([0.0]))[0] == pytest.approx(2**-0.5)
    circle = load_scenario("thesis-1")  # radius 3 about the origin
    assert path_deviation(circle, np.array([0.0]), np.array([4.0]))[0] == pytest.approx(1.0)
