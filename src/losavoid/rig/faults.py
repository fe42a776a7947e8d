"""Fault injection for the rig: a pty proxy on the command link and a UDP relay for poses.

``LinkProxy`` sits between the runtime and the (virtual) robot: it opens the
robot's serial device, makes a fresh pseudo-terminal for the runtime, and
copies frames (split on the 0x00 delimiter) both ways, applying the active
faults to each frame. It also decodes the robot's TELEM frames for itself,
so wheel speeds are known with a timestamp on this machine's
``time.monotonic()`` even while the runtime is cut off or dead: that is how
stop latencies are measured. ``PoseRelay`` forwards the motion-capture
datagrams and stops on ``mocap-stop``.

Fault specs (``parse_fault``), T in s of scenario time (0 at ARM):

==================  ===============================================================
``link-cut@T``      from T on, nothing passes either way (a cable pulled)
``drop:P@T``        from T on, each frame either way is lost with probability P
``corrupt:P@T``     from T on, each frame either way gets one random bit flipped with
                    probability P
``forge@T``         at T, one CMD_VEL (full speed) signed with a wrong key, its seq far
                    ahead, is sent to the robot
``replay@T``        at T, a genuine frame recorded at least 0.5 s earlier is sent again
``mocap-stop@T``    from T on, no motion-capture datagram reaches the runtime
``mocap-freeze@T``  from T on, the relay sends the last datagram before T again in place of
                    each new one (a frozen pose stream that keeps arriving)
``kill-runtime@T``  at T the runtime process gets SIGKILL
==================  ===============================================================
"""

from __future__ import annotations

import contextlib
import math
import os
import random
import select
import socket
import threading
import time
import tty
from dataclasses import dataclass, field

from losavoid.robot import protocol

KINDS = (
    "link-cut",
    "drop",
    "corrupt",
    "forge",
    "replay",
    "mocap-stop",
    "mocap-freeze",
    "kill-runtime",
)
WITH_P = ("drop", "corrupt")


class FaultSpecError(ValueError):
    """A fault spec that cannot be parsed; one line."""


@dataclass(frozen=True)
class Fault:
    """One injected fault: kind, probability (drop/corrupt) and time (s, scenario time)."""

    kind: str
    t: float
    p: float = 0.0

    @property
    def label(self) -> str:
        return (
            f"{self.kind}:{self.p:g}@{self.t:g}"
            if self.kind in WITH_P
            else f"{self.kind}@{self.t:g}"
        )


def parse_fault(spec: str) -> Fault:
    """``KIND@T`` or ``KIND:P@T`` (module docstring) -> Fault; FaultSpecError otherwise."""
    head, sep, t_raw = spec.partition("@")
    if not sep:
        raise FaultSpecError(f"--fault {spec!r}: expected KIND@T (e.g. link-cut@8)")
    kind, _, p_raw = head.partition(":")
    if kind not in KINDS:
        raise FaultSpecError(f"--fault {spec!r}: unknown kind {kind!r} (known: {', '.join(KINDS)})")
    try:
        t = float(t_raw)
    except ValueError:
        t = -1.0
    if not (math.isfinite(t) and t >= 0):
        raise FaultSpecError(f"--fault {spec!r}: time {t_raw!r} must be a finite number >= 0 (s)")
    p = 0.0
    if kind in WITH_P:
        try:
            p = float(p_raw)
        except ValueError:
            p = -1.0
        if not 0 < p <= 1:
            raise FaultSpecError(f"--fault {spec!r}: {kind} needs P in (0, 1], as {kind}:0.2@T")
    elif p_raw:
        raise FaultSpecError(f"--fault {spec!r}: {kind} takes no probability")
    return Fault(kind, t, p)


@dataclass
class TelemSample:
    """A TELEM frame as the proxy saw it: receive time (s, monotonic) and the message."""

    t: float
    telem: protocol.Telem


@dataclass
class ProxyCounts:
    """Frames through the proxy, per direction (``to_robot``, ``to_runtime``) and fate."""

    to_robot: dict[str, int] = field(default_factory=dict)
    to_runtime: dict[str, int] = field(default_factory=dict)

    def add(self, direction: str, fate: str) -> None:
        d = getattr(self, direction)
        d[fate] = d.get(fate, 0) + 1


def _raw_fd(path: str) -> int:
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    with contextlib.suppress(Exception):
        tty.setraw(fd)
    return fd


class LinkProxy:
    """The fault-injecting pty proxy (module docstring). ``device`` is the runtime's end."""

    def __init__(self, robot_device: str, key: bytes | None, seed: int = 0):
        self.robot_fd = _raw_fd(robot_device)
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.device = os.ttyname(self.slave)
        self.key = key
        self.rng = random.Random(seed)
        self.counts = ProxyCounts()
        self.corrupted_at: list[tuple[float, str]] = []  # monotonic s, direction
        self.telem: list[TelemSample] = []
        self.sent: list[tuple[float, protocol.Frame]] = []  # genuine frames to the robot
        self.t_arm: float | None = None
        self.t_cut: float | None = None
        self.drop_p = 0.0
        self.corrupt_p = 0.0
        self._telem_rx = protocol.Receiver(key, direction=protocol.Direction.TO_HOST)
        self._cmd_rx = protocol.Receiver(key, direction=protocol.Direction.TO_ROBOT)
        self._bufs = {"to_robot": bytearray(), "to_runtime": bytearray()}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="link proxy")
        self._thread.start()

    # -- faults -------------------------------------------------------------
    def cut(self) -> None:
        self.t_cut = time.monotonic()

    def inject(self, data: bytes, what: str) -> None:
        """Write raw wire bytes to the robot (a forged or replayed frame)."""
        with self._lock:
            os.write(self.robot_fd, data)
        self.counts.add("to_robot", what)

    def forge(self) -> None:
        """One full-speed CMD_VEL under a wrong key, seq far ahead of the genuine stream."""
        last = self._cmd_rx.last_seq or 0
        wrong = bytes(b ^ 0x5A for b in (self.key or bytes(32)))
        frame = protocol.encode(
            protocol.CmdVel.from_si(2.0, 0.0, 1.0),
            min(last + 1000, protocol.SEQ_MAX),
            0,
            wrong,
            session=self._telem_rx.session or 0,
        )
        self.inject(frame, "forged")

    def replay(self, age: float = 0.5) -> bool:
        """Send again a genuine frame recorded ``age`` s ago or more; False if none yet."""
        now = time.monotonic()
        old = [f for t, f in self.sent if now - t >= age]
        if not old:
            return False
        f = old[-1]
        again = protocol.encode(
            f.message, f.seq, f.t_ms, self.key, robot=f.robot, session=f.session
        )  # the same bytes as the genuine frame
        self.inject(again, "replayed")
        return True

    # -- the copy loop --------------------------------------------------------
    def _frames(self, direction: str, data: bytes) -> list[bytes]:
        buf = self._bufs[direction]
        out = []
        for b in data:
            buf.append(b)
            if b == 0:
                out.append(bytes(buf))
                buf.clear()
        return out

    def _fate(self, direction: str, frame: bytes) -> bytes | None:
        if self.t_cut is not None:
            self.counts.add(direction, "cut")
            return None
        if self.drop_p and self.rng.random() < self.drop_p:
            self.counts.add(direction, "dropped")
            return None
        if self.corrupt_p and self.rng.random() < self.corrupt_p:
            b = bytearray(frame)
            i = self.rng.randrange(len(b) - 1)  # never the delimiter
            b[i] ^= 1 << self.rng.randrange(8)
            self.counts.add(direction, "corrupted")
            self.corrupted_at.append((time.monotonic(), direction))
            return bytes(b)
        self.counts.add(direction, "passed")
        return frame

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                r, _, _ = select.select([self.master, self.robot_fd], [], [], 0.05)
            except (OSError, ValueError):
                return
            now = time.monotonic()
            if self.master in r:
                data = self._read(self.master)
                for frame in self._frames("to_robot", data):
                    for f in self._cmd_rx.feed(frame):
                        self.sent.append((now, f))
                    out = self._fate("to_robot", frame)
                    if out is not None:
                        with self._lock, contextlib.suppress(OSError):
                            os.write(self.robot_fd, out)
            if self.robot_fd in r:
                data = self._read(self.robot_fd)
                for frame in self._frames("to_runtime", data):
                    for f in self._telem_rx.feed(frame):
                        if isinstance(f.message, protocol.Telem):
                            self.telem.append(TelemSample(now, f.message))
                            armed = f.message.state == protocol.State.ARMED
                            if armed and self.t_arm is None:
                                self.t_arm = now  # scenario time 0, as the runtime's
                    out = self._fate("to_runtime", frame)
                    if out is not None:
                        with contextlib.suppress(OSError):
                            os.write(self.master, out)

    @staticmethod
    def _read(fd: int) -> bytes:
        try:
            return os.read(fd, 4096)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:
            time.sleep(0.05)  # the other end is gone (runtime exited): keep serving the robot
            return b""

    def wheels_stopped_after(
        self, t0: float, eps_mm_s: float = 1.0, setpoint: bool = False
    ) -> tuple[float, float] | None:
        """The first TELEM at or after ``t0`` with both wheels at rest (measured speeds within
        ``eps_mm_s``; or, with ``setpoint``, the firmware's setpoint exactly zero): its receive
        time and the time since the TELEM before it (the measurement's resolution), both s."""
        prev = None
        for s in self.telem:
            tm = s.telem
            if setpoint:
                at_rest = tm.v_set_mm_s == 0 and tm.omega_set_mrad_s == 0
            else:
                at_rest = max(abs(tm.speed_left_mm_s), abs(tm.speed_right_mm_s)) <= eps_mm_s
            if s.t >= t0 and at_rest:
                return s.t, (s.t - prev if prev is not None else 0.0)
            prev = s.t
        return None

    def last_command_before(self, t0: float) -> float | None:
        """Monotonic time the last genuine CMD_VEL before ``t0`` went through."""
        times = [t for t, f in self.sent if t <= t0 and isinstance(f.message, protocol.CmdVel)]
        return times[-1] if times else None

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        for fd in (self.robot_fd, self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)


class PoseRelay:
    """Forwards motion-capture datagrams from ``listen`` to ``forward`` until stopped."""

    def __init__(self, forward_port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.dest = ("127.0.0.1", forward_port)
        self.stopped_at: float | None = None
        self.frozen_at: float | None = None
        self._last: bytes | None = None
        self.forwarded = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="pose relay")
        self._thread.start()

    def stop_forwarding(self) -> None:
        self.stopped_at = time.monotonic()

    def freeze(self) -> None:
        """From now on send the last datagram again in place of each new one."""
        self.frozen_at = time.monotonic()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.sock.recv(65535)
            except TimeoutError:
                continue
            except OSError:
                return
            if self.frozen_at is None or self._last is None:
                self._last = data
            else:
                data = self._last  # frozen: the same datagram, again and again
            if self.stopped_at is None:
                with contextlib.suppress(OSError):
                    self.sock.sendto(data, self.dest)
                    self.forwarded += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        self.sock.close()
