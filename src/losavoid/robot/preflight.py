"""Checks of a robot run that are not the control loop: start pose, arena fence, link budget.

* :func:`start_pose_problem`: before ARM the robot must stand at the scenario's start
  within a position and a heading tolerance, or the run is refused with what to do;
* :class:`Geofence`: the arena's rectangle; a robot pose outside it (less ``margin``) ends
  the run with an e-stop;
* :func:`link_budget`: whether a serial or XBee link's baud rate carries the commands and the
  telemetry at the configured rates (8N1: 10 bits a byte on the wire), for a warning before
  the run.

Units: m, rad, Hz, bit/s. The runtime calls the first two (``runtime.Runtime``); the CLI the
third.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from losavoid.geometry import wrap_angle
from losavoid.robot import protocol

BITS_PER_BYTE = 10  # 8N1: a start bit, 8 data bits, a stop bit
XBEE_API_OVERHEAD = 18  # bytes an XBee API transmit request adds to each frame (0x10 frame)
MAX_LOAD = 0.5  # a link above half its capacity queues frames behind retries and bursts


def start_pose_problem(
    x: float,
    y: float,
    heading: float,
    start: tuple[float, float, float],
    position_tolerance: float,
    heading_tolerance: float,
) -> str:
    """'' if the pose is within the tolerances (m, rad) of ``start``, else what to do."""
    dx, dy = x - start[0], y - start[1]
    off = math.hypot(dx, dy)
    turn = abs(float(wrap_angle(heading - start[2])))
    if off <= position_tolerance and turn <= heading_tolerance:
        return ""
    return (
        f"robot at ({x:.2f}, {y:.2f}) m heading {math.degrees(heading):.0f} deg is {off:.2f} m and "
        f"{math.degrees(turn):.0f} deg from the scenario's start ({start[0]:.2f}, {start[1]:.2f}) "
        f"m heading {math.degrees(start[2]):.0f} deg (tolerance {position_tolerance:g} m, "
        f"{math.degrees(heading_tolerance):.0f} deg): place it at the start, or pass "
        "--start-tolerance"
    )


@dataclass(frozen=True)
class Geofence:
    """The arena's rectangle (m, the capture system's frame); poses within ``margin`` of an
    edge count as outside (the robot's size and its stopping distance)."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float
    margin: float = 0.0

    @classmethod
    def parse(cls, text: str, margin: float = 0.0) -> Geofence:
        """``XMIN,YMIN,XMAX,YMAX`` (m). Raises ValueError naming the value."""
        try:
            vals = [float(v) for v in text.split(",")]
        except ValueError:
            vals = []
        if len(vals) != 4 or not all(math.isfinite(v) for v in vals):
            raise ValueError(f"--arena: {text!r}: expected XMIN,YMIN,XMAX,YMAX in metres")
        x0, y0, x1, y1 = vals
        if not (x1 - x0 > 2 * margin and y1 - y0 > 2 * margin):
            raise ValueError(
                f"--arena: {text!r}: XMAX > XMIN and YMAX > YMIN by more than twice the margin"
            )
        return cls(x0, y0, x1, y1, margin)

    def problem(self, x: float, y: float) -> str:
        """'' inside, else the one line the e-stop gives."""
        m = self.margin
        if self.x_min + m <= x <= self.x_max - m and self.y_min + m <= y <= self.y_max - m:
            return ""
        return (
            f"robot at ({x:.2f}, {y:.2f}) m left the arena [{self.x_min:g}, {self.x_max:g}] x "
            f"[{self.y_min:g}, {self.y_max:g}] m (margin {m:g} m)"
        )

    def contains_path(self, xs, ys) -> bool:
        """True if every point of a path (m) lies inside the fence."""
        return all(not self.problem(float(x), float(y)) for x, y in zip(xs, ys, strict=True))


@dataclass(frozen=True)
class LinkBudget:
    """What a link must carry (bit/s) at the configured rates, and what it can."""

    command_bps: float
    telem_bps: float
    capacity_bps: float | None  # None: not a serial line (UDP)

    def warning(self) -> str:
        """'' when the link carries both directions below MAX_LOAD of its capacity."""
        if self.capacity_bps is None:
            return ""
        need = max(self.command_bps, self.telem_bps)  # each direction has the full baud
        if need <= MAX_LOAD * self.capacity_bps:
            return ""
        return (
            f"the link's {self.capacity_bps:.0f} baud cannot carry the traffic: commands need "
            f"{self.command_bps / 1000:.1f} kbit/s and telemetry {self.telem_bps / 1000:.1f} "
            f"kbit/s (keep each under {100 * MAX_LOAD:.0f} % of the baud): raise the baud "
            "(115200 on both radios), lower --rate or the firmware's telem_period_ms"
        )


def link_budget(
    url: str, command_rate: float, telem_period_ms: float, key: bytes | None
) -> LinkBudget:
    """The budget of the link ``url`` for CMD_VEL at ``command_rate`` Hz and TELEM every
    ``telem_period_ms`` (signed with ``key``, as sent)."""
    from losavoid.robot import links
    from losavoid_fw import core

    u = links.parse_link_url(url)
    sender = protocol.Sender(key)
    cmd = len(sender.encode(protocol.CmdVel(1000, 1000, 200), 123456))
    telem = len(core.Firmware(key=key).telem(123456))  # what the firmware sends
    extra = XBEE_API_OVERHEAD if u.scheme == "xbee" else 0
    command_bps = (cmd + extra) * BITS_PER_BYTE * command_rate
    telem_bps = (telem + extra) * BITS_PER_BYTE * 1000.0 / telem_period_ms
    if u.scheme == "udp":
        return LinkBudget(command_bps, telem_bps, None)
    default = links.XBEE_DEFAULT_BAUD if u.scheme == "xbee" else links.DEFAULT_BAUD
    baud = links._baud(u, default)
    return LinkBudget(command_bps, telem_bps, float(baud))
