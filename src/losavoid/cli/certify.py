"""``losavoid certify SPEC [--json] [--design] [--reach] [--falsify] [--out DIR]``.

Prints the theorem's conditions (as printed and corrected, with margins), optionally the
designed gains, the reachability certificate with its pictures and the time-varying
falsifier's first violation with its witness trajectory; ``--json`` prints one JSON document
instead of tables. Long stages show progress bars on stderr. A bad spec prints one line (field
path and value), exit code 2.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from losavoid.certify import theorem
from losavoid.certify.progress import stage_progress
from losavoid.certify.run import run_certify
from losavoid.certify.scenario_spec import (
    check_write_gain,
    load_certify_input,
    speed_floor,
    write_designed_gain,
)
from losavoid.certify.spec import CertifySpec, SpecError
from losavoid.certify.verdict import certifies_nothing, suggest_changes, verdict_lines
from losavoid.cli.errors import fail as _fail
from losavoid.cli.options import DpiOption, FormatOption
from losavoid.io.atomic import write_text
from losavoid.viz.figures import DEFAULT_DPI, FigureFormat

console = Console()
err_console = Console(stderr=True)

SCENARIO_NAMES = {"b": "follower.turn_rate_limit", "k": "avoidance.gain"}
SPEC_NAMES = {"b": "robot.tracking_turn_rate_bound", "k": "law.gain"}


def _num(x) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.4g}"


def _margin(cond: str, side: dict) -> float:
    """Signed margin, positive when the condition holds (units of its sides)."""
    lhs, rhs = side["lhs"], side["rhs"]
    if lhs is None or rhs is None:
        return -math.inf
    if cond == "2.16":
        return min(rhs - lhs, lhs)
    if cond == "2.20":
        return lhs - rhs
    return rhs - lhs


def conditions_table(report: dict) -> Table:
    """Rich table: each condition, printed vs corrected, holds, margin."""
    t = Table(title="Theorem conditions (docs/theory.md): as printed vs corrected")
    for c in ("cond", "version", "lhs", "rhs", "margin", "holds"):
        t.add_column(c, justify="right" if c in ("lhs", "rhs", "margin") else "left")
    for c in theorem.CONDITIONS:
        for v in ("as_printed", "corrected"):
            s = report["conditions"][c][v]
            ok = "[green]yes[/]" if s["holds"] else "[red]no[/]"
            extra = f" (eta0_max {_num(s.get('eta0_max'))} rad)" if c == "2.18" else ""
            t.add_row(
                c if v == "as_printed" else "",
                v.replace("_", " ") + extra,
                _num(s["lhs"]),
                _num(s["rhs"]),
                _num(_margin(c, s)),
                ok,
                end_section=v == "corrected",
            )
    return t


def certify_command(
    spec: Annotated[
        str,
        typer.Argument(help="certify spec YAML, or a scenario file or built-in name"),
    ],
    json_out: Annotated[bool, typer.Option("--json", help="print JSON instead of tables")] = False,
    design: Annotated[bool, typer.Option("--design", help="search the gains")] = False,
    reach: Annotated[
        bool, typer.Option("--reach", help="compute the reachability certificate")
    ] = False,
    falsify: Annotated[
        bool,
        typer.Option(
            "--falsify", help="search the smallest obstacle speed with a violation (witness saved)"
        ),
    ] = False,
    out: Annotated[Path | None, typer.Option(help="folder for pictures and certify.json")] = None,
    write_gain: Annotated[
        bool,
        typer.Option(help="with --design and a scenario file: set its avoidance.gain"),
    ] = False,
    variants: Annotated[
        bool,
        typer.Option("--variants", help="with --reach: the certified speed of each LOS method"),
    ] = False,
    progress: Annotated[
        bool, typer.Option("--progress/--no-progress", help="progress bars on stderr")
    ] = True,
    fmt: FormatOption = FigureFormat.png,
    dpi: DpiOption = DEFAULT_DPI,
    refine_levels: Annotated[
        int | None,
        typer.Option(
            "--refine",
            min=0,
            max=3,
            help="with --reach: levels of refinement where the value jumps (spec reach.refine)",
        ),
    ] = None,
) -> None:
    """Check the thesis's theorem for SPEC (printed and corrected); optionally design the gains,
    compute the sound worst-case reachability certificate and falsify it."""
    from losavoid.io.atomic import dumps_strict
    from losavoid.io.outputs import OutputError, check_folder_target, os_problem

    try:
        if out is not None:
            check_folder_target(out)
        s, scenario = load_certify_input(spec)
        if refine_levels is not None:
            s = s.model_copy(update={"reach": s.reach.model_copy(update={"refine": refine_levels})})
        check_write_gain(spec, scenario, write_gain, design)
        with stage_progress(progress and (design or reach or falsify)) as sp:
            result = run_certify(
                s, design, reach, out, do_falsify=falsify, progress=sp, figure=(fmt.value, dpi)
            )
        if scenario is not None and speed_floor(scenario)[1]:
            result["speed_floor"] = speed_floor(scenario)[1]
        if certifies_nothing(result):
            names = SCENARIO_NAMES if scenario is not None else SPEC_NAMES
            k = result["reach"]["gain"] if "reach" in result else result["law"]["gain"]
            result["suggestions"] = suggest_changes(s, k, names)
        if variants and reach:
            from losavoid.certify.variants import variant_certificates

            r = result["reach"]
            result["variants"] = variant_certificates(s, r["gain"], r["max_speed_all_entries_safe"])
        refused = None
        if write_gain:
            try:
                result["wrote_gain"] = write_designed_gain(spec, result, s.obstacle_speed)
            except SpecError as err:
                refused = str(err)
                result["write_gain_refused"] = refused
        if out is not None:
            try:
                out.mkdir(parents=True, exist_ok=True)
                write_text(out / "certify.json", dumps_strict(result))
            except OSError as err:
                raise os_problem(err, out) from None
    except (SpecError, OutputError) as err:
        _fail(str(err))
    if json_out:
        typer.echo(json.dumps(result, indent=2))
    else:
        print_report(result, s)
        if out is not None:
            console.print(f"  wrote {escape(str(out / 'certify.json'))}", highlight=False)
    if refused:
        _fail(refused, code=1)


def print_report(result: dict, spec: CertifySpec) -> None:
    """The command's text output: the verdict in words first, then the detail."""
    console.print("[bold]Verdict[/]")
    for line in verdict_lines(result, spec):
        console.print(f"  {escape(line)}", highlight=False)
    console.print()
    console.print(conditions_table(result))
    console.print(
        f"p = {_num(result['p'])}, lambda_min(W) = {_num(result['lambda_min_W'])} "
        f"(at Vr = {_num(result['lambda_min_W_speed'])} m/s), lambda_max(P) = "
        f"{_num(result['lambda_max_P'])}, lambda_min(P) = {_num(result['lambda_min_P'])}, "
        f"gain bound = {_num(result['gain_bound'])} 1/s",
        highlight=False,
    )
    for v in ("as_printed", "corrected"):
        holds = result["holds"][v]
        verdict = "[green]holds[/]" if holds else "[red]does not hold[/]"
        admits = (
            f"admits Vo_max = {_num(result['vo_max_certified'][v])} m/s"
            if holds
            else "admits no obstacle (static ones included)"
        )
        console.print(f"theorem {v.replace('_', ' ')}: {verdict}; {admits}", highlight=False)
    console.print("[bold]proof gaps[/]")
    for g in result["gaps"]:
        mark = "[yellow]applies[/]" if g["applies"] else "does not apply"
        console.print(
            f"  {g['id']}. {escape(g['name'])}: {mark}: {escape(g['detail'])}", highlight=False
        )
    if "design" in result:
        t = Table(title="Designed gains (certified Vo_max, m/s; - : nothing certified)")
        for c in ("certificate", "Vo_max", "dense grid", "gains", "method"):
            t.add_column(c)
        for name, d in result["design"].items():
            gains = ", ".join(f"{k}={_num(v)}" for k, v in (d["law"] or {}).items()) or "none"
            value = _num(d["value"]) if d["law"] is not None else "-"
            t.add_row(name, value, _num(d["grid_value"]), gains, d["method"])
        console.print(t)
    if "wrote_gain" in result:
        w = result["wrote_gain"]
        console.print(
            f"wrote avoidance.gain = {w['gain']:.4g} 1/s to {escape(w['file'])}: certified for "
            f"{w['covers']}",
            highlight=False,
        )
    if "reach" in result:
        _print_reach(result["reach"])
    if "variants" in result:
        t = Table(title="Certified all-entry obstacle speed per LOS method (reachability)")
        for c in ("method", "Vo_max (m/s)", "certificate covers"):
            t.add_column(c)
        for v in result["variants"]:
            speed = v["max_obstacle_speed"]
            t.add_row(v["method"], "-" if speed is None else f"{speed:.4g}", v["covers"])
        console.print(t)
    if "falsify" in result:
        f = result["falsify"]
        w = f["witness"]
        if f["first_violation_speed"] is None:
            console.print(f"[bold]falsify:[/] no violation up to {_num(f['clean_speed'])} m/s")
        else:
            console.print(
                f"[bold]falsify:[/] first violation at Vo = {_num(f['first_violation_speed'])} "
                f"m/s (clean at {_num(f['clean_speed'])}); witness eta0 = {w['eta0']:.4f} rad, "
                f"min {w['min_distance']:.4f} m at t = {w['t_min']:.1f} s (replayed: "
                f"{f['witness_replay']['min_distance']:.4f} m), {f['runs']} runs",
                highlight=False,
            )
        for p in f.get("files", []):
            console.print(f"  wrote {escape(p)}", highlight=False)


def _print_reach(r: dict) -> None:
    """The reachability detail, each line saying which computation it comes from."""
    cells = r["max_speed_cell_abstraction"]
    b = r["barrier"]
    console.print(
        f"[bold]reachability, cell abstraction at the spec's Vo = {r['obstacle_speed']:.4g} "
        f"m/s:[/] {escape(r['headline'])}",
        highlight=False,
    )
    console.print(
        f"[bold]reachability, cell abstraction, largest all-entry speed:[/] {cells:.4g} m/s"
        if cells > 0 or r.get("static_certified")
        else "[bold]reachability, cell abstraction:[/] nothing certified",
        highlight=False,
    )
    if b["verified"]:
        margin = b.get("guaranteed_separation")
        extra = f", guaranteed separation {margin:.4g} m" if margin is not None else ""
        console.print(
            f"[bold]reachability, barrier curve, largest all-entry speed:[/] "
            f"{b['max_speed']:.4g} m/s{extra}",
            highlight=False,
        )
    else:
        console.print("[bold]reachability, barrier curve:[/] no curve verified", highlight=False)
    console.print(
        f"[bold]reachability (both):[/] {escape(r['headline_max_speed'])}", highlight=False
    )
    if "convergence" in r:
        c = r["convergence"]
        console.print(
            f"grid check: the guaranteed separation per entry angle at {c['fine']} cells and at "
            f"{c['coarse']} cells differ by at most {c['max_abs_entry_difference']:.3g} m "
            f"(a coarser grid is sound but more conservative; {r['seconds']:.1f} s at "
            f"{r['grid'][0]}x{r['grid'][1]})",
            highlight=False,
        )
    for p in r.get("pictures", []):
        console.print(
            f"  wrote {escape(p)} (cell abstraction at Vo = {r['obstacle_speed']:.4g} m/s)",
            highlight=False,
        )


def register(app: typer.Typer) -> None:
    """Add ``certify`` to the app."""
    app.command("certify")(certify_command)
