"""``losavoid compare``: every method in the table, resumable; suites run as plain sweep files."""

import math

import pandas as pd
import pytest
from typer.testing import CliRunner

from losavoid.cli import app
from losavoid.experiments import compare as compare_mod
from losavoid.experiments.compare import wilson_interval
from losavoid.experiments.suite import family_specs, write_suite
from losavoid.experiments.sweep import run_sweep
from losavoid.methods import method_names

runner = CliRunner()


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    done = runner.invoke(
        app, ["compare", "--suite", "smoke", "--methods", ",".join(method_names()),
              "--out", str(out), "--no-progress"],
    )  # fmt: skip
    assert done.exit_code == 0, done.output
    return out


def test_compare_smoke_has_every_method_in_the_table(smoke):
    res = pd.read_parquet(smoke / "results.parquet")
    n_encounters = sum(
        s["trials"] * math.prod(len(a.get("values", [0])) for a in s["axes"].values())
        for s in family_specs("smoke").values()
    )
    assert sorted(res["method"].unique()) == sorted(method_names())
    assert (res.groupby("method").size() == n_encounters).all()
    table = (smoke / "table.md").read_text()
    for m in method_names():
        assert f"| {m} |" in table
    assert (smoke / "collision-vs-speed-ratio.png").stat().st_size > 1000
    assert (smoke / "collision-by-encounter.png").stat().st_size > 1000
    none = res[res.method == "none"]
    assert (none["time_lost"] == 0).all() and (none["extra_path"].abs() < 1e-9).all()
    assert res["safety_violation"].equals(res["min_distance"] < 0.3)
    assert set(res["senses"]) == {"nothing", "LOS angle", "LOS angle + size", "position + velocity"}


def test_compare_resumes_without_recomputing(smoke, monkeypatch):
    def boom(*args, **kwargs):
        raise AssertionError("recomputed a finished part")

    monkeypatch.setattr(compare_mod, "compute_compare_chunk", boom)
    before = pd.read_parquet(smoke / "results.parquet")
    compare_mod.run_compare("smoke", method_names(), smoke)
    pd.testing.assert_frame_equal(before, pd.read_parquet(smoke / "results.parquet"))


def test_compare_refuses_an_unknown_method_with_a_suggestion(tmp_path):
    done = runner.invoke(app, ["compare", "--suite", "smoke", "--methods", "los,orcaa",
                               "--out", str(tmp_path)])  # fmt: skip
    assert done.exit_code == 2
    assert "did you mean 'orca'" in done.output
    done = runner.invoke(app, ["compare", "--suite", "huge", "--out", str(tmp_path)])
    assert done.exit_code == 2 and "known: smoke, standard, full" in done.output


@pytest.mark.parametrize("method", ["orca", "los-side"])
def test_a_suite_family_runs_as_a_plain_sweep_file(tmp_path, method, smoke):
    files = write_suite("smoke", [method], tmp_path / "suite")
    res = run_sweep(files[("crossing", method)], tmp_path / "crossing.parquet", processes=1)
    rows = pd.read_parquet(res.path)
    ref = pd.read_parquet(smoke / "results.parquet")
    ref = ref[(ref.method == method) & (ref.family == "crossing")].sort_values("trial")
    assert rows["min_distance"].tolist() == pytest.approx(ref["min_distance"].tolist())


def test_wilson_interval():
    lo, hi = wilson_interval(0, 8)
    assert lo == 0.0 and hi == pytest.approx(0.3244, abs=1e-4)
    lo, hi = wilson_interval(5, 10)
    assert (lo, hi) == pytest.approx((0.2366, 0.7634), abs=1e-4)
