"""The first hour, scripted: the README's commands (all but the demo) and three scenarios a new
user would write, each through run, sweep and certify, and a small compare.

It asserts that no printed or written number is wrong: no avoidance time above the duration,
no ``nan``, ``None`` or missing value in any printed certificate, and no gain written that its
certificate does not cover.
"""

import json
import re
import shutil
from pathlib import Path

import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from losavoid.certify import design, reach
from losavoid.certify.scenario_spec import scenario_obstacle_speed, spec_from_scenario
from losavoid.cli.app import app
from losavoid.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()

FRESH = {
    # a corridor: a line path, a disc standing on it, the follower at its default b
    "corridor": {
        "duration": 30.0,
        "dt": 0.02,
        "robot": {"start": {"x": 0, "y": 0}, "speed": 0.4, "speed_limits": [0.1, 0.6]},
        "path": {"kind": "line"},
        "avoidance": {"gain": 1.5, "detection_radius": 1.2},
        "obstacles": [{"start": {"x": 5.0, "y": 0.05}, "radius": 0.25}],
    },
    # a walker crossing from the left at the robot's own speed: the law is outmatched
    "walker": {
        "duration": 25.0,
        "dt": 0.05,
        "robot": {"start": {"x": 0, "y": 0}, "speed": 0.5, "speed_limits": [0.0, 0.7]},
        "path": {"kind": "line"},
        "avoidance": {"detection_radius": 2.0},
        "obstacles": [{"start": {"x": 6.0, "y": 6.0}, "velocity": {"x": 0.0, "y": -0.5}}],
    },
    # a small robot holding course that may stop (speed_limits from 0), a static disc ahead
    "holder": {
        "duration": 20.0,
        "dt": 0.02,
        "robot": {
            "start": {"x": 0, "y": 0},
            "speed": 0.3,
            "speed_limits": [0.0, 0.5],
            "turn_rate_limit": 2.0,
        },
        "avoidance": {"gain": 1.0, "detection_radius": 2.0},
        "obstacles": [{"start": {"x": 4.0, "y": 0.2}, "radius": 0.2}],
    },
}

MISSING = [
    re.compile(r"\bnan\b", re.IGNORECASE),
    re.compile(r"\bNone\b"),
    re.compile(r"[=:] *(m/s|m|rad|1/s)\b"),  # a unit with no number before it
    re.compile(r"covers +rad"),
]


def _invoke(args: list[str]) -> str:
    res = runner.invoke(app, args)
    assert res.exit_code == 0, (args, res.output)
    return res.output


def _check_certificate_text(text: str) -> None:
    for pattern in MISSING:
        assert not pattern.search(text), (pattern.pattern, text)


def _check_run(out: Path) -> None:
    s = json.loads((out / "summary.json").read_text())
    duration = json.loads((out / "scenario.json").read_text())["duration"]
    assert 0.0 <= s["avoidance_time"] <= duration, s
    assert "nan" not in (out / "summary.json").read_text().lower()


@pytest.fixture
def small_designs(monkeypatch):
    """The gain searches at small, real sizes (the full ones take a minute each)."""
    real_theorem, real_reach = design.design_theorem, design.design_reach
    monkeypatch.setattr(
        design, "design_theorem", lambda spec, v, o: real_theorem(spec, v, o, grid_n=8, maxiter=10)
    )
    monkeypatch.setattr(
        design,
        "design_reach",
        lambda spec, **kw: real_reach(
            spec, k_range=(0.5, 2.0), n_scan=2, coarse=(60, 120), final=(60, 120),
            refine_evals=1, **kw,
        ),
    )  # fmt: skip


def test_the_readme_commands_but_the_demo(tmp_path):
    readme = (ROOT / "README.md").read_text()
    commands = [
        line.strip().removeprefix(".venv/bin/losavoid ").split("#")[0].split()
        for line in readme.splitlines()
        if line.strip().startswith(".venv/bin/losavoid ") and " demo" not in line
    ]
    assert len(commands) >= 6, commands
    for args in commands:
        args = [str(tmp_path / a) if a.startswith("out/") else a for a in args]
        args = [str(ROOT / a) if a.startswith("examples/") else a for a in args]
        text = _invoke(args)
        if args[0] == "run":
            _check_run(Path(args[args.index("--out") + 1]))
        if args[0] == "certify":
            _check_certificate_text(text)
            assert text.lstrip().startswith("Verdict")


def test_three_fresh_scenarios_through_run_sweep_certify(tmp_path, small_designs):
    for name, data in FRESH.items():
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump({"name": name, **data}))
        out = tmp_path / f"run-{name}"
        text = _invoke(["run", str(path), "--out", str(out)])
        _check_run(out)
        if name == "walker":  # outmatched: said, with the benchmark's number
            assert "crosses from the left at 1 times" in text and "152 of 200 such trials" in text
        sweep = tmp_path / f"sweep-{name}.yaml"
        sweep.write_text(
            f"name: {name}\nbase: {path.name}\naxes:\n  avoidance.gain: {{values: [1.0, 2.0]}}\n"
            "trials: 2\nseed: 3\n"
        )
        result = tmp_path / f"{name}.parquet"
        _invoke(["sweep", str(sweep), "--out", str(result), "--no-progress"])
        df = pd.read_parquet(result)
        assert len(df) == 4 and (df["avoidance_time"] <= data["duration"]).all()
        text = _invoke(["certify", str(path)])
        _check_certificate_text(text)
        assert text.lstrip().startswith("Verdict")
        if name == "holder":
            assert "Minimum speed:" in text and "path: none" in text
        # --write-gain: written only with a certificate that covers the scenario, else refused
        copy = tmp_path / f"gain-{name}.yaml"
        shutil.copy(path, copy)
        before = copy.read_bytes()
        res = runner.invoke(app, ["certify", str(copy), "--design", "--write-gain"])
        _check_certificate_text(res.output)
        if copy.read_bytes() == before:
            assert res.exit_code == 1 and "not changed" in res.output, res.output
            continue
        assert res.exit_code == 0, res.output
        sc = load_scenario(copy)
        vo, solve = reach.max_safe_obstacle_speed(
            spec_from_scenario(sc), sc.avoidance.gain, 60, 120, hi=sc.robot.speed_limits[1]
        )
        assert solve is not None and vo >= scenario_obstacle_speed(sc), (name, vo)


def test_a_small_compare(tmp_path):
    out = tmp_path / "cmp"
    _invoke(["compare", "--suite", "smoke", "--methods", "los", "--out", str(out), "--no-progress"])
    df = pd.read_parquet(out / "results.parquet")
    assert set(df["method"]) == {"los", "none"}
    assert (df["avoidance_time"] <= 30.0).all()
    assert "nan" not in (out / "table.md").read_text().lower()
