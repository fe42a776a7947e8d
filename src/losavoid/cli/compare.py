"""The ``losavoid compare`` command (registered in ``losavoid.cli.app``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from losavoid.cli import option_types

DEFAULT_METHODS = "los,los-side,los-ttc,orca,vo,cbf,orca-cam,vo-cam,cbf-cam,none"
WORLD_METHODS = "los,los@ttc,los-ttc,orca,cbf,none"  # the default methods of a world suite
WORLD_SEEDS = 20


def compare_command(
    suite: Annotated[
        str,
        typer.Option(
            help="named suite (smoke, standard, full), a suite YAML file, or worlds:W1,W2 "
            "(swarm worlds, 20 seeds each: one row per robot, world, method and seed)"
        ),
    ] = "standard",
    methods: Annotated[
        str, typer.Option(help="comma-separated methods (`none` is always run as the reference)")
    ] = DEFAULT_METHODS,
    out: Annotated[Path, typer.Option(help="output folder")] = Path("out/compare"),
    workers: Annotated[
        int | None,
        typer.Option(
            help="run on a Dask LocalCluster of N worker processes", callback=option_types.WORKERS
        ),
    ] = None,
    scheduler: Annotated[
        str | None, typer.Option(help="run on an existing Dask cluster (tcp://HOST:PORT)")
    ] = None,
    progress: Annotated[bool, typer.Option(help="show a progress bar")] = True,
) -> None:
    """Run methods over an encounter suite; write results.parquet, table.md and pictures to OUT.

    Resumable: run the same command again after an interruption.
    """
    from losavoid.cli.errors import console, err_console, fail
    from losavoid.experiments.compare import run_compare
    from losavoid.experiments.suite import SuiteError, suite_from_name_or_file
    from losavoid.experiments.sweep_spec import SweepSpecError
    from losavoid.io.outputs import OutputError
    from losavoid.methods import UnknownMethodError, parse_method_list

    if workers is not None and scheduler is not None:
        fail("--workers and --scheduler: give one of them")
    if workers is not None and workers < 1:
        fail(f"--workers: must be >= 1 (got {workers})")
    if suite.startswith("worlds:"):  # a world suite: losavoid swarm compare's run and files
        from losavoid.cli.swarm import compare_command as worlds_compare

        if workers is not None or scheduler is not None:
            fail("--suite worlds:...: world suites run in this process (no --workers/--scheduler)")
        worlds_compare(suite.removeprefix("worlds:"), WORLD_METHODS if methods == DEFAULT_METHODS
                       else methods, WORLD_SEEDS, out, None)  # fmt: skip
        return
    try:
        spec = suite_from_name_or_file(suite)
    except SuiteError as err:
        fail(str(err))
    try:
        names = parse_method_list(methods)
    except UnknownMethodError as err:
        fail(f"--methods: {err}")
    try:
        run_compare(
            spec, names, out, progress=progress, workers=workers, scheduler=scheduler,
            note=lambda line: err_console.print(f"note: {line}", highlight=False, soft_wrap=True),
        )  # fmt: skip
    except (SuiteError, OutputError, SweepSpecError) as err:
        fail(str(err))
    except OSError as err:  # Dask's client: a scheduler that does not answer
        if scheduler is None:
            raise
        fail(f"--scheduler {scheduler}: {err}")
    except KeyboardInterrupt:
        err_console.print(
            f"interrupted: complete chunks are kept in {out}/parts; run the same command to finish",
            highlight=False,
        )
        raise typer.Exit(130) from None
    console.print(f"wrote {out / 'results.parquet'}, {out / 'table.md'} and pictures")


def register(app: typer.Typer) -> None:
    """Add ``compare`` to the app."""
    app.command("compare")(compare_command)
