"""``losavoid certify``: JSON against an independent computation, errors, pictures."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from losavoid.cli.app import app

runner = CliRunner()
SPEC = {
    "robot": {
        "speed_min": 0.15,
        "speed_max": 0.4,
        "turn_rate_limit": 2.0,
        "tracking_turn_rate_bound": 0.01,
        "speed_error": 0.0,
        "turn_rate_error": 0.005,
    },
    "obstacle": {"speed_max": 0.001},
    "safety_distance": 0.3,
    "detection_radius": 2.0,
    "law": {"gain": 40.0, "dd": 0.01, "cd": 0.02, "lambda_v": 2.5},
    "entry_angle": 0.01,
}


def _write(tmp_path, data, name="spec.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def _reference(s):
    """Independent: numpy eigen-solvers on a dense speed grid, formulas from docs/theory.md."""
    r, law = s["robot"], s["law"]
    vmin, vmax = r["speed_min"], r["speed_max"]
    k, dd, cd, lv = law["gain"], law["dd"], law["cd"], law["lambda_v"]
    vo, dsf, R, e0 = (
        s["obstacle"]["speed_max"],
        s["safety_distance"],
        s["detection_radius"],
        s["entry_angle"],
    )
    dist = r["tracking_turn_rate_bound"] + r["turn_rate_error"]
    p = k * dd / vmin
    P = np.array([[p, 1], [1, p]])
    eP = np.linalg.eigvals(P).real
    lw = min(
        np.linalg.eigvals(
            np.array([[2 * k**2 * dd / vmin - 2 * v / dd, k], [k, 2 * v / dd]])
        ).real.min()
        for v in np.linspace(vmin, vmax, 4001)
    )
    lmax = eP.max()
    gb = 2 * (vmax / dd) / math.sqrt(4 * vmax / vmin - 1)
    x0 = np.array([e0 / dd, 1 / R])
    fac = math.sqrt((p - 1) / (p + 1))
    lhs21 = vo * cd * math.sqrt(1 + cd**2) / (lv * dd) + dist / lv
    return {
        "P": P,
        "lambda_max_P": lmax,
        "lambda_min_P": eP.min(),
        "lambda_min_W": lw,
        "gain_bound": gb,
        "sides": {
            "2.14": [(cd / dd, 1 / dsf)] * 2,
            "2.15": [(cd**2 / dd, (lw - 2 * lv * lmax) / (2 * math.sqrt(2) * lmax * vmax))] * 2,
            "2.16": [(lv, lw / (2 * lmax))] * 2,
            "2.18": [
                ((e0 / dd) ** 2 + 1 / R**2, (cd / dd) ** 2),
                (x0 @ P @ x0, (p - 1) * cd**2 / dd**2),
            ],
            "2.20": [(k, max(gb, 1.0)), (k, max(gb, vmin / dd))],
            "2.21": [(lhs21, cd), (lhs21, fac * cd)],
        },
        "eta0_max": math.sqrt(cd**2 - (dd / R) ** 2),
    }


def test_json_matches_independent_computation(tmp_path):
    res = runner.invoke(app, ["certify", str(_write(tmp_path, SPEC)), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    ref = _reference(SPEC)
    np.testing.assert_allclose(np.array(out["P"]), ref["P"], rtol=1e-12)
    for key in ("lambda_max_P", "lambda_min_P", "lambda_min_W", "gain_bound"):
        assert out[key] == pytest.approx(ref[key], rel=1e-9, abs=1e-12), key
    for c, pair in ref["sides"].items():
        for v, (lhs, rhs) in zip(("as_printed", "corrected"), pair, strict=True):
            side = out["conditions"][c][v]
            assert side["lhs"] == pytest.approx(lhs, rel=1e-9, abs=1e-12), (c, v)
            assert side["rhs"] == pytest.approx(rhs, rel=1e-9, abs=1e-12), (c, v)
            assert isinstance(side["holds"], bool)
    assert out["conditions"]["2.18"]["as_printed"]["eta0_max"] == pytest.approx(
        ref["eta0_max"], rel=1e-9
    )
    r, law = SPEC["robot"], SPEC["law"]
    k, dd, vmin = law["gain"], law["dd"], r["speed_min"]
    for v in (r["speed_min"], r["speed_max"]):
        w = np.array([[2 * k**2 * dd / vmin - 2 * v / dd, k], [k, 2 * v / dd]])
        ref_eigs = np.sort(np.linalg.eigvals(w).real)
        np.testing.assert_allclose(out["W_eigenvalues"][f"{v:.6g}"], ref_eigs, rtol=1e-9)
    # this point satisfies every printed condition
    assert out["holds"]["as_printed"]


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda d: d["robot"].update(speed_min="fast"), "robot.speed_min"),
        (lambda d: d["law"].update(colour=1), "law.colour"),
        (lambda d: d.update(safety_distance=-1), "safety_distance"),
    ],
)
def test_bad_spec_one_line_exit_2(tmp_path, mutate, field):
    data = json.loads(json.dumps(SPEC))
    mutate(data)
    res = runner.invoke(app, ["certify", str(_write(tmp_path, data))])
    assert res.exit_code == 2
    text = res.output.strip()
    assert field in text and "Traceback" not in text and len(text.splitlines()) == 1


def test_missing_law_needs_design(tmp_path):
    data = {k: v for k, v in SPEC.items() if k != "law"}
    res = runner.invoke(app, ["certify", str(_write(tmp_path, data))])
    assert res.exit_code == 2 and "law" in res.output


def test_reach_writes_pictures_and_headline(tmp_path):
    data = {**SPEC, "reach": {"n_d": 40, "n_eta": 72}, "law": {**SPEC["law"], "gain": 1.2}}
    data["robot"] = {**data["robot"], "tracking_turn_rate_bound": 0.2, "turn_rate_error": 0.05}
    out = tmp_path / "out"
    res = runner.invoke(app, ["certify", str(_write(tmp_path, data)), "--reach", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert (out / "reach_value.png").stat().st_size > 1000
    assert (out / "reach_entry.png").stat().st_size > 1000
    saved = json.loads((out / "certify.json").read_text())
    r = saved["reach"]
    assert r["grid"] == [40, 72]
    assert "Vo_max" in r["headline"] and "every entry angle" in r["headline_max_speed"]
    assert r["convergence"]["coarse"] == [20, 36]
    assert "reachability" in res.output


def test_falsify_reports_first_violation_and_a_replayable_witness(tmp_path, monkeypatch):
    from losavoid.certify import adversary
    from losavoid.certify import run as command
    from losavoid.certify.spec import parse_spec

    monkeypatch.setitem(command.FALSIFY_SEARCH, "n_angles", 4)
    small = {"duration": 30.0, "estimate_grid": (30, 54), "ce_starts": 1, "ce_iterations": 2}
    for key, val in {**small, "ce_population": 12}.items():
        monkeypatch.setitem(command.FALSIFY_SEARCH, key, val)
    data = {
        **SPEC,
        "robot": {**SPEC["robot"], "tracking_turn_rate_bound": 0.2, "turn_rate_error": 0.05},
        "law": {**SPEC["law"], "gain": 1.0},
    }
    out = tmp_path / "o"
    res = runner.invoke(
        app, ["certify", str(_write(tmp_path, data)), "--falsify", "--json", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    f = json.loads(res.stdout)["falsify"]
    v = f["first_violation_speed"]
    assert v is not None and f["clean_speed"] < v <= f["clean_speed"] + 1e-3 + 1e-12
    assert f["witness_replay"]["violates"]
    saved = json.loads((out / "falsify_witness.json").read_text())
    assert saved["obstacle_speed"] == f["witness"]["obstacle_speed"]
    rep = adversary.replay(parse_spec(data), adversary.Attack.from_dict(saved))
    assert rep["min_distance"] < data["safety_distance"]
    assert (out / "falsify_witness.png").stat().st_size > 0
    assert json.loads((out / "certify.json").read_text())["falsify"]["runs"] == f["runs"]
