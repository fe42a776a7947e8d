"""The ``losavoid`` command line (typer)."""

from __future__ import annotations

import typer

app = typer.Typer(
    name="losavoid",
    help="Collision avoidance for unicycle robots from the line-of-sight angle alone.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

# --- subcommands registered by other modules (one import + one app.command line each) ---


def main() -> None:  # pragma: no cover - console entry
    app()
