"""Certification benchmark: reachability timing, convergence, design, falsification figures.

Run: ``python bench/bench_reach.py`` (``make bench`` runs it). Prints the issue's "Must show"
figures for the small robot of ``examples/certify-small-robot.yaml`` (Vr in [0.2, 0.5] m/s,
turn rate <= 2 rad/s, b = 0.2 rad/s, dpsi = 0.05 rad/s, dsf = 0.3 m, R = 2 m) and writes them
to ``out/bench_reach.json``. Options: ``--quick`` (smaller searches), ``--refine-only`` (only
the refinement figures: uniform against refined cells at the same speed, then the certified
speeds).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from losavoid.certify import adversary, barrier, design, falsify, reach  # noqa: E402
from losavoid.certify.run import run_certify  # noqa: E402
from losavoid.certify.spec import load_spec  # noqa: E402

QUICK = "--quick" in sys.argv
REFINE_ONLY = "--refine-only" in sys.argv


def line(label: str, value) -> None:
    print(f"  {label:58s} {value}", flush=True)


def bisection_intervals(m, d, e, margin, iters=18):
    """The barrier's previous slope intervals (m/rad), the baseline of the closed form: the
    best of 49 trial slopes, then 18 bisection steps towards each bound, in numpy."""
    grid = np.concatenate([-np.logspace(-3, 0.6, 24)[::-1], [0.0], np.logspace(-3, 0.6, 24)])
    f = barrier.rate_min(m, d[:, None], e, grid[None, :])
    jm = f.argmax(axis=1)
    ok = f[np.arange(d.size), jm] > margin
    out = []
    for bound in (-barrier.S_BOUND, barrier.S_BOUND):
        a, c = grid[jm], np.full(d.size, bound)
        inside = barrier.rate_min(m, d, e, c) > margin
        for _ in range(iters):
            mid = 0.5 * (a + c)
            good = barrier.rate_min(m, d, e, mid) > margin
            a, c = np.where(good, mid, a), np.where(good, c, mid)
        out.append(np.where(ok, np.where(inside, bound, a), np.nan))
    return out


class StageClock:
    """Duck-typed ``StageProgress``: the time (s since start) of each stage's last update."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()
        self.last: dict[str, float] = {}

    def callback(self, stage: str):
        def update(_description: str, _done: int, _total: int) -> None:
            self.last[stage] = time.perf_counter() - self.t0

        return update


def bench_barrier(spec, k: float, v_cells: float, out: dict) -> float:
    """The barrier curve's figures; returns the wall time (s) of the whole ``certify --reach``."""
    dsf, R = spec.safety_distance, spec.detection_radius
    n_d, n_eta = barrier.lattice_for(400, 720)
    print(f"barrier curve (every entry angle), lattice {n_d} x {n_eta} (k = {k:.4g} 1/s):")
    m = reach.model_record(spec, k, v_cells)
    ds = np.linspace(dsf, R, n_d)
    cols = np.linspace(-np.pi, np.pi, 301)
    barrier.find_curve(m, dsf, R, 20, 40, 1e-3)  # load (or compile) the kernels
    t0 = time.perf_counter()
    ref = [bisection_intervals(m, ds, e, 1e-3) for e in cols]
    t_ref = time.perf_counter() - t0
    t0 = time.perf_counter()
    new = [barrier.slope_intervals(m, ds, e, 1e-3) for e in cols]
    t_new = time.perf_counter() - t0
    diff = max(
        float(np.nanmax(np.abs(np.concatenate([a - b for a, b in zip(r, n, strict=True)]))))
        for r, n in zip(ref, new, strict=True)
    )
    line(
        f"slope intervals, {cols.size} columns x {n_d} rows: bisection / closed form (s)",
        f"{t_ref:.2f} / {t_new:.4f}  ({t_ref / t_new:.0f}x, max difference {diff:.2g} m/rad)",
    )
    t0 = time.perf_counter()
    one = barrier.certify(m, dsf, R, n_d=n_d, n_eta=n_eta)
    t_one = time.perf_counter() - t0
    rate = f"smallest h' bound {one.check.min_rate:.3g} m/s" if one.check else "no curve found"
    line(
        f"one search + check at Vo = {v_cells:.4g} m/s (s)",
        f"{t_one:.2f}  (verified {one.ok}, {rate})",
    )
    bar = barrier.run(spec, k, v_cells)
    line("barrier bisection from the cells' speed, tol 1e-3 (s)", f"{bar['seconds']:.1f}")
    line("  certified all-entry Vo_max (m/s)", f"{bar['max_speed']:.4g}")
    out["barrier"] = {"slope_interval_speedup": t_ref / t_new, "one_search_seconds": t_one, **bar}

    clock = StageClock()
    t0 = time.perf_counter()
    r = run_certify(spec, do_reach=True, progress=clock)["reach"]
    t_all = time.perf_counter() - t0
    t_solve = r["seconds"]
    t_cells = clock.last["reach"] - t_solve
    t_bar = r["barrier"]["seconds"]
    t_conv = r["convergence"]["seconds_fine"] + r["convergence"]["seconds_coarse"]
    print(f"whole certify --reach (k = {r['gain']:.4g} 1/s), as the CLI runs it:")
    line(
        "first solve / cell bisection / barrier / convergence (s)",
        f"{t_solve:.1f} / {t_cells:.1f} / {t_bar:.1f} / {t_conv:.1f}",
    )
    line("whole run (s) [target < 60]", f"{t_all:.1f}")
    line("  reach.max_speed_all_entries_safe (m/s)", f"{r['max_speed_all_entries_safe']:.4g}")
    out["certify_reach"] = {
        "seconds": t_all,
        "stages": {"solve": t_solve, "cells": t_cells, "barrier": t_bar, "convergence": t_conv},
        "max_speed_all_entries_safe": r["max_speed_all_entries_safe"],
    }
    return t_all


def bench_refine(spec, k: float, out: dict) -> None:
    """Refinement where the value jumps against uniform grids: entry minimum at the uniform
    400 x 720 certified speed, then the certified all-entry speeds, wall times in the same run."""
    hi = spec.robot.speed_min
    t0 = time.perf_counter()
    v_uni, _ = reach.max_safe_obstacle_speed(spec, k, 400, 720, hi=hi, tol=1e-3)
    t_uni = time.perf_counter() - t0
    print(f"refinement where the value jumps (k = {k:.4g} 1/s), at Vo = {v_uni:.5g} m/s:")
    rows = {}
    for name, kw in (
        ("uniform 400 x 720", {"n_d": 400, "n_eta": 720}),
        ("refine 1 (from 400 x 720)", {"n_d": 400, "n_eta": 720, "refine": 1}),
        ("refine 2 (from 400 x 720)", {"n_d": 400, "n_eta": 720, "refine": 2}),
        ("uniform 680 x 1180", {"n_d": 680, "n_eta": 1180}),
        ("uniform 800 x 1440 (refine 1's finest cells)", {"n_d": 800, "n_eta": 1440}),
    ):
        res = reach.solve(spec, k, v_uni, **kw)
        cells = int(res.value.size)
        rows[name] = {"cells": cells, "min_entry": float(res.entry_value.min()), "s": res.seconds}
        line(
            name, f"{cells:8,d} cells  entry min {res.entry_value.min():.4f} m  {res.seconds:.2f} s"
        )
    print("certified all-entry Vo_max (m/s), tol 1e-3, searching up from the uniform speed:")
    line("uniform 400 x 720", f"{v_uni:.5g}  [{t_uni:.1f} s, from 0]")
    speeds = {"uniform_400x720": v_uni}
    for levels in (1, 2):
        t0 = time.perf_counter()
        v, _, info = reach.max_safe_speed_refined(spec, k, 400, 720, levels, hi=hi, tol=1e-3)
        t = time.perf_counter() - t0
        speeds[f"refine_{levels}"] = v
        grid = info.get("grids", [[400, 720]])[-1]
        line(f"refine {levels} (last grid {grid[0]} x {grid[1]})", f"{v:.5g}  [{t:.1f} s in all]")
    for g in ((680, 1180), (800, 1440)):
        t0 = time.perf_counter()
        v, _ = reach.max_safe_obstacle_speed(spec, k, *g, hi=hi, tol=1e-3, lo=v_uni)
        speeds[f"uniform_{g[0]}x{g[1]}"] = v
        line(f"uniform {g[0]} x {g[1]}", f"{v:.5g}  [{time.perf_counter() - t0:.1f} s]")
    out["refinement"] = {"at_speed": v_uni, "solves": rows, "max_speeds": speeds}


def main() -> int:
    spec = load_spec(ROOT / "examples" / "certify-small-robot.yaml")
    if REFINE_ONLY:
        reach.solve(spec, 1.0, 0.01, 20, 36)
        out: dict = {}
        bench_refine(spec, spec.law.gain, out)
        print(json.dumps(out, indent=2))
        return 0
    dsf = spec.safety_distance
    out: dict = {}
    print("certify bench: small robot Vr in [0.2, 0.5], w <= 2, b = 0.2, dpsi = 0.05, R = 2")

    # warm the numba cache on a tiny grid
    reach.solve(spec, 1.0, 0.01, 20, 36)

    # --- design, side by side (Must show 3)
    print("design (certified Vo_max, m/s):")
    des = {v: design.design_theorem(spec, v, "vo_max") for v in ("as_printed", "corrected")}
    des["reach"] = design.design_reach(spec, n_scan=5 if QUICK else 9, final=(400, 720), tol=5e-4)
    for name, d in des.items():
        line(
            f"{name}: optimiser / dense grid ({d.grid_points} pts)",
            f"{d.value:.4g} / {d.grid_value:.4g}  gains {d.law}  [{d.seconds:.1f} s]",
        )
    out["design"] = {k: d.to_dict() for k, d in des.items()}
    k = des["reach"].law["gain"]
    small = spec.model_copy(
        update={
            "robot": spec.robot.model_copy(
                update={
                    "speed_min": 0.1,
                    "speed_max": 0.3,
                    "tracking_turn_rate_bound": 0.02,
                    "turn_rate_error": 0.01,
                }
            ),
            "detection_radius": 1.5,
        }
    )
    print("docs/theory.md gap-4 robot (Vr in [0.1, 0.3], b = 0.02, dpsi = 0.01, R = 1.5):")
    for v in ("as_printed", "corrected"):
        d = design.design_theorem(small, v, "vo_max")
        e = design.design_theorem(small.with_obstacle_speed(0.9 * d.value), v, "eta0")
        line(f"{v}: Vo_max / grid", f"{d.value:.4g} / {d.grid_value:.4g} m/s  gains {d.law}")
        line(f"{v}: eta0_max at 0.9 Vo_max", f"{e.value:.4g} rad")
        out[f"theory_robot_{v}"] = {"vo_max": d.value, "grid": d.grid_value, "law": d.law}

    # --- timing at 400 x 720 (Must show 4)
    t0 = time.perf_counter()
    res = reach.solve(spec, k, spec.obstacle.speed_max, 400, 720)
    t_solve = time.perf_counter() - t0
    print(f"reachability solve 400 x 720 (k = {k:.4g} 1/s, Vo = {spec.obstacle.speed_max} m/s):")
    line("wall time (s) [target < 10]", f"{t_solve:.2f}  ({res.iterations} sweeps)")
    line("headline", res.headline())
    out["solve_400x720_seconds"] = t_solve
    t0 = time.perf_counter()
    v_bis, _ = reach.max_safe_obstacle_speed(spec, k, 400, 720, hi=spec.robot.speed_min, tol=1e-3)
    t_bis = time.perf_counter() - t0
    line("whole Vo bisection at 400 x 720, tol 1e-3 (s) [target < 60]", f"{t_bis:.1f}")
    line("  certified all-entry Vo_max (m/s)", f"{v_bis:.4g}")
    out["bisection_400x720_seconds"] = t_bis
    t_reach = bench_barrier(spec, k, v_bis, out)

    # --- convergence under refinement
    conv = reach.convergence_study(spec, k, spec.obstacle.speed_max, (400, 720))
    print("convergence 400 x 720 vs 200 x 360:")
    for key in (
        "max_abs_entry_difference",
        "mean_entry_difference",
        "min_entry_value_fine",
        "min_entry_value_coarse",
        "safe_fraction_fine",
        "safe_fraction_coarse",
    ):
        line(key, f"{conv[key]:.4g}")
    out["convergence"] = {a: b for a, b in conv.items() if not a.endswith("_result")}
    v200, _ = reach.max_safe_obstacle_speed(spec, k, 200, 360, hi=0.2, tol=5e-4)

    # --- certificate vs falsifier (Must show 2)
    v_cert = des["reach"].value
    line("certified Vo_max, every entry safe, 200 x 360 (m/s)", f"{v200:.4g}")
    line("certified Vo_max, every entry safe, 400 x 720 (m/s)", f"{v_cert:.4g}")
    below = falsify.falsify_entries(
        spec,
        k,
        v_cert,
        n_angles=36 if QUICK else 72,
        ce_iterations=2 if QUICK else 3,
        ce_population=16,
    )
    line(
        f"falsifier at the certified speed ({below.runs} runs)",
        f"min separation {below.min_distance.min():.4f} m (dsf {dsf}), "
        f"violations {int(below.violated(dsf).sum())}",
    )
    thr = falsify.falsification_threshold(
        spec,
        k,
        v_cert,
        0.2,
        tol=2e-3,
        n_angles=24 if QUICK else 36,
        ce_iterations=1,
        ce_population=8,
    )
    line(
        "simulator falsifier (speed, tracking held per run): clean / first violation (m/s)",
        f"{thr['clean_speed']} / {thr['violation_speed']}",
    )
    line("witness", thr["witness"])
    if thr["violation_speed"]:
        line("gap violation / certified", f"{thr['violation_speed'] / v_cert:.3g} x")
    # time-varying falsifier on the model (speed, tracking, turn error, heading in time)
    t_adv = time.perf_counter()
    tv = adversary.first_violation_speed(spec, k, v_cert, min(2.0 * v_cert, 0.2), tol=1e-3)
    t_adv = time.perf_counter() - t_adv
    rep = adversary.replay(spec, tv["witness"])
    line(
        "time-varying falsifier: clean / first violation (m/s)",
        f"{tv['clean_speed']} / {tv['first_violation_speed']}  [{tv['runs']} runs, {t_adv:.0f} s]",
    )
    line(
        "  witness (eta0 rad, min m, replayed min m, t_min s)",
        f"{tv['witness'].eta0:.4f}, {tv['witness'].min_distance:.4f}, "
        f"{rep['min_distance']:.4f}, {rep['t_min']:.1f}",
    )
    if tv["first_violation_speed"]:
        v_all = max(v_cert, out["barrier"]["max_speed"])  # what --reach reports at this k
        v_tv = tv["first_violation_speed"]
        line(
            "certified (cells; cells or barrier) / time-varying first violation [>= 0.85]",
            f"{v_cert / v_tv:.3f}; {v_all / v_tv:.3f}",
        )
    out["time_varying_falsifier"] = {
        "first_violation_speed": tv["first_violation_speed"],
        "clean_speed": tv["clean_speed"],
        "runs": tv["runs"],
        "seconds": t_adv,
        "witness": tv["witness"].to_dict(),
        "witness_replay_min_distance": rep["min_distance"],
    }
    lo_e, hi_e = v_cert, 0.2
    while hi_e - lo_e > 2e-3:  # non-sound estimate of the true threshold (bisection)
        mid = 0.5 * (lo_e + hi_e)
        if reach.estimate(spec, k, mid, 100, 180).all_entries_safe:
            lo_e = mid
        else:
            hi_e = mid
    line("non-sound SL estimate of the threshold, 100 x 180 (m/s)", f"{lo_e:.4g}")
    out["estimate_threshold"] = lo_e
    out["certified_vo_max"] = v_cert
    out["falsifier_at_certified"] = {
        "min_distance": float(below.min_distance.min()),
        "violations": int(below.violated(dsf).sum()),
        "runs": below.runs,
    }
    out["falsification_threshold"] = thr

    # --- sampled states (a) and (b) at the certified speed
    res_c = reach.solve(spec, k, v_cert, 400, 720)
    rng = np.random.default_rng(0)
    n = 150 if QUICK else 300
    for label, mask in (("certified safe", res_c.safe), ("marked unsafe", ~res_c.safe)):
        i, j = np.nonzero(mask & (res_c.d_edges[:-1, None] >= dsf))
        pick = rng.choice(len(i), size=min(n, len(i)), replace=False)
        i, j = i[pick], j[pick]
        d0 = rng.uniform(res_c.d_edges[i], res_c.d_edges[i + 1])
        e0 = rng.uniform(res_c.eta_edges[j], res_c.eta_edges[j + 1])
        f = falsify.falsify_states(spec, d0, e0, k, v_cert, ce_iterations=2, ce_population=8)
        viol = f.violated(dsf)
        if label == "certified safe":
            bound = np.minimum(res_c.value[i, j], res_c.entry_value.min())
            line(
                f"(a) {len(i)} {label} states: survive / below bound",
                f"{int((~viol).sum())} / {int((f.min_distance < bound - 1e-6).sum())}",
            )
            out["a_safe_states"] = {"n": len(i), "violations": int(viol.sum())}
        else:
            line(
                f"(b) {len(i)} {label} states (d >= dsf): confirmed by a trajectory",
                f"{viol.mean():.1%}",
            )
            out["b_unsafe_confirmed_fraction"] = float(viol.mean())
    from losavoid.viz.certify_plots import plot_entry_guarantee, plot_value_heatmap

    pics = ROOT / "out" / "certify-bench"
    pics.mkdir(parents=True, exist_ok=True)
    plot_value_heatmap(res_c, pics / "reach_value.png")
    plot_entry_guarantee(res_c, pics / "reach_entry.png", below.eta, below.min_distance)
    print(f"wrote {pics}/reach_value.png, reach_entry.png")
    path = ROOT / "out" / "bench_reach.json"
    path.parent.mkdir(exist_ok=True)
    path.write_text(json.dumps(out, indent=2, default=str))
    print(f"wrote {path}")
    return 0 if t_solve < 10 and t_bis < 60 and t_reach < 60 else 1


if __name__ == "__main__":
    sys.exit(main())
