"""Run figures: separate panels on request, a view that a fast obstacle does not drag away,
a legend true to the marks, eta in radians (the files' unit), d(t) never clipped."""

import json

import matplotlib.pyplot as plt
import numpy as np
from typer.testing import CliRunner

from losavoid.cli.app import app
from losavoid.runs import run_scenario
from losavoid.scenario import load_scenario, scenario_from_dict
from losavoid.viz.plots import PANEL_NAMES, plot_panels, plot_run, scene_limits


def test_run_panels_writes_each_panel_and_lists_every_file(tmp_path):
    out = tmp_path / "r"
    res = CliRunner().invoke(app, ["run", "thesis-2", "--out", str(out), "--panels"])
    assert res.exit_code == 0, res.output
    for name in PANEL_NAMES:
        assert (out / f"run-{name}.png").stat().st_size > 0
        assert f"run-{name}.png" in res.output
    assert "scenario.json" in res.output  # every file written is in the "wrote" lines
    assert json.loads((out / "summary.json").read_text())["name"] == "thesis-2"


def test_a_fast_far_obstacle_does_not_drag_the_view(hold_course):
    data = dict(hold_course)
    data["obstacles"] = [
        {"start": {"x": 4.0, "y": 0.1}},
        {"start": {"x": 10.0, "y": 10.0}, "velocity": {"x": 3.0, "y": 0.0}},  # to x = 46 m
    ]
    sc = scenario_from_dict(data)
    run = run_scenario(sc)
    x0, x1, y0, y1 = scene_limits(run.trajectory, sc)
    assert x1 < 12.0 and y1 < 5.0, (x0, x1, y0, y1)  # the robot went 6 m; the encounter is near


def test_legend_marks_match_the_plot_and_eta_is_in_radians():
    sc = load_scenario("thesis-2")
    run = run_scenario(sc)
    fig = plot_run(run.trajectory, sc, run.summary)
    snap, ax_d, ax_e = fig.axes[0], fig.axes[4], fig.axes[5]
    entries = {
        t.get_text(): h
        for h, t in zip(
            snap.get_legend().legend_handles, snap.get_legend().get_texts(), strict=True
        )
    }
    assert entries["obstacle"].get_marker() == "*"  # drawn as a star, shown as a star
    assert entries["robot (nose)"].get_marker() == ">"
    assert "safety distance 0.3 m" in entries
    assert ax_e.get_ylabel() == "eta (rad)"
    eta = ax_e.get_lines()[0].get_ydata()
    assert np.nanmax(np.abs(eta)) <= np.pi + 1e-9
    lo, hi = ax_d.get_ylim()
    assert hi >= run.trajectory["d"].max() and lo <= min(run.trajectory["d"].min(), 0.0)
    plt.close(fig)
    for f in plot_panels(run.trajectory, sc, run.summary).values():
        plt.close(f)
