"""``losavoid compare``: per-cell tables, pairs on the same trials, output rules, suite files."""

import math
import shutil

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from losavoid.cli.app import app
from losavoid.experiments import compare as compare_mod
from losavoid.experiments.compare import mcnemar_pairs, wilson_interval
from losavoid.experiments.suite import (
    DETECTION_RADIUS,
    START_GAP,
    SuiteSpec,
    cell_spec,
    suite_cells,
    write_suite,
)
from losavoid.experiments.sweep import run_sweep
from losavoid.io.outputs import output_lock

runner = CliRunner()
TINY = """name: tiny
trials: 3
noise_deg: 2.0
families: [static, crossing, pursuer]
angles: [90]
ratios: [1.0]
overtaken_ratios: [1.5]
"""
METHODS = "los,los-ttc,orca-cam"


def _compare(suite_file, out, methods=METHODS):
    return runner.invoke(
        app, ["compare", "--suite", str(suite_file), "--methods", methods, "--out", str(out),
              "--no-progress"],
    )  # fmt: skip


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("compare")
    suite = root / "tiny.yaml"
    suite.write_text(TINY)
    done = _compare(suite, root / "out")
    assert done.exit_code == 0, done.output
    return suite, root / "out"


def test_compare_writes_per_cell_rows_tables_and_pictures(tiny):
    _suite, out = tiny
    res = pd.read_parquet(out / "results.parquet")
    cells = suite_cells(SuiteSpec.model_validate(__import__("yaml").safe_load(TINY)))
    assert sorted(res["method"].unique()) == sorted([*METHODS.split(","), "none"])
    assert (res.groupby("method").size() == 3 * len(cells)).all()
    table = (out / "table.md").read_text()
    for needle in ("R = 2.0 m", "dsf = 0.3 m", "bearing noise 2.0 deg", "dt = 0.05 s",
                   "seed 20261215", "losavoid ", "field of view all round",
                   "crossing-left-90 @ 1", "McNemar",
                   "Escape test", "camera-fed baseline", "time lost p90 (s)"):  # fmt: skip
        assert needle in table, needle
    assert "step cost" not in table
    # the mission per cell too, each rate with its interval, as the trials give it
    per_cell = table[table.index("Not back on the path by the end") :]
    row = next(line for line in per_cell.splitlines() if line.startswith("| static @ 0 |"))
    k = int(res[(res.method == "los") & (res.encounter == "static")]["not_back_on_path"].sum())
    assert row.split(" | ")[2].startswith(f"{k / 3:.3f} [")
    for pic in ("compare-cells.png", "compare-contact.png"):
        assert (out / pic).stat().st_size > 1000
    none = res[res.method == "none"]
    assert (none["time_lost"] == 0).all()
    assert res["safety_violation"].equals(res["min_distance"] < 0.3)
    assert res["contact"].equals(res["min_distance"] <= 0.0)
    # the same trials for every method: the same closest approaches
    ca = res.pivot_table(index=["encounter", "trial"], columns="method",
                         values="obstacles.0.closest_approach")  # fmt: skip
    assert np.allclose(ca.dropna().to_numpy(), ca.dropna().to_numpy()[:, :1])


def test_every_encounter_starts_outside_the_sensing_range(tmp_path):
    from losavoid.experiments.baselines.harness import simulate_scenarios
    from losavoid.experiments.overrides import build_scenario
    from losavoid.experiments.suite import base_scenario

    families = ("static", "crossing", "overtaking", "overtaken")
    suite = SuiteSpec(
        name="s", trials=1, noise_deg=0.0, families=families, angles=(30, 150),
        ratios=(0.25, 0.75, 1.0),
    )  # fmt: skip
    for i, cell in enumerate(suite_cells(suite)):
        spec = cell_spec(suite, cell, i)
        for ca in (-1.0, 1.0):
            sc = build_scenario(
                base_scenario("none", suite, cell), {**spec["fixed"],
                                                     "obstacles.0.closest_approach": ca},
            )  # fmt: skip
            res = simulate_scenarios([sc], record=True)
            assert res.traj[0, 0, 6] >= DETECTION_RADIUS + START_GAP - 1e-6, cell.name
            t_min = res.metrics["time_of_min_distance"][0]
            assert t_min == pytest.approx(cell.meeting_time(0.2), abs=0.06), cell.name
            assert sc.duration - t_min >= 19.9


def test_compare_resumes_without_recomputing(tiny, monkeypatch):
    suite, out = tiny

    def boom(*args, **kwargs):
        raise AssertionError("recomputed a finished part")

    monkeypatch.setattr(compare_mod, "compute_compare_chunk", boom)
    before = pd.read_parquet(out / "results.parquet")
    compare_mod.run_compare(str(suite), METHODS.split(","), out)
    pd.testing.assert_frame_equal(before, pd.read_parquet(out / "results.parquet"))


def test_a_foreign_copied_or_garbage_part_is_recomputed_with_one_line(tiny, tmp_path):
    suite, out = tiny
    work = tmp_path / "out"
    shutil.copytree(out, work)
    parts = work / "parts"
    shutil.copyfile(
        parts / "static@0.00--los.parquet", parts / "crossing-left-90@1.00--los.parquet"
    )
    (parts / "head-on@1.00--los-ttc.parquet").write_bytes(b"not parquet at all")
    lines = []
    compare_mod.run_compare(str(suite), METHODS.split(","), work, note=lines.append)
    assert sorted(lines) == [
        "crossing-left-90@1.00--los.parquet was made by another suite, method or settings: "
        "recomputed",
        "head-on@1.00--los-ttc.parquet is not a readable result file: recomputed",
    ]
    a = pd.read_parquet(out / "results.parquet")
    b = pd.read_parquet(work / "results.parquet")
    pd.testing.assert_frame_equal(a, b)


def test_another_suite_into_the_same_folder_gives_that_suites_table(tiny, tmp_path):
    _suite, out = tiny
    work = tmp_path / "out"
    shutil.copytree(out, work)
    other = tmp_path / "other.yaml"
    other.write_text(TINY.replace("name: tiny", "name: other").replace("trials: 3", "trials: 2"))
    done = _compare(other, work, "los")
    assert done.exit_code == 0, done.output
    res = pd.read_parquet(work / "results.parquet")
    assert set(res["method"]) == {"los", "none"} and (res.groupby("method").size() == 2 * 5).all()
    assert "Suite `other`" in (work / "table.md").read_text()


def test_a_locked_folder_is_refused_in_one_line(tmp_path):
    suite = tmp_path / "tiny.yaml"
    suite.write_text(TINY)
    with output_lock(tmp_path / "out"):
        done = _compare(suite, tmp_path / "out")
    assert done.exit_code == 2
    assert "another losavoid process" in done.output and "Traceback" not in done.output


@pytest.mark.parametrize(
    "change, needle",
    [
        ("trials: 0", "trials = 0"),
        ("noise_deg: -1", "noise_deg = -1"),
        ("angles: [200]", "angles.0 = 200"),
        ("field_of_view_deg: 200", "field_of_view_deg = 200"),
        ("colour: red", "colour"),
        ("method_settings: {los: {gain: -1}}", "method_settings.los: gain = -1"),
        ("method_settings: {lso: {}}", "did you mean 'los'"),
    ],
)
def test_a_bad_suite_file_names_the_field_and_value(tmp_path, change, needle):
    suite = tmp_path / "bad.yaml"
    key = change.split(":")[0]
    text = "\n".join(line for line in TINY.splitlines() if not line.startswith(key + ":"))
    suite.write_text(text + "\n" + change + "\n")
    done = _compare(suite, tmp_path / "out", "los")
    assert done.exit_code == 2, done.output
    assert needle in done.output.replace("\n", " ") and "Traceback" not in done.output
    assert not (tmp_path / "out").exists()


def test_a_suites_field_of_view_reaches_every_methods_scenario_and_the_caption():
    from losavoid.experiments.compare import caption
    from losavoid.experiments.suite import base_scenario
    from losavoid.scenario import scenario_from_dict

    narrow = SuiteSpec(name="v", trials=1, noise_deg=2.0, field_of_view_deg=60.0)
    wide = SuiteSpec(name="v", trials=1, noise_deg=2.0)
    cell = suite_cells(narrow)[1]
    for method in ("los", "los-ttc", "orca", "cbf-cam", "none"):
        sc = scenario_from_dict(base_scenario(method, narrow, cell))
        assert sc.sensor.field_of_view == pytest.approx(math.radians(60.0)), method
        # all round writes no key: the sweep files stay as they were
        assert "field_of_view" not in base_scenario(method, wide, cell)["sensor"]
    assert "field of view +-60 deg about the heading for every method" in caption(narrow)
    assert "field of view all round for every method" in caption(wide)


def test_the_caption_names_the_sources_and_any_methods_settings():
    from losavoid.experiments.compare import caption
    from losavoid.sim.jitcache import package_source_stamp

    settings = {"los-ttc": {"horizon": 4.0, "velocity_margin": 0.5}}
    tuned = SuiteSpec(name="v", trials=1, noise_deg=2.0, method_settings=settings)
    assert f"(sources {package_source_stamp()[:12]})" in caption(tuned)
    assert "`los-ttc` set to horizon = 4.0, velocity_margin = 0.5." in caption(tuned)
    assert " set to " not in caption(SuiteSpec(name="v", trials=1, noise_deg=2.0))


def test_a_bad_suite_name_or_method_is_refused(tmp_path):
    done = runner.invoke(app, ["compare", "--suite", "huge", "--out", str(tmp_path / "o")])
    assert done.exit_code == 2 and "neither a named suite (smoke, standard, full)" in done.output
    done = runner.invoke(app, ["compare", "--suite", "smoke", "--methods", "los,orcaa",
                               "--out", str(tmp_path / "o")])  # fmt: skip
    assert done.exit_code == 2 and "did you mean 'orca'" in done.output


def test_mcnemar_pairs_count_discordant_trials_and_holm_adjusts_across_cells():
    rows = []
    for enc, f_fail, o_fail in (("a", range(10), []), ("b", range(3), range(3, 4))):
        for t in range(20):
            rows.append({"method": "x", "encounter": enc, "speed_ratio": 1.0, "trial": t,
                         "safety_violation": t in f_fail})  # fmt: skip
            rows.append({"method": "y", "encounter": enc, "speed_ratio": 1.0, "trial": t,
                         "safety_violation": t in o_fail})  # fmt: skip
    pairs = mcnemar_pairs(pd.DataFrame(rows), "x").set_index("encounter")
    assert (pairs.loc["a", "b"], pairs.loc["a", "c"]) == (10, 0)
    assert (pairs.loc["b", "b"], pairs.loc["b", "c"]) == (3, 1)
    p_a = 2 * 0.5**10  # exact two-sided binomial test of 10 vs 0
    p_b = 0.625  # 3 vs 1: 2 P(X <= 1), X ~ Binomial(4, 1/2)
    assert pairs.loc["a", "p"] == pytest.approx(p_a)
    assert pairs.loc["b", "p"] == pytest.approx(p_b)
    assert pairs.loc["a", "p_holm"] == pytest.approx(2 * p_a)  # the smaller p, times 2 cells
    assert pairs.loc["b", "p_holm"] == pytest.approx(max(p_b, 2 * p_a))


def test_wilson_interval():
    lo, hi = wilson_interval(0, 8)
    assert lo == 0.0 and hi == pytest.approx(0.3244, abs=1e-4)
    lo, hi = wilson_interval(5, 10)
    assert (lo, hi) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


@pytest.mark.parametrize("method", ["los", "los-ttc"])
def test_a_suite_cell_runs_as_a_plain_sweep_file(tmp_path, method, tiny):
    _suite, out = tiny
    spec = SuiteSpec.model_validate(__import__("yaml").safe_load(TINY))
    files = {(c.name, m): p for (c, m), p in write_suite(spec, [method], tmp_path).items()}
    res = run_sweep(files[("crossing-left-90@1.00", method)], tmp_path / "c.parquet")
    rows = pd.read_parquet(res.path)
    ref = pd.read_parquet(out / "results.parquet")
    ref = ref[(ref.method == method) & (ref.encounter == "crossing-left-90")].sort_values("trial")
    assert rows["min_distance"].tolist() == pytest.approx(ref["min_distance"].tolist())


def test_compare_on_a_dask_scheduler_gives_the_same_trials(tiny, tmp_path):
    """``--scheduler ADDRESS``: the chunks run on that cluster; every trial as in this process."""
    import logging

    from distributed import LocalCluster

    suite, out = tiny
    quiet = {"dashboard_address": None, "silence_logs": logging.CRITICAL}
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, **quiet) as cluster:
        res = runner.invoke(
            app, ["compare", "--suite", str(suite), "--methods", METHODS, "--out",
                  str(tmp_path / "dask"), "--scheduler", cluster.scheduler_address,
                  "--no-progress"],
        )  # fmt: skip
        ran = list(cluster.scheduler.task_prefixes)
    assert res.exit_code == 0, res.output
    assert "compute_compare_chunk" in ran  # the chunks ran there, not in this process
    keys = ["method", "encounter", "speed_ratio", "trial"]
    here = pd.read_parquet(out / "results.parquet").sort_values(keys, ignore_index=True)
    there = pd.read_parquet(tmp_path / "dask" / "results.parquet").sort_values(
        keys, ignore_index=True
    )
    pd.testing.assert_frame_equal(here, there)


def test_an_unreachable_scheduler_is_one_line(tmp_path):
    import dask

    suite = tmp_path / "tiny.yaml"
    suite.write_text(TINY)
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        res = runner.invoke(
            app, ["compare", "--suite", str(suite), "--methods", "los", "--out",
                  str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9", "--no-progress"],
        )  # fmt: skip
    assert res.exit_code == 2, res.output
    assert "--scheduler tcp://127.0.0.1:9" in res.output and "Traceback" not in res.output
    assert len(res.output.strip().splitlines()) == 1
