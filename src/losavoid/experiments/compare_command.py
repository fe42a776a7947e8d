"""The ``losavoid compare`` command (registered in ``losavoid.cli``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

DEFAULT_METHODS = "los,los-ahead,los-side,los-near,los-size,orca,vo,cbf,apf,none"


def compare_command(
    suite: Annotated[str, typer.Option(help="named suite: smoke, standard or full")] = "standard",
    methods: Annotated[
        str, typer.Option(help="comma-separated methods (`none` is always run as the reference)")
    ] = DEFAULT_METHODS,
    out: Annotated[Path, typer.Option(help="output folder")] = Path("out/compare"),
    progress: Annotated[bool, typer.Option(help="show a progress bar")] = True,
) -> None:
    """Run methods over an encounter suite; write results.parquet, table.md and pictures to OUT.

    Resumable: run the same command again after an interruption.
    """
    from losavoid.cli import console, fail
    from losavoid.experiments.compare import run_compare
    from losavoid.experiments.suite import SUITES
    from losavoid.methods import UnknownMethodError, parse_method_list

    if suite not in SUITES:
        fail(f"--suite: unknown suite {suite!r} (known: {', '.join(SUITES)})")
    try:
        names = parse_method_list(methods)
    except UnknownMethodError as err:
        fail(f"--methods: {err}")
    run_compare(suite, names, out, progress=progress)
    console.print(f"wrote {out / 'results.parquet'}, {out / 'table.md'} and pictures")
