"""Pose freshness: a pose counts as new only if its capture stamp makes progress that fits its
arrival.

The receive time alone says when a datagram came, not when its pose was captured: a relay that
repeats one datagram, or delivers poses late or out of order, keeps the receive time fresh while
the pose is stale. So every pose source (LSMC UDP, NatNet, motioncapture, ROS 2, replay) passes
each body's samples through :class:`BodyFreshness` before storing them, and keeps only those that

1. advance: the capture time goes up (and the frame number, where the source has one, goes up
   by 1 .. 32767 modulo 65536: LSMC's u16 frame number wraps). A sample that does not is
   ``repeated`` (same stamp) or ``reordered`` (older);
2. do not jump ahead: capture progress since the last kept sample exceeds the arrival progress
   by at most ``max_lag`` s (``jumps ahead``; a capture clock restarted mid-run lands here and
   then as reordered);
3. are not late: the sample's one-way delay exceeds the smallest seen so far by at most
   ``max_lag`` s, where that smallest delay is let to grow by ``clock_tolerance`` s per second
   (the two clocks' drift): ``delayed``.

The capture clock is the sender's: only differences of it are ever compared with differences
of the receive clock (progress and inter-arrival), never one clock's reading with the other's.

A refused sample is counted and never replaces the stored pose, so that pose ages by its own
receive time, and the runtime's ``max_pose_age`` check stops the robot, naming the cause
(:meth:`BodyFreshness.cause`): a frozen or repeating stream, one delivered late, one going
backwards. One duplicate or reordered datagram among fresh ones is dropped, not a fault. A
source without capture stamps (the ``motioncapture`` binding gives none: its capture time is
the receive time) gets only the age check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

FRAME_MOD = 1 << 16
FRAME_WINDOW = 1 << 15


@dataclass(frozen=True)
class FreshnessRules:
    """Thresholds: ``max_lag`` (s) and ``clock_tolerance`` (s per s of arrival time)."""

    max_lag: float = 0.1
    clock_tolerance: float = 1e-3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_lag) and 0 < self.max_lag <= 10.0):
            raise ValueError(f"max_lag: {self.max_lag!r} s is not in (0, 10]")
        if not (math.isfinite(self.clock_tolerance) and 0 <= self.clock_tolerance <= 0.01):
            raise ValueError(f"clock_tolerance: {self.clock_tolerance!r} is not in [0, 0.01]")


def frame_advances(frame: int, last: int) -> bool:
    """True if u16 frame number ``frame`` is 1 .. 32767 ahead of ``last`` (modulo 65536)."""
    return 0 < (frame - last) % FRAME_MOD < FRAME_WINDOW


@dataclass
class BodyFreshness:
    """One body's freshness state (module docstring); :meth:`admit` says if a sample is new."""

    rules: FreshnessRules = field(default_factory=FreshnessRules)
    capture: float | None = None  # of the last kept sample, s (sender's clock)
    receive: float | None = None  # of the last kept sample, s (this machine's clock)
    frame: int | None = None
    floor: float = math.inf  # the smallest one-way delay seen (plus drift), s
    refused: dict[str, int] = field(default_factory=dict)  # since the last kept sample
    total: dict[str, int] = field(default_factory=dict)  # over the whole stream
    last_refusal: str = ""

    def admit(self, capture: float, receive: float, frame: int | None = None) -> bool:
        """True (and the state moves) if the sample is new; else False, counted by cause."""
        why = self._problem(capture, receive, frame)
        if why:
            kind = why.split(":", 1)[0]
            self.refused[kind] = self.refused.get(kind, 0) + 1
            self.total[kind] = self.total.get(kind, 0) + 1
            self.last_refusal = why
            return False
        delay = receive - capture
        if self.receive is not None:
            self.floor += self.rules.clock_tolerance * (receive - self.receive)
        self.floor = min(self.floor, delay)
        self.capture, self.receive, self.frame = capture, receive, frame
        self.refused.clear()
        self.last_refusal = ""
        return True

    def _problem(self, capture: float, receive: float, frame: int | None) -> str:
        if not math.isfinite(capture):
            return f"reordered: capture time {capture!r}"
        if self.capture is None:
            return ""
        dc = capture - self.capture
        if dc == 0.0:
            return f"repeated: capture time {capture:.3f} s did not advance"
        if dc < 0.0:
            return f"reordered: capture time went back {-dc:.3f} s"
        if frame is not None and self.frame is not None and not frame_advances(frame, self.frame):
            return f"repeated: frame number {frame} did not advance from {self.frame}"
        lag = self.rules.max_lag
        if dc - (receive - self.receive) > lag:
            return (
                f"jumps ahead: capture time advanced {dc:.3f} s in "
                f"{receive - self.receive:.3f} s of arrivals"
            )
        floor = self.floor + self.rules.clock_tolerance * (receive - self.receive)
        late = (receive - capture) - floor
        if late > lag:
            return f"delayed: {late:.3f} s later than the stream's progress allows (max {lag:g})"
        return ""

    def cause(self) -> str:
        """Why samples were refused since the last kept one ('' if none was)."""
        if not self.refused:
            return ""
        counts = ", ".join(f"{n} {k}" for k, n in sorted(self.refused.items()))
        return f"{counts} since the last fresh pose (last: {self.last_refusal})"
