"""Sweep summaries (Wilson and t intervals) and the sweep-plot command."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from losavoid.cli.app import app
from losavoid.experiments.sweep_stats import mean_interval, summarize, wilson_interval


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(np.array([0, 5, 10]), np.array([10, 10, 10]))
    # Wilson 95 %: 0/10 -> [0, 0.2775]; 5/10 -> [0.2366, 0.7634]; 10/10 -> [0.7225, 1]
    np.testing.assert_allclose(lo, [0.0, 0.23659, 0.72246], atol=1e-4)
    np.testing.assert_allclose(hi, [0.27754, 0.76341, 1.0], atol=1e-4)
    lo, hi = wilson_interval(0, 0)
    assert np.isnan(lo) and np.isnan(hi)


def test_mean_interval_matches_scipy():
    from scipy import stats

    x = np.array([1.0, 2.0, 4.0, 7.0])
    lo, hi = mean_interval(x.mean(), x.std(ddof=1), len(x))
    want = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    assert (lo, hi) == pytest.approx(want)


@pytest.fixture
def results(tmp_path):
    rng = np.random.default_rng(0)
    n = 400
    df = pd.DataFrame(
        {
            "trial": np.arange(n),
            "ratio": np.repeat([0.5, 1.0], n // 2),
            "gain": np.tile(np.repeat([1.0, 2.0], n // 4), 2),
            "noise": rng.uniform(0, 0.1, n),
            "safety_violation": rng.uniform(size=n) < np.repeat([0.1, 0.6], n // 2),
            "min_distance": rng.normal(1.0, 0.2, n),
            "time_to_rejoin": np.where(rng.uniform(size=n) < 0.5, np.nan, 3.0),
        }
    )
    path = tmp_path / "r.parquet"
    df.to_parquet(path)
    return path, df


def test_summary_rates_means_and_missing(results):
    _, df = results
    s = summarize(df, "ratio", "safety_violation", y="gain")
    assert len(s) == 4 and set(s["kind"]) == {"rate"} and s["n"].sum() == len(df)
    assert ((s["lo"] <= s["value"]) & (s["value"] <= s["hi"])).all()
    t = summarize(df, "ratio", "time_to_rejoin")
    assert (t["n"] + t["n_missing"]).tolist() == [200, 200] and t["value"].tolist() == [3.0, 3.0]
    b = summarize(df, "noise", "min_distance", bins=4)
    assert len(b) == 4 and b["n"].sum() == len(df)


@pytest.mark.parametrize("extra", [[], ["--y", "gain"], ["--y", "gain", "--kind", "lines"]])
def test_sweep_plot_command_writes_a_picture(results, tmp_path, extra):
    path, _ = results
    out = tmp_path / "p.png"
    args = ["sweep-plot", str(path), "--x", "ratio", "--metric", "safety_violation"]
    args += ["--out", str(out)]
    res = CliRunner().invoke(app, [*args, *extra, "--csv", str(tmp_path / "s.csv")])
    assert res.exit_code == 0, res.output
    assert out.stat().st_size > 5000 and (tmp_path / "s.csv").is_file()


def test_sweep_plot_names_an_unknown_column(results):
    path, _ = results
    args = ["sweep-plot", str(path), "--x", "rate", "--metric", "safety_violation"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 2 and "--x: no column 'rate'" in res.output


def test_a_1d_plot_names_the_pooled_axes_and_draws_dsf_on_min_distance():
    import pandas as pd

    from losavoid.experiments.sweep_stats import summarize
    from losavoid.viz.sweep_plots import plot_sweep_summary

    df = pd.DataFrame(
        {"avoidance.gain": [1.0, 1.0, 2.0, 2.0], "robot.speed": [0.3, 0.5] * 2,
         "min_distance": [0.5, 0.6, 0.2, 0.3]}
    )  # fmt: skip
    fig = plot_sweep_summary(
        summarize(df, "avoidance.gain", "min_distance"), pooled=["robot.speed"],
        safety_distance=0.3,
    )  # fmt: skip
    assert "pooled over robot speed (m/s)" in fig._suptitle.get_text()
    ax = fig.axes[0]
    assert any(list(line.get_ydata()) == [0.3, 0.3] for line in ax.get_lines())
