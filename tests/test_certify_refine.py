"""Refinement where the value jumps: look-ups on non-uniform cells, and soundness of the result.

The solver takes any increasing edges; refinement splits the rows and columns where the
fixpoint jumps and solves again. Sound whatever the edges: every refined certified-safe state
must survive the model's adversaries and the time-varying falsifier.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from helpers import SMALL_ADVERSARY, attack_certified_cells, small_robot_spec
from losavoid.certify import reach
from losavoid.certify.enclosure import TWO_PI, column_of, row_columns
from losavoid.certify.spec import SpecError, parse_spec
from losavoid.cli.app import app

SPEC = small_robot_spec()
SMALL = SMALL_ADVERSARY


def _edges(widths):
    """Edges over [-pi, pi] with cells proportional to ``widths``."""
    w = np.asarray(widths, float)
    e = -math.pi + TWO_PI * np.concatenate([[0.0], np.cumsum(w) / w.sum()])
    e[-1] = math.pi
    return e


widths = st.lists(st.floats(0.05, 1.0), min_size=3, max_size=40)


@settings(max_examples=200, deadline=None)
@given(widths, st.floats(-20.0, 20.0))
def test_column_of_locates_the_cell_of_any_angle(w, y):
    e = _edges(w)
    n = len(e) - 1
    u = column_of(e, y)
    k, j = divmod(u, n)
    assert e[j] + k * TWO_PI <= y + 1e-12
    assert y < e[j + 1] + k * TWO_PI + 1e-12


@settings(max_examples=100, deadline=None)
@given(st.integers(3, 400), st.floats(-10.0, 10.0))
def test_column_of_on_uniform_edges_is_the_index_arithmetic(n, y):
    e = np.linspace(-math.pi, math.pi, n + 1)
    he = TWO_PI / n
    x = (y + math.pi) / he
    if abs(x - round(x)) > 1e-6:  # away from the edges, where rounding may pick either side
        assert column_of(e, y) == math.floor(x)


@settings(max_examples=150, deadline=None)
@given(widths, st.integers(0, 2**31 - 1), st.booleans())
def test_row_columns_keeps_every_cell_the_polygon_meets(w, seed, uniform):
    """Random half-planes on random non-uniform (or uniform, by index arithmetic) columns: every
    column holding a point of the polygon (in the row) is among the kept ones."""
    rng = np.random.default_rng(seed)
    e = np.linspace(-math.pi, math.pi, len(w) + 1) if uniform else _edges(w)
    he = TWO_PI / len(w) if uniform else 0.0
    a, b = sorted(rng.uniform(0.1, 2.0, 2))
    normals = rng.normal(size=(6, 2))
    normals[rng.random(6) < 0.2, 1] = 0.0
    centre = np.array([rng.uniform(a, b), rng.uniform(-4.0, 4.0)])
    h = normals @ centre + rng.uniform(0.0, 1.0, 6)
    lo, hi = centre[1] - rng.uniform(0, 3), centre[1] + rng.uniform(0, 3)
    j_lo, j_hi = column_of(e, lo), column_of(e, hi)
    j0, j1 = row_columns(a, b, j_lo, j_hi, e, he, normals, h)
    pts = np.column_stack([rng.uniform(a, b, 4000), rng.uniform(lo, hi, 4000)])
    inside = np.all(pts @ normals.T <= h, axis=1)
    cols = np.array([column_of(e, y) for y in pts[inside, 1]], int)
    assert np.all((cols >= j0) & (cols <= j1))


def test_split_everywhere_is_the_uniform_grid_of_twice_the_cells():
    """Edges refined in every row and column (located by search: they differ from linspace in
    the last bits) solve as the uniform grid they equal (located by index arithmetic)."""
    spec = parse_spec(SPEC)
    coarse = reach.solve(spec, 1.0, 0.02, 30, 54, step=0.2, substep=0.025)
    de = reach.split_cells(coarse.d_edges, np.ones(30, bool))
    ee = reach.split_cells(coarse.eta_edges, np.ones(54, bool))
    uni = reach.solve(spec, 1.0, 0.02, 60, 108, step=0.2, substep=0.025)
    fine = reach.solve(spec, 1.0, 0.02, step=0.2, substep=0.025, edges=(de, ee))
    assert np.allclose(de, uni.d_edges, rtol=0, atol=1e-12)
    assert reach._spacing(de) == 0.0 and reach._spacing(uni.d_edges) > 0.0
    assert np.allclose(fine.value, uni.value, rtol=0, atol=1e-9)
    assert np.allclose(fine.entry_value, uni.entry_value, rtol=0, atol=1e-9)


def test_jump_flags_mark_both_sides_of_a_jump_and_wrap_in_eta():
    v = np.full((5, 8), 1.0)
    v[3, 0] = 0.2  # jumps to row 2, row 4, column 1 and (wrapped) column 7
    rows, cols = reach.jump_flags(v, 0.1)
    assert rows.tolist() == [False, False, True, True, True]
    assert cols.tolist() == [True, True, False, False, False, False, False, True]


@pytest.fixture(scope="module")
def refined():
    spec = parse_spec(SPEC)
    uni = reach.solve(spec, gain=1.0, n_d=50, n_eta=90)
    ref = reach.solve(spec, gain=1.0, n_d=50, n_eta=90, refine=1)
    return spec, uni, ref


def test_refined_solve_splits_where_the_value_jumps_near_dsf_and_reports_it(refined):
    spec, uni, ref = refined
    info = ref.params["refine"]
    assert info["cells_before"] == uni.value.size < info["cells_after"] == ref.value.size
    assert info["grids"] == [[50, 90], list(ref.value.shape)]
    assert ref.summary()["refine"] == info
    # a uniform row or column is halved exactly when its value jumps to a neighbour's by more
    # than the threshold, among the rows below 1.5 dsf
    v, thr = uni.value, info["thresholds"][0]
    band = uni.d_edges[:-1] < 1.5 * spec.safety_distance
    jd = (np.abs(np.diff(v, axis=0)) > thr).any(axis=1) & band[:-1] & band[1:]
    rows = np.r_[jd, False] | np.r_[False, jd]
    je = ((np.abs(np.roll(v, -1, axis=1) - v) > thr) & band[:, None]).any(axis=0)
    cols = je | np.roll(je, 1)
    halved_d = np.isin(uni.d_centers.round(12), ref.d_edges.round(12))
    halved_e = np.isin(uni.eta_centers.round(12), ref.eta_edges.round(12))
    assert np.array_equal(halved_d, rows) and np.array_equal(halved_e, cols)
    assert 0 < rows.sum() <= band.sum() < 50 and 0 < cols.sum() < 90
    assert len(ref.d_edges) == 51 + rows.sum() and len(ref.eta_edges) == 91 + cols.sum()


def test_refined_values_never_exceed_the_model_adversaries(refined):
    """Points in refined certified cells, the small halves first: random bang-bang and pursuit
    adversaries on the model never go below the cell's value (the refined grid is sound)."""
    from test_certify_reach import _model_min_distance

    spec, _, res = refined
    rng = np.random.default_rng(5)
    small = (np.diff(res.d_edges) < 0.75 * np.diff(res.d_edges).max())[:, None] | (
        np.diff(res.eta_edges) < 0.75 * np.diff(res.eta_edges).max()
    )[None, :]
    i, j = np.nonzero(res.safe & small)
    pick = rng.choice(len(i), size=300, replace=False)
    i, j = i[pick], j[pick]
    d0 = rng.uniform(res.d_edges[i], res.d_edges[i + 1])
    e0 = rng.uniform(res.eta_edges[j], res.eta_edges[j + 1])
    dmin = _model_min_distance(d0, e0, spec, 1.0, rng)
    assert np.all(dmin >= res.value[i, j] - 1e-3)  # Euler at 2 ms: 1 mm of integration error


def test_refined_certified_states_survive_the_time_varying_falsifier(refined):
    spec, _, res = refined
    attack_certified_cells(spec, res, res.safe & (res.value < 0.6), seed=6)  # binding cells


def test_refinement_raises_the_guarantee_and_stays_monotone_on_fixed_edges(refined):
    spec, uni, ref = refined
    assert ref.entry_value.min() > uni.entry_value.min()
    faster = reach.solve(spec, 1.0, 0.03, edges=(ref.d_edges, ref.eta_edges), step=ref.step)
    assert np.all(faster.value <= ref.value + 1e-12) and faster.value.mean() < ref.value.mean()


def test_refined_speed_search_is_certified_and_not_below_the_uniform_one():
    """The search judges each speed on cells refined at that speed: the speed it reports is
    certified by its own refined solve, where the uniform cells alone are not enough."""
    spec = parse_spec(SPEC)
    vo, res, info = reach.max_safe_speed_refined(spec, 1.0, 80, 144, levels=1, tol=2e-3)
    assert res is not None and res.all_entries_safe and res.obstacle_speed == vo
    assert vo == info["max_speed_refined"] > info["max_speed_uniform"] > 0
    per_level = res.params["refine"]["min_entry_value_per_level"]
    assert per_level[0] < spec.safety_distance <= per_level[-1] == res.entry_value.min()
    assert info["cells_after"] == res.value.size > info["cells_before"] == 80 * 144


def test_refine_out_of_range_is_one_clear_line():
    with pytest.raises(SpecError, match=r"reach\.refine"):
        parse_spec({**SPEC, "reach": {"refine": 7}})
    with pytest.raises(ValueError, match="eta_edges"):
        reach.solve(parse_spec(SPEC), 1.0, edges=(np.linspace(0.075, 2, 5), np.arange(5.0)))


def test_certify_reach_with_refine_reports_what_was_refined(tmp_path):
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump({**SPEC, "reach": {"n_d": 80, "n_eta": 144}}))
    runner = CliRunner()
    res = runner.invoke(app, ["certify", str(path), "--reach", "--refine", "1", "--json"])
    assert res.exit_code == 0, res.output
    r = json.loads(res.output)["reach"]
    ref = r["refinement"]
    assert ref["max_speed_refined"] > ref["max_speed_uniform"] > 0
    assert r["max_speed_cell_abstraction"] == ref["max_speed_refined"]
    assert ref["cells_before"] == 80 * 144 < ref["cells_after"]
    assert r["refine"]["grids"][0] == [80, 144] and r["grid"] == r["refine"]["grids"][-1]
    bad = runner.invoke(app, ["certify", str(path), "--reach", "--refine", "7"])
    assert bad.exit_code == 2 and "--refine" in bad.output


def test_value_at_finds_the_refined_cell(refined):
    _, _, res = refined
    rng = np.random.default_rng(7)
    i = rng.integers(0, res.value.shape[0], 200)
    j = rng.integers(0, res.value.shape[1], 200)
    d = rng.uniform(res.d_edges[i], res.d_edges[i + 1])
    e = rng.uniform(res.eta_edges[j], res.eta_edges[j + 1]) + TWO_PI * rng.integers(-2, 3, 200)
    assert np.array_equal(res.value_at(d, e), res.value[i, j])
