"""The ``losavoid`` command line (typer): the app, and every command group registered on it.

Each group is one module of this package with a ``register(app)`` function; nothing outside
``losavoid.cli`` imports the command line. Bad input ends with one line on stderr naming the
field and value, exit code 2 (``losavoid.cli.errors``).
"""

from __future__ import annotations

from typing import Annotated

import typer

from losavoid.cli.errors import OneLineErrors
from losavoid.cli.options import scenario_first

app = typer.Typer(
    name="losavoid",
    help="Collision avoidance for unicycle robots from the line-of-sight angle alone.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    cls=OneLineErrors,
)


def _version(value: bool) -> None:
    if value:
        from losavoid import __version__

        typer.echo(f"losavoid {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="print the version"),
    ] = False,
) -> None:
    """Collision avoidance for unicycle robots from the line-of-sight angle alone."""


def _register_all() -> None:
    """Every command group, in the order ``losavoid --help`` lists them."""
    from losavoid.cli import (
        calibrate,
        certify,
        compare,
        listing,
        robot,
        ros2,
        run,
        swarm,
        sweep,
    )

    for group in (run, listing, sweep, certify, compare, calibrate, ros2, robot, swarm):
        group.register(app)
    scenario_first(app)  # the scenario first in every command (old --scenario still works)


_register_all()


def main() -> None:  # pragma: no cover - console entry
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
