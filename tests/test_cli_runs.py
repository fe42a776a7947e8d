"""`losavoid run / demo / scenarios` as a user calls them, and the saved files."""

import json

import pandas as pd
from PIL import Image
from typer.testing import CliRunner

from losavoid.cli.app import app
from losavoid.runs import run_scenario
from losavoid.scenario import load_scenario
from losavoid.viz.plots import plot_run

runner = CliRunner()


def test_run_writes_the_design_outputs(tmp_path):
    out = tmp_path / "r"
    res = runner.invoke(app, ["run", "thesis-2", "--out", str(out), "--animate"])
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "min_distance",
        "time_of_min_distance",
        "safety_violation",
        "avoidance_time",
        "max_path_deviation",
    ):
        assert key in summary
    assert summary["safety_violation"] is False
    traj = pd.read_parquet(out / "trajectory.parquet")
    for col in (
        "t",
        "x",
        "y",
        "heading",
        "speed",
        "turn_rate",
        "obstacle0_x",
        "obstacle0_y",
        "d",
        "lambda",
        "eta",
        "active",
    ):
        assert col in traj
    assert len(traj) == 4001
    assert Image.open(out / "run.png").size[0] > 800
    gif = Image.open(out / "run.gif")
    assert gif.n_frames == 120


def test_demo_writes_index_and_pictures(tmp_path):
    res = runner.invoke(app, ["demo", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    md = (tmp_path / "summary.md").read_text()
    for n in ("thesis-1", "thesis-2", "thesis-3", "thesis-4"):
        assert f"| {n} |" in md and f"({n}/run.png)" in md
        assert (tmp_path / n / "run.png").stat().st_size > 10_000
    assert "True" not in md.split("## ")[0]  # no collision in the table


def test_scenarios_lists_builtins():
    res = runner.invoke(app, ["scenarios"])
    assert res.exit_code == 0 and "thesis-3" in res.output


def test_run_figure_has_snapshots_and_time_panels():
    sc = load_scenario("thesis-1")
    run = run_scenario(sc)
    fig = plot_run(run.trajectory, sc, run.summary)
    assert len(fig.axes) == 6
    titles = [ax.get_title() for ax in fig.axes[:4]]
    assert all(t.startswith("t = ") for t in titles) and "avoiding" in titles[0]


def test_mp4_needs_the_video_extra(tmp_path):
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        res = runner.invoke(app, ["run", "thesis-2", "--out", str(tmp_path), "--mp4"])
        assert res.exit_code == 2
        assert "imageio-ffmpeg" in res.output
    else:
        res = runner.invoke(app, ["run", "thesis-2", "--out", str(tmp_path), "--mp4"])
        assert res.exit_code == 0 and (tmp_path / "run.mp4").stat().st_size > 1000


def test_warm_cache_leaves_the_run_kernels_on_disk():
    """``losavoid warm-cache`` (make venv runs it): both engine specialisations are in numba's
    disk cache afterwards, so a first ``run`` or ``sweep`` loads rather than compiles."""
    from pathlib import Path

    from losavoid.sim.kernel import kernel

    res = runner.invoke(app, ["warm-cache", "--no-harness", "--jobs", "2"])
    assert res.exit_code == 0, res.output
    assert "with trajectory" in res.output and "metrics only" in res.output
    assert "los-ttc" in res.output  # the camera-only law's own kernel too
    index = Path(kernel._cache._cache_path) / kernel._cache._cache_file._index_name
    assert index.exists()
    assert len(kernel._cache._cache_file._load_index()) >= 2  # both on disk


def test_a_many_trial_batch_uses_the_kernel_a_one_trial_warm_up_built():
    """warm-cache warms on one trial; a sweep's batch of many must find the same compiled
    kernel (a stride-0 view typed 'C' for one trial but 'A' for many once cost every fresh
    install a 40 s compile on its first sweep)."""
    from losavoid.scenario import load_scenario
    from losavoid.sim.engine import simulate
    from losavoid.sim.kernel import kernel

    sc = load_scenario("thesis-2")
    short = sc.model_copy(update={"duration": 2 * sc.dt})
    simulate(short, record=False)
    known = list(kernel.signatures)
    simulate([short] * 3, record=False)
    assert list(kernel.signatures) == known
