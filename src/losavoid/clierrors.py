"""The one way the command line reports an error or a warning: one plain line on stderr.

Messages are printed literally: rich markup in them is escaped, so a hint such as
``pip install 'losavoid[video]'`` reaches the user intact.
"""

from __future__ import annotations

from typing import NoReturn

import typer
from rich.console import Console
from rich.markup import escape

err_console = Console(stderr=True)


def fail(message: str, code: int = 2) -> NoReturn:
    """Print ``error: MESSAGE`` (markup-free) and exit with ``code`` (2: bad input)."""
    err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def warn(message: str) -> None:
    """Print ``warning: MESSAGE`` (markup-free) and carry on."""
    err_console.print(f"[yellow]warning:[/] {escape(message)}", highlight=False, soft_wrap=True)


def scenario_or_fail(name: str):
    """The validated scenario NAME (a built-in or a file), or one error line and exit 2."""
    from losavoid.scenario import ScenarioError, load_scenario

    try:
        return load_scenario(name)
    except ScenarioError as err:
        fail(str(err))
