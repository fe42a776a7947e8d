"""Validated command-line option types: a number is parsed, checked finite and in range, once.

``typer``'s float accepts ``nan`` and ``inf`` and any magnitude; every numeric option that
reaches a loop, a timer or a buffer size goes through :class:`Bounded` instead
(``typer.Option(callback=bounded(...))``), so ``--duration nan``, ``--ttl inf`` or
``--rate 1e300`` end in one error line naming the option and the value (exit 2) before any
work. The bounds keep every accepted value within what the tools can do in minutes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Annotated, Any

import typer


class Bounded:
    """A rule for an option's value: a finite number in [lo, hi] (``lo_open`` / ``hi_open``:
    that end excluded). ``typer.Option(callback=bounded(...))``; a value outside is a usage
    error (one line, exit 2) naming the option, the value and the range."""

    def __init__(
        self,
        lo: float,
        hi: float,
        *,
        lo_open: bool = False,
        hi_open: bool = False,
        integer: bool = False,
        unit: str = "",
    ):
        self.lo, self.hi, self.lo_open, self.hi_open = lo, hi, lo_open, hi_open
        self.integer = integer
        self.unit = unit

    def range_text(self) -> str:
        left = "(" if self.lo_open else "["
        right = ")" if self.hi_open else "]"
        unit = f" {self.unit}" if self.unit else ""
        return f"{left}{self.lo:g}, {self.hi:g}{right}{unit}"

    def problem(self, value) -> str:
        """Why ``value`` is refused ('' if it is fine); None passes (an option not given)."""
        if value is None:
            return ""
        if isinstance(value, bool) or not isinstance(value, int | float):
            return f"{_shown(value)} is not a number (allowed {self.range_text()})"
        if not math.isfinite(value):
            return f"{value!r} is not finite (allowed {self.range_text()})"
        below = value <= self.lo if self.lo_open else value < self.lo
        above = value >= self.hi if self.hi_open else value > self.hi
        if below or above:
            return f"{value!r} is out of range (allowed {self.range_text()})"
        return ""


def bounded(lo: float, hi: float, **kw) -> Callable[[Any], Any]:
    """The option callback of :class:`Bounded` (typer wants a plain function); its rule is
    the function's ``rule``."""
    rule = Bounded(lo, hi, **kw)

    def callback(value: Any) -> Any:
        why = rule.problem(value)
        if why:
            raise typer.BadParameter(why)
        return value

    callback.rule = rule
    return callback


def _shown(value: object, limit: int = 40) -> str:
    text = repr(str(value))
    return text if len(text) <= limit else text[: limit - 3] + "..."


# the options of the robot commands, shared so each bound is written once
RATE = bounded(0.0, 1000.0, lo_open=True, unit="Hz")
START_DELAY = bounded(0.0, 3600.0, unit="s")
TTL = bounded(0.0, 65.535, lo_open=True, unit="s")  # the wire's ttl is u16 ms
POSE_AGE = bounded(0.0, 10.0, lo_open=True, unit="s")
POSE_LAG = bounded(0.0, 10.0, lo_open=True, unit="s")
DURATION = bounded(0.0, 86400.0, lo_open=True, unit="s")
SEED = bounded(0, 2**63 - 1, integer=True)
ROBOT_ID = bounded(0, 255, integer=True)
PORT = bounded(1, 65535, integer=True)
DPI = bounded(1, 2400, integer=True)
WORKERS = bounded(1, 256, integer=True)
BINS = bounded(1, 1000, integer=True)
LEVEL = bounded(0.0, 1.0, lo_open=True, hi_open=True)
DOMAIN_ID = bounded(0, 232, integer=True)  # DDS domain ids a ROS 2 node can use
TIMEOUT = bounded(0.0, 3600.0, lo_open=True, unit="s")


# ---- options the robot commands share (``losavoid robot`` and ``losavoid sil``) ----

ControlRate = Annotated[float, typer.Option(help="control rate, Hz", callback=RATE)]
StartDelay = Annotated[
    float, typer.Option(help="s of standing still before ARM", callback=START_DELAY)
]
CommandTtl = Annotated[float, typer.Option(help="s a velocity command stays valid", callback=TTL)]
ControlDuration = Annotated[
    float | None, typer.Option(help="s of control (default: the scenario's)", callback=DURATION)
]
