"""Running certify: the theorem's conditions, the designed gains, the reachability and barrier
certificate and the falsifier, as one JSON-ready dict (``losavoid certify`` prints it).

``run_certify`` is what the command and the benchmarks call; pictures go to ``out``.
"""

from __future__ import annotations

import json
from pathlib import Path

from losavoid.certify import barrier as barrier_mod
from losavoid.certify import design as design_mod
from losavoid.certify import reach as reach_mod
from losavoid.certify import theorem
from losavoid.certify.progress import StageProgress, configure_threads, stage
from losavoid.certify.spec import CertifySpec, LawGains, SpecError
from losavoid.io.atomic import write_text
from losavoid.viz.figures import DEFAULT_DPI


def _law_for_theorem(spec: CertifySpec, designs: dict) -> LawGains | None:
    if spec.law is not None:
        return spec.law
    for v in ("as_printed", "corrected"):
        d = designs.get(v)
        if d is not None and d.law is not None:
            return LawGains(**d.law)
    d = designs.get("as_printed")
    if d is not None:
        law = dict(d.details["best_point_law"])
        law["lambda_v"] = max(law["lambda_v"], 0.0)
        return LawGains(**law)
    return None


def _gain_for_reach(spec: CertifySpec, designs: dict, law: LawGains) -> float:
    if spec.law is not None:
        return spec.law.gain
    if "reach" in designs and designs["reach"].law is not None:
        return designs["reach"].law["gain"]
    return law.gain


FALSIFY_SEARCH: dict = {}  # extra keyword arguments of adversary.attack_states (tests shrink it)


def run_falsify(
    spec: CertifySpec,
    gain: float,
    certified: float | None,
    out: Path | None = None,
    progress: StageProgress | None = None,
    tol: float = 1e-3,
    figure: tuple[str, int] = ("png", DEFAULT_DPI),
) -> dict:
    """The time-varying falsifier's first violation speed (m/s) and its witness (JSON-ready).

    Brackets from the certified speed (or 0) upwards by doubling to ``Vr_min``, then bisects
    (:func:`losavoid.certify.adversary.first_violation_speed`). The witness is replayed with
    ``solve_ivp``; with ``out`` it is saved (``falsify_witness.json``, replayable) and plotted
    (``falsify_witness.png``).
    """
    from losavoid.certify import adversary

    cb = stage(progress, "falsify")
    lo = certified if certified else 0.0
    hi = max(2.0 * lo, 0.01)
    top = spec.robot.speed_min
    found = adversary.first_violation_speed(spec, gain, lo, min(hi, top), tol, cb, **FALSIFY_SEARCH)
    while found["first_violation_speed"] is None and hi < top:
        lo, hi = hi, min(2.0 * hi, top)
        found = adversary.first_violation_speed(spec, gain, lo, hi, tol, cb, **FALSIFY_SEARCH)
    witness = found["witness"]
    replayed = adversary.replay(spec, witness)
    report = {
        "first_violation_speed": found["first_violation_speed"],
        "clean_speed": found["clean_speed"],
        "runs": found["runs"],
        "witness": witness.to_dict(),
        "witness_replay": {
            "integrator": "scipy solve_ivp DOP853, rtol 1e-10",
            "min_distance": replayed["min_distance"],
            "t_min": replayed["t_min"],
            "violates": replayed["min_distance"] < spec.safety_distance,
        },
    }
    if certified and found["first_violation_speed"]:
        report["certified_over_violation"] = certified / found["first_violation_speed"]
    if out is not None:
        from losavoid.viz.certify_plots import plot_attack

        out.mkdir(parents=True, exist_ok=True)
        path = write_text(out / "falsify_witness.json", json.dumps(witness.to_dict()))
        pic = plot_attack(
            replayed,
            out / f"falsify_witness.{figure[0]}",
            spec.safety_distance,
            f"falsifier witness: Vo = {witness.obstacle_speed:.4g} m/s, eta0 = "
            f"{witness.eta0:.3f} rad, min {replayed['min_distance']:.4f} m",
            dpi=figure[1],
        )
        report["files"] = [str(path), str(pic)]
    return report


def run_certify(
    spec: CertifySpec,
    do_design: bool = False,
    do_reach: bool = False,
    out: Path | None = None,
    refine: bool = True,
    do_falsify: bool = False,
    progress: StageProgress | None = None,
    figure: tuple[str, int] = ("png", DEFAULT_DPI),
) -> dict:
    """Everything the command reports, as a JSON-ready dict (pictures written to ``out`` as
    ``figure`` = (format, dpi))."""
    result: dict = {"threads": configure_threads()}
    designs: dict = {}
    if do_design:
        cb = stage(progress, "design")
        for n, v in enumerate(("as_printed", "corrected")):
            if cb is not None:
                cb(f"theorem {v.replace('_', ' ')}", n, 3)
            designs[v] = design_mod.design_theorem(spec, v, "vo_max")
        designs["reach"] = design_mod.design_reach(spec, progress=stage(progress, "design reach"))
        if cb is not None:
            cb("done", 3, 3)
        result["design"] = {k: d.to_dict() for k, d in designs.items()}
    law = _law_for_theorem(spec, designs)
    if law is None:
        raise SpecError("law: missing (give law: {gain, dd, cd, lambda_v} or use --design)")
    rep = theorem.evaluate(spec, law).to_dict()
    result.update(rep)
    result["law"] = law.model_dump()
    gain = _gain_for_reach(spec, designs, law)
    vmax_all = None
    if do_reach:
        n_d, n_eta = spec.reach.n_d, spec.reach.n_eta
        res = reach_mod.solve(spec, gain)
        vmax_all, res_certified, refinement = reach_mod.max_safe_speed_refined(
            spec,
            gain,
            n_d,
            n_eta,
            levels=spec.reach.refine,
            hi=spec.robot.speed_min,
            tol=1e-3,
            threshold=spec.reach.refine_threshold,
            progress=stage(progress, "reach"),
        )
        summary = res.summary()
        summary["max_speed_cell_abstraction"] = vmax_all
        if spec.reach.refine > 0:
            summary["refinement"] = refinement
        # the barrier's bracket starts from the uniform cells' speed, refined or not, so that its
        # bisection (and figure) is the same with and without refinement
        v_uniform = refinement["max_speed_uniform"]
        summary["barrier"] = barrier_mod.run(spec, gain, v_uniform, stage(progress, "barrier"))
        summary["static_certified"] = res_certified is not None or summary["barrier"]["verified"]
        vmax_all = max(vmax_all, summary["barrier"]["max_speed"])
        summary["max_speed_all_entries_safe"] = vmax_all
        if vmax_all > 0:
            headline = f"every entry angle is safe for obstacles up to {vmax_all:.4g} m/s"
        elif summary["static_certified"]:
            headline = "every entry angle is safe for static obstacles only"
        else:
            headline = "no obstacle speed, not even 0, is certified for every entry angle"
        summary["headline_max_speed"] = headline
        if refine:
            conv = reach_mod.convergence_study(spec, gain, None, (n_d, n_eta))
            summary["convergence"] = {k: v for k, v in conv.items() if not k.endswith("_result")}
        if out is not None:
            from losavoid.viz.certify_plots import plot_entry_guarantee, plot_value_heatmap

            out.mkdir(parents=True, exist_ok=True)
            summary["pictures"] = [
                str(plot_value_heatmap(res, out / f"reach_value.{figure[0]}", dpi=figure[1])),
                str(plot_entry_guarantee(res, out / f"reach_entry.{figure[0]}", dpi=figure[1])),
            ]
        result["reach"] = summary
    if do_falsify:
        result["falsify"] = run_falsify(spec, gain, vmax_all, out, progress, figure=figure)
    return theorem._clean(result)
