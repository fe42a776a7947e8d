"""``losavoid swarm``: files written as a user runs it, one-line errors with exit code 2."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from losavoid.cli.app import app
from losavoid.swarm.compare import parse_methods
from losavoid.swarm.layout import layout
from losavoid.swarm.spec import WorldError, load_world, world_from_dict

runner = CliRunner()

SMALL = """\
name: small
duration: 12
robots:
  pattern: {kind: circle_swap, n: 4, radius: 2.0}
"""


def test_run_writes_its_files_and_prints_the_outcome(tmp_path):
    world = tmp_path / "small.yaml"
    world.write_text(SMALL)
    out = tmp_path / "run"
    res = runner.invoke(app, ["swarm", "run", str(world), "--out", str(out), "--method", "los@ttc"])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in out.iterdir()) == ["robots.parquet", "summary.json", "world.png"]
    s = json.loads((out / "summary.json").read_text())
    robots = pd.read_parquet(out / "robots.parquet")
    assert s["robots"] == len(robots) == 4 and s["selection"] == "ttc"
    assert s["arrived"] == int(robots["arrived"].sum())
    assert f"(los@ttc, seed 0): {s['arrived']}/4 arrived" in res.output


def test_compare_table_has_a_row_per_world_and_method(tmp_path):
    world = tmp_path / "small.yaml"
    world.write_text(SMALL)
    out = tmp_path / "cmp"
    res = runner.invoke(app, ["swarm", "compare", str(world), "--methods", "los,los@ttc,orca",
                              "--seeds", "3", "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    trials = pd.read_parquet(out / "trials.parquet")
    assert len(trials) == 9 and set(trials["method"]) == {"los", "los@ttc", "orca"}
    assert len(pd.read_parquet(out / "results.parquet")) == 9 * 4
    table = (out / "table.md").read_text()
    assert table.count("| small (4) |") == 3
    rows = json.loads((out / "table.json").read_text())
    ttc = next(r for r in rows if r["method"] == "los@ttc")
    assert ttc["n"] == 3 and 0.0 <= ttc["all_arrived_lo"] <= ttc["all_arrived"]


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ("robots:\n  pattern: {kind: circle_swap, n: -3, radius: 2.0}\n", "robots.pattern.n"),
        ("robots:\n  pattern: {kind: hexagon, n: 3}\n", "robots.pattern"),
        ("robots:\n  pattern: {kind: circle_swap, n: 3, radius: 2.0}\n  radius: -1\n",
         "robots.radius"),
        ("robots:\n  pattern: {kind: circle_swap, n: 3, radius: 2.0}\navoidance: {method: vo}\n",
         "does not run in swarm worlds"),
        ("robots:\n  pattern: {kind: circle_swap, n: 3, radius: 2.0}\nselection: biggest\n",
         "selection"),
        ("robots:\n  pattern: {kind: circle_swap, n: 3, radius: 2.0}\nwalls: [[1, 1, 1, 1]]\n",
         "walls.0"),
        ("robots:\n  pattern: {kind: random, n: 100000}\ndt: 0.00001\n", "robot-steps"),
        ("robots:\n  pattern: {kind: circle_swap, n: 3, radius: 2.0}\nobstacles:\n"
         "  - {start: {x: 0, y: 0}, kind: pursuit, speed: 1}\n", "obstacles.0.kind"),
        ("robots:\n  pattern: {kind: circle_swap, n: 3, radius: 2.0}\n"
         "sensor: {field_of_view: 1.0}\n", "sensor.field_of_view 1.0 rad"),
    ],
)  # fmt: skip
def test_bad_world_is_one_line_naming_the_field(tmp_path, change, needle):
    world = tmp_path / "bad.yaml"
    world.write_text("name: bad\nduration: 5\n" + change)
    res = runner.invoke(app, ["swarm", "run", str(world), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], res.output
    assert not (tmp_path / "o").exists()


def test_bad_options_and_targets_fail_before_work(tmp_path):
    res = runner.invoke(app, ["swarm", "compare", "circle-10", "--methods", "los@widest",
                              "--out", str(tmp_path / "o")])  # fmt: skip
    assert res.exit_code == 2 and "selection rule 'widest'" in res.output
    res = runner.invoke(app, ["swarm", "run", "circle-10", "--method", "orca@ttc",
                              "--out", str(tmp_path / "o")])  # fmt: skip
    assert res.exit_code == 2 and "only a line-of-sight method" in res.output
    target = tmp_path / "file"
    target.write_text("keep")
    res = runner.invoke(app, ["swarm", "run", "circle-10", "--out", str(target)])
    assert res.exit_code == 2 and "is a file" in res.output
    assert target.read_text() == "keep"
    res = runner.invoke(app, ["swarm", "compare", "circle-10,nowhere", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "nowhere: no such file or built-in world" in res.output


def test_builtin_worlds_load():
    for name in ("circle-10", "circle-50", "circle-200", "crossing", "corridor", "flat"):
        w = load_world(name)
        assert layout(w, 0).n == {"circle-10": 10, "circle-50": 50, "circle-200": 200,
                                  "crossing": 40, "corridor": 20, "flat": 6}[name]  # fmt: skip
    flat = load_world("flat")
    assert len(flat.walls) == 12 and sum(o.kind == "waypoints" for o in flat.obstacles) == 2


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.sampled_from(["los", "los-near", "los-side", "los-size", "none", "orca", "cbf"]),
             min_size=1, max_size=6),
    st.lists(st.sampled_from(["", "@nearest", "@largest", "@ttc"]), min_size=6, max_size=6),
)  # fmt: skip
def test_method_lists_parse_or_fail_naming_the_entry(names, rules):
    items = [n + (r if n.startswith("los") else "") for n, r in zip(names, rules, strict=False)]
    pairs = [(i.partition("@")[0], i.partition("@")[2] or None) for i in items]
    expected = list(dict.fromkeys(pairs))
    assert parse_methods(" , ".join(items)) == expected
    with pytest.raises(WorldError, match="orca@ttc"):
        parse_methods(",".join([*items, "orca@ttc"]))


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 60), st.floats(1.0, 20.0), st.integers(0, 2**32))
def test_circle_swap_goals_are_antipodal(n, radius, seed):
    w = world_from_dict({"name": "c", "duration": 1.0, "robots": {
        "pattern": {"kind": "circle_swap", "n": n, "radius": radius}, "jitter": 0.0}})  # fmt: skip
    lay = layout(w, seed)
    np.testing.assert_allclose(lay.goal, -lay.start[:, :2], atol=1e-9)
    np.testing.assert_allclose(np.hypot(*lay.start[:, :2].T), radius)


def test_losavoid_compare_runs_a_world_suite(tmp_path):
    """``losavoid compare --suite worlds:...``: the swarm comparison's files (one row per robot,
    world, method and seed; one world summary per trial), 20 seeds; refused on Dask."""
    world = tmp_path / "tiny.yaml"
    world.write_text(SMALL.replace("duration: 12", "duration: 4").replace("n: 4", "n: 2"))
    out = tmp_path / "cmp"
    res = runner.invoke(app, ["compare", "--suite", f"worlds:{world}", "--methods", "los,none",
                              "--out", str(out), "--no-progress"])  # fmt: skip
    assert res.exit_code == 0, res.output
    robots = pd.read_parquet(out / "results.parquet")
    trials = pd.read_parquet(out / "trials.parquet")
    assert len(trials) == 2 * 20 and set(trials["method"]) == {"los", "none"}
    assert len(robots) == 2 * 20 * 2 and {"world", "method", "seed", "robot"} <= set(robots)
    assert (out / "table.md").read_text().count("| small (2) |") == 2
    res = runner.invoke(app, ["compare", "--suite", f"worlds:{world}", "--workers", "2",
                              "--out", str(tmp_path / "x")])  # fmt: skip
    assert res.exit_code == 2 and "world suites run in this process" in res.output
