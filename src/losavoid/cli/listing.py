"""``losavoid scenarios`` and ``losavoid schemes``: what is built in, listed."""

from __future__ import annotations

import typer

from losavoid.cli.errors import console
from losavoid.scenario import builtin_names, load_scenario


def scenarios() -> None:
    """List the built-in scenarios."""
    names = builtin_names()
    width = max(len(n) for n in names)
    for name in names:
        console.print(
            f"{name:<{width}}  {load_scenario(name).description}", highlight=False, soft_wrap=True
        )


def schemes() -> None:
    """List the URL schemes of robot links (--link), pose sources (--mocap) and cameras
    (--camera), with an example and what each does (losavoid.io.urls)."""
    from losavoid.io.urls import listing

    console.print(listing(), end="", highlight=False, soft_wrap=True, markup=False)


def register(app: typer.Typer) -> None:
    """Add ``scenarios`` and ``schemes`` to the app."""
    app.command()(scenarios)
    app.command()(schemes)
