"""CLI errors printed literally, `--version`, figure formats, trajectory units, plot details."""

import json
import math
import sys
from pathlib import Path

import matplotlib
import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from losavoid import __version__
from losavoid.cli.app import app
from losavoid.cli.errors import fail
from losavoid.io.trajectory import TRAJECTORY_COLUMNS, read_units
from losavoid.runs import run_scenario
from losavoid.scenario import load_scenario
from losavoid.viz.animate import animate_run
from losavoid.viz.plots import ROBOT_COLOR, nearest_switches, plot_run, plot_snapshot
from losavoid.viz.sweep_plots import parameter_label

runner = CliRunner()
FIRST_HOUR = Path(__file__).resolve().parents[1] / "examples" / "first-hour-l-path.yaml"


def test_version():
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and res.output.strip() == f"losavoid {__version__}"


def test_error_lines_print_brackets_literally(capsys):
    with pytest.raises(SystemExit) as info:
        fail("pip install 'losavoid[video]' [bold]not bold[/bold]")
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "pip install 'losavoid[video]' [bold]not bold[/bold]" in err


def test_mp4_hint_is_literal_and_comes_before_any_work(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails as if absent
    out = tmp_path / "o"
    res = runner.invoke(app, ["run", "thesis-2", "--out", str(out), "--mp4"])
    assert res.exit_code == 2
    assert "pip install 'losavoid[video]'" in res.output
    assert not out.exists()  # nothing simulated, nothing written


@pytest.mark.parametrize(("fmt", "magic"), [("pdf", b"%PDF"), ("svg", b"<?xml")])
def test_run_writes_the_figure_in_the_format_asked(tmp_path, fmt, magic):
    res = runner.invoke(app, ["run", "thesis-1", "--out", str(tmp_path), "--format", fmt])
    assert res.exit_code == 0, res.output
    assert (tmp_path / f"run.{fmt}").read_bytes()[:5].startswith(magic)
    assert not (tmp_path / "run.png").exists()


def test_dpi_sets_the_png_resolution(tmp_path):
    from PIL import Image

    sizes = {}
    for dpi in (50, 100):
        out = tmp_path / str(dpi)
        res = runner.invoke(app, ["run", "thesis-1", "--out", str(out), "--dpi", str(dpi)])
        assert res.exit_code == 0, res.output
        sizes[dpi] = Image.open(out / "run.png").size
    assert sizes[100][0] == pytest.approx(2 * sizes[50][0], rel=0.02)
    bad = runner.invoke(app, ["run", "thesis-1", "--out", str(tmp_path / "x"), "--dpi", "0"])
    assert bad.exit_code == 2 and "--dpi" in bad.output


def test_trajectory_schema_carries_units_and_obstacles_count_from_zero(tmp_path):
    res = runner.invoke(app, ["run", str(FIRST_HOUR), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    path = tmp_path / "trajectory.parquet"
    schema = pq.read_schema(path)
    names = schema.names
    assert {"obstacle0_x", "obstacle0_y", "obstacle1_x", "obstacle1_y"} <= set(names)
    assert "obstacle_x" not in names and "obstacle2_x" not in names
    units = read_units(path)
    assert units["t"] == "s" and units["eta"] == "rad" and units["obstacle1_y"] == "m"
    assert units["speed"] == "m/s" and units["turn_rate"] == "rad/s"
    for f in schema:
        assert f.metadata[b"unit"].decode() == units[f.name]
    assert set(TRAJECTORY_COLUMNS) <= set(names)  # the camera's own columns are apart


def test_robot_is_drawn_with_its_heading():
    sc = load_scenario("thesis-1")
    traj = run_scenario(sc).trajectory
    fig = matplotlib.figure.Figure()
    ax = fig.subplots()
    t = 10.0
    plot_snapshot(ax, traj, sc, t)
    heading = float(traj[traj["t"] <= t + 1e-9]["heading"].iloc[-1])
    marks = [
        ln for ln in ax.lines if ln.get_color() == ROBOT_COLOR and ln.get_marker() not in ("None",)
    ]
    assert marks, "no robot marker"
    m = marks[0]._marker.get_user_transform().get_matrix()
    assert math.atan2(m[1, 0], m[0, 0]) == pytest.approx(heading, abs=1e-9)


def test_eta_panel_marks_the_switch_of_nearest_obstacle():
    sc = load_scenario(FIRST_HOUR)
    run = run_scenario(sc)
    switches = nearest_switches(run.trajectory)
    assert len(switches) >= 1
    fig = plot_run(run.trajectory, sc, run.summary)
    ax_eta = fig.axes[5]
    marked = sorted(ln.get_xdata()[0] for ln in ax_eta.lines if ln.get_linestyle() == "-.")
    assert np.allclose(marked, switches)
    assert "nearest obstacle changes" in [t.get_text() for t in ax_eta.get_legend().get_texts()]


def test_sweep_axes_are_named_with_units():
    assert parameter_label("avoidance.gain") == "avoidance gain k (1/s)"
    assert parameter_label("obstacles.2.miss_distance") == "obstacle 2 miss distance (left +) (m)"
    assert parameter_label("obstacles.0.speed_ratio") == "obstacle 0 speed / robot speed"
    assert parameter_label("something.new") == "something.new"


def test_animation_moves_artists_instead_of_redrawing(tmp_path, monkeypatch):
    """Every frame used to clear and redraw the axes; now the scene is drawn once."""
    from matplotlib.axes import Axes
    from PIL import Image

    calls = []
    original = Axes.clear

    def counted_clear(self):
        calls.append(self)
        return original(self)

    monkeypatch.setattr(Axes, "clear", counted_clear)
    sc = load_scenario("thesis-2")
    traj = run_scenario(sc).trajectory
    path = animate_run(traj, sc, tmp_path / "a.gif", frames=6, progress=True)
    assert len(calls) <= 1  # once, when the axes are made; not once per frame
    gif = Image.open(path)
    assert gif.n_frames == 6
    first = np.asarray(gif.convert("RGB"))
    gif.seek(5)
    assert (np.asarray(gif.convert("RGB")) != first).any()  # the scene moved
    assert [p.name for p in tmp_path.iterdir()] == ["a.gif"]  # no partial file left


def test_run_summary_records_warnings_as_json(tmp_path):
    res = runner.invoke(app, ["run", "thesis-1", "--out", str(tmp_path)])
    assert res.exit_code == 0
    assert json.loads((tmp_path / "summary.json").read_text())["warnings"] == []


def test_summary_names_safety_violation_and_contact(hold_course):
    from losavoid.scenario import scenario_from_dict

    grazing = dict(hold_course, avoidance={"gain": 1.5, "detection_radius": 0.05})
    grazing["obstacles"] = [{"start": {"x": 4.0, "y": 0.0}, "radius": 0.2}]
    s = run_scenario(scenario_from_dict(grazing)).summary
    assert "collided" not in s
    assert s["contact"] is True and s["safety_violation"] is True and s["min_distance"] <= 0
    near = dict(hold_course, avoidance={"gain": 1.5, "detection_radius": 0.05})
    near["obstacles"] = [{"start": {"x": 4.0, "y": 0.2}}]
    s = run_scenario(scenario_from_dict(near)).summary
    assert s["contact"] is False and s["safety_violation"] is True
    assert 0 < s["min_distance"] < 0.3


def test_times_are_step_counts_times_dt_not_running_sums():
    sc = load_scenario("thesis-2")  # dt = 0.01 s
    run = run_scenario(sc)
    s, traj = run.summary, run.trajectory
    n_active = int(traj["active"].iloc[:-1].sum())  # the last sample starts no step
    assert s["avoidance_time"] == n_active / 100  # the float nearest to the decimal
    assert repr(s["avoidance_time"]) == repr(round(n_active * 0.01, 10))
    for key in ("time_of_min_distance", "detection_time", "time_to_rejoin"):
        if s[key] is not None:
            assert repr(s[key]) == repr(round(s[key], 10)), (key, s[key])
    t = traj["t"].to_numpy()
    assert (t == np.arange(len(t)) / 100).all()


def test_demo_table_has_both_outcomes(tmp_path):
    from losavoid.cli.run import write_demo_index

    sc = load_scenario("thesis-1")
    md = write_demo_index(tmp_path, [("thesis-1", run_scenario(sc))]).read_text()
    assert "| safety violation | contact |" in md
    assert "collided" not in md
