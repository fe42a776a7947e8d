"""Options the commands share, spelled and defaulted once (docs/cli.md), and the help's look.

* ``FormatOption``, ``DpiOption``: every command that draws figures takes ``--format
  png|pdf|svg`` and ``--dpi`` (default :data:`losavoid.viz.figures.DEFAULT_DPI`).
* ``SeedOption``: ``--seed``, the root of every random draw of a run.
* Typer (0.29, with click 8.2+) shows a value type ``<bool>`` beside every on/off flag, even
  ``--help`` and ``--version``, which take no value; importing this module hides the type of
  flags (``--animate --no-animate`` and its default, nothing to type after it).
* :func:`scenario_first`: the robot-side commands once took ``--scenario FILE`` where ``run``
  and ``certify`` take the scenario as their first argument; both spellings now work there, the
  old one with a warning.
"""

from __future__ import annotations

from typing import Annotated

import typer
from typer.core import TyperCommand, TyperOption

from losavoid.cli import option_types
from losavoid.viz.figures import DEFAULT_DPI, FigureFormat

FormatOption = Annotated[
    FigureFormat, typer.Option("--format", help="figure file format", case_sensitive=False)
]
DpiOption = Annotated[
    int,
    typer.Option(
        help=f"figure resolution, dots per inch (default {DEFAULT_DPI})", callback=option_types.DPI
    ),
]
SeedOption = Annotated[
    int,
    typer.Option(
        help="seed of every random draw (noise, disturbances)", callback=option_types.SEED
    ),
]

_display_type_rich = TyperOption.display_type_rich


def _flag_type(self: TyperOption, ctx) -> str | None:
    """No value type for a flag (it takes no value); the usual type for any other option."""
    if self.is_flag:
        return None
    return _display_type_rich(self, ctx)


TyperOption.display_type_rich = _flag_type


class ScenarioFirstCommand(TyperCommand):
    """A command with a ``--scenario`` option that also takes the scenario as its first
    argument, as ``run`` and ``certify`` do; ``--scenario FILE`` still works, with a warning."""

    def parse_args(self, ctx, args: list[str]) -> list[str]:
        args = list(args)
        if "--scenario" in args or any(a.startswith("--scenario=") for a in args):
            from losavoid.cli.errors import warn

            warn(
                f"--scenario is deprecated in `losavoid {ctx.info_name}`: give the scenario "
                f"first, as in `losavoid {ctx.info_name} SCENARIO ...` (and in run, certify)"
            )
        else:
            i = self._first_bare_word(args)
            if i is not None:
                args = [*args[:i], "--scenario", *args[i:]]
        return super().parse_args(ctx, args)

    def _first_bare_word(self, args: list[str]) -> int | None:
        """Index of the first argument that is neither an option nor an option's value."""
        takes_value = {
            o: not getattr(p, "is_flag", False)
            for p in self.params
            for o in (*getattr(p, "opts", ()), *getattr(p, "secondary_opts", ()))
        }
        i = 0
        while i < len(args):
            a = args[i]
            if a == "--":
                return i + 1 if i + 1 < len(args) else None
            if a.startswith("-") and a != "-":
                i += 2 if takes_value.get(a, False) and "=" not in a else 1
                continue
            return i
        return None

    def collect_usage_pieces(self, ctx) -> list[str]:
        """``Usage: losavoid sil SCENARIO [OPTIONS]``: the spelling to use first."""
        return ["SCENARIO", *super().collect_usage_pieces(ctx)]


def scenario_first(app: typer.Typer) -> None:
    """Make every registered command with a ``--scenario`` option a :class:`ScenarioFirstCommand`
    (called once, after every command is registered)."""
    import inspect

    for info in app.registered_commands:
        params = inspect.signature(info.callback).parameters if info.callback else {}
        ann = str(params["scenario"].annotation) if "scenario" in params else ""
        takes_option = "Option(" in ann or "OptionInfo" in ann
        if takes_option and info.cls in (None, TyperCommand):
            info.cls = ScenarioFirstCommand
