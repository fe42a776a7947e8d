"""``losavoid sweep`` and ``losavoid sweep-plot`` (registered in losavoid.cli.app).

Bad input ends with one line on stderr naming the field, exit code 2; Ctrl-C
ends with exit code 130 and leaves only complete chunks (``--resume`` goes on).
"""

from __future__ import annotations

import signal
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from losavoid.cli import option_types
from losavoid.cli.errors import fail as _fail
from losavoid.cli.options import DpiOption, FormatOption
from losavoid.viz.figures import DEFAULT_DPI, FigureFormat, save_figure

_err = Console(stderr=True)
_out = Console()


def _terminate(signum, frame) -> None:
    """SIGTERM: stop like Ctrl-C (workers ended, complete chunks kept)."""
    raise KeyboardInterrupt


def sweep_command(
    spec: Annotated[Path, typer.Argument(help="sweep YAML file (see docs/sweeps.md)")],
    out: Annotated[Path, typer.Option("--out", help="results Parquet file, one row per trial")],
    workers: Annotated[
        int | None,
        typer.Option(
            help="run on a Dask LocalCluster of N worker processes", callback=option_types.WORKERS
        ),
    ] = None,
    scheduler: Annotated[
        str | None, typer.Option(help="run on an existing Dask cluster (tcp://HOST:PORT)")
    ] = None,
    processes: Annotated[
        int | None,
        typer.Option(
            help="local processes (default 1: this process, the engine on every core)",
            callback=option_types.WORKERS,
        ),
    ] = None,
    resume: Annotated[bool, typer.Option(help="keep chunks already written; run the rest")] = False,
    progress: Annotated[bool, typer.Option(help="show a progress bar")] = True,
) -> None:
    """Run a seeded Monte Carlo sweep into one Parquet file."""
    from losavoid.experiments.sweep import ChunkStore, load_plan, run_sweep
    from losavoid.experiments.sweep_spec import SweepSpecError

    if workers is not None and scheduler is not None:
        _fail("--workers and --scheduler: give one of them")
    if processes is not None and (workers is not None or scheduler is not None):
        _fail("--processes is for local runs: give it or --workers/--scheduler, not both")
    for name, value in (("--workers", workers), ("--processes", processes)):
        if value is not None and value < 1:
            _fail(f"{name}: must be >= 1 (got {value})")
    from losavoid.io.outputs import OutputError, check_file_target

    try:
        check_file_target(out)
        plan = load_plan(spec)
    except (SweepSpecError, OutputError) as err:
        _fail(str(err))
    store = ChunkStore(out, plan)
    from losavoid.cli.errors import warn
    from losavoid.experiments.sweep_warnings import sweep_warnings

    for line in sweep_warnings(plan):
        warn(line)
    _out.print(
        f"sweep {plan.spec.name!r}: {plan.n_points} point(s) x {plan.spec.trials} trials = "
        f"{plan.n_trials} trials in {plan.n_chunks} chunk(s)",
        highlight=False,
    )
    previous = signal.signal(signal.SIGTERM, _terminate)  # stop workers, keep chunks
    try:
        res = run_sweep(
            plan,
            out,
            processes=processes,
            workers=workers,
            scheduler=scheduler,
            resume=resume,
            progress=progress,
            note=lambda line: _err.print(f"note: {line}", highlight=False, soft_wrap=True),
        )
    except OutputError as err:
        _fail(str(err))
    except SweepSpecError as err:
        msg = str(err)
        _fail(msg if msg.startswith(str(spec)) else f"{spec}: {msg}")
    except OSError as err:  # Dask's client: a scheduler that does not answer
        if scheduler is None:
            raise
        _fail(f"--scheduler {scheduler}: {err}")
    except KeyboardInterrupt:
        n = len(store.done())
        _err.print(
            f"interrupted: {n} of {plan.n_chunks} chunks are complete in {store.dir}; "
            "run the same command with --resume to finish",
            highlight=False,
        )
        raise typer.Exit(130) from None
    finally:
        signal.signal(signal.SIGTERM, previous)
    from losavoid.experiments.sweep import format_rate

    rate = f", {format_rate(res.trials_per_second)} trials/s" if res.computed_trials else ""
    _out.print(
        f"wrote {res.path} (sweep {plan.digest}, {res.n_trials} rows; "
        f"computed {res.computed_trials} trials "
        f"in {res.seconds:.1f} s{rate})",
        highlight=False,
    )


def sweep_plot_command(
    results: Annotated[Path, typer.Argument(help="Parquet file written by `losavoid sweep`")],
    x: Annotated[str, typer.Option("--x", help="parameter on the x axis")],
    metric: Annotated[
        str, typer.Option(help="metric column (booleans: a rate)")
    ] = "safety_violation",
    y: Annotated[str | None, typer.Option("--y", help="second parameter")] = None,
    kind: Annotated[str, typer.Option(help="with --y: heatmap or lines")] = "heatmap",
    bins: Annotated[
        int | None,
        typer.Option(help="bin continuous parameters into N", callback=option_types.BINS),
    ] = None,
    level: Annotated[
        float, typer.Option(help="confidence level of the intervals", callback=option_types.LEVEL)
    ] = 0.95,
    out: Annotated[
        Path | None, typer.Option(help="picture (.png/.pdf/.svg; default RESULTS.FORMAT)")
    ] = None,
    csv: Annotated[Path | None, typer.Option(help="also save the summary table")] = None,
    fmt: FormatOption = FigureFormat.png,
    dpi: DpiOption = DEFAULT_DPI,
) -> None:
    """Plot a metric's mean (or rate) against one or two parameters, with intervals."""
    import pandas as pd

    from losavoid.experiments.sweep_stats import summarize
    from losavoid.viz.sweep_plots import plot_sweep_summary

    if not results.is_file():
        _fail(f"{results}: no such file")
    if not 0.0 < level < 1.0:
        _fail(f"--level: must be in (0, 1) (got {level})")
    if kind not in ("heatmap", "lines"):
        _fail(f"--kind: expected heatmap or lines (got {kind!r})")
    out = out or results.with_suffix(f".{fmt.value}")
    if out.suffix.lstrip(".").lower() not in FigureFormat.__members__:
        _fail(f"--out: unknown picture format {out.suffix!r} (use .png, .pdf or .svg)")
    df = pd.read_parquet(results)
    for opt, col in (("--x", x), ("--y", y), ("--metric", metric)):
        if col is not None and col not in df.columns:
            _fail(f"{opt}: no column {col!r} in {results} (columns: {', '.join(df.columns)})")
    from losavoid.experiments.sweep import read_sweep_metadata

    summary = summarize(df, x, metric, y=y, level=level, bins=bins)
    meta = read_sweep_metadata(results) or {}
    name = meta.get("spec", {}).get("name", results.stem)
    title = f"{name}: {len(df):,} trials" if meta else results.stem
    pooled = [p for p in meta.get("parameters", []) if p not in (x, y)]
    dsf = meta.get("base_scenario", {}).get("safety_distance")
    fig = plot_sweep_summary(summary, kind=kind, title=title, pooled=pooled, safety_distance=dsf)
    from losavoid.io.atomic import write_text

    try:
        save_figure(fig, out, dpi=dpi)
        if csv is not None:
            write_text(csv, summary.to_csv(index=False))
    except OSError as err:
        _fail(f"{err.filename or out}: cannot write: {err.strerror or err}")
    _out.print(f"wrote {out}", highlight=False)


def register(app: typer.Typer) -> None:
    """Add ``sweep`` and ``sweep-plot`` to the app."""
    app.command("sweep")(sweep_command)
    app.command("sweep-plot")(sweep_plot_command)
