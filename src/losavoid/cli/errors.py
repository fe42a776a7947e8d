"""The one way the command line reports an error or a warning: one plain line on stderr.

Messages are printed literally: rich markup in them is escaped, so a hint such as
``pip install 'losavoid[video]'`` reaches the user intact.
"""

from __future__ import annotations

from typing import NoReturn

import typer
import typer.core

try:  # the click typer runs on: its own copy in newer typer releases
    from typer import _click as click
except ImportError:  # pragma: no cover - older typer on the installed click
    import click
from rich.console import Console
from rich.markup import escape

console = Console()  # what the commands print (standard output)
err_console = Console(stderr=True)


class Failed(SystemExit):
    """The exit :func:`fail` raises: a ``SystemExit``, so no ``except Exception`` (nor typer's
    ``Exit``, a RuntimeError, caught with the errors around it) can catch it and report it a
    second time as ``error: 2``."""

    @property
    def exit_code(self) -> int:
        return int(self.code)


def fail(message: str, code: int = 2) -> NoReturn:
    """Print ``error: MESSAGE`` (markup-free) and exit with ``code`` (2: bad input)."""
    err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    raise Failed(code)


# option -> what to write instead, for options a command no longer takes (command modules add
# theirs); a usage error naming one of them says so on the same line
REPLACED_OPTIONS: dict[str, str] = {}


def _replacement_hint(err: click.ClickException) -> str:
    name = getattr(err, "option_name", None)
    if isinstance(err, click.exceptions.NoSuchOption) and name in REPLACED_OPTIONS:
        return f"; {name} is now {REPLACED_OPTIONS[name]}"
    if isinstance(err, click.exceptions.BadOptionUsage) and name in REPLACED_OPTIONS:
        return f" ({REPLACED_OPTIONS[name]})"
    return ""


class OneLineErrors(typer.core.TyperGroup):
    """The app's command group: a usage error (a bad or missing option) is one ``error:`` line
    naming the command and the option, exit 2, instead of a framed usage box."""

    def main(self, *args, **kwargs):
        import sys

        kwargs["standalone_mode"] = False
        try:
            rv = super().main(*args, **kwargs)
        except click.exceptions.NoArgsIsHelpError as err:
            typer.echo(err.ctx.get_help())
            sys.exit(0)
        except click.ClickException as err:
            ctx = getattr(err, "ctx", None)
            where = f"{ctx.command_path}: " if ctx is not None else ""
            line = " ".join(err.format_message().split()) + _replacement_hint(err)
            err_console.print(
                f"[bold red]error:[/] {escape(where + line)}", highlight=False, soft_wrap=True
            )
            sys.exit(err.exit_code)
        except typer.Abort:
            err_console.print("[bold red]error:[/] aborted", highlight=False)
            sys.exit(1)
        sys.exit(rv if isinstance(rv, int) else 0)


def warn(message: str) -> None:
    """Print ``warning: MESSAGE`` (markup-free) and carry on."""
    err_console.print(f"[yellow]warning:[/] {escape(message)}", highlight=False, soft_wrap=True)


def key_or_fail(path) -> bytes | None:
    """The shared link key in the file ``path`` (hex text; None: no key), or one error line
    and exit 2 (``losavoid.robot.protocol.load_key`` says what is wrong with it)."""
    if path is None:
        return None
    from losavoid.robot.protocol import load_key

    try:
        return load_key(str(path))
    except ValueError as err:
        fail(str(err))


def scenario_or_fail(name: str):
    """The validated scenario NAME (a built-in or a file), or one error line and exit 2."""
    from losavoid.scenario import ScenarioError, load_scenario

    try:
        return load_scenario(name)
    except ScenarioError as err:
        fail(str(err))
