"""The UDP motion-capture datagram ("LSMC"): one datagram per capture frame, every body in it.

Sent by the virtual robot and read by the PC side's UDP pose source; a lab can bridge its own
motion-capture system to it. Little-endian throughout.

Header, ``<4sBBHd`` (16 bytes):

======  ====  =========  ==============================================
offset  size  field      meaning
======  ====  =========  ==============================================
0       4     magic      ``b"LSMC"``
4       1     version    u8, 1
5       1     count      u8, number of bodies that follow (0 .. 255)
6       2     frame      u16, capture frame number, +1 per frame, wraps
8       8     t          f64, capture time (s, the sender's clock)
======  ====  =========  ==============================================

Then ``count`` bodies, ``<16sB7xdddd`` (56 bytes each):

======  ====  =========  ==============================================================
offset  size  field      meaning
======  ====  =========  ==============================================================
0       16    name       UTF-8, NUL-padded (e.g. ``robot``, ``obstacle_0``); unique
16      1     valid      u8, 1 if the body was tracked in this frame, 0 if not
17      7     (pad)      zero
24      8     x          f64, m, world frame
32      8     y          f64, m
40      8     z          f64, m
48      8     yaw        f64, rad, CCW from the world x axis
======  ====  =========  ==============================================================

A datagram's size must be exactly ``16 + 56 * count`` bytes; at most 255 bodies.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

MAGIC = b"LSMC"
VERSION = 1
HEADER = struct.Struct("<4sBBHd")
BODY = struct.Struct("<16sB7xdddd")
NAME_BYTES = 16
MAX_BODIES = 255


class DatagramError(ValueError):
    """A datagram that is not a valid LSMC datagram; the message names the field and value."""


@dataclass(frozen=True)
class Body:
    """One rigid body: name, tracked flag, position (m) and yaw (rad, CCW from world x)."""

    name: str
    valid: bool
    x: float
    y: float
    z: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class MocapFrame:
    """One capture frame: frame number (u16), capture time (s) and the bodies."""

    frame: int
    t: float
    bodies: tuple[Body, ...]

    def body(self, name: str) -> Body | None:
        """The body called ``name``, or None."""
        for b in self.bodies:
            if b.name == name:
                return b
        return None


def _name_bytes(name: str) -> bytes:
    raw = name.encode("utf-8")
    if not raw or len(raw) > NAME_BYTES or b"\x00" in raw:
        raise DatagramError(f"body name: {name!r} must be 1 .. 16 UTF-8 bytes without NUL")
    return raw


def encode(frame: MocapFrame) -> bytes:
    """The datagram for ``frame``. Raises DatagramError on a field that does not fit."""
    if not 0 <= frame.frame <= 0xFFFF:
        raise DatagramError(f"frame: {frame.frame} is not in 0 .. 65535")
    if len(frame.bodies) > MAX_BODIES:
        raise DatagramError(f"count: {len(frame.bodies)} bodies (at most {MAX_BODIES})")
    names = [b.name for b in frame.bodies]
    if len(set(names)) != len(names):
        raise DatagramError(f"body name: duplicate in {names}")
    parts = [HEADER.pack(MAGIC, VERSION, len(frame.bodies), frame.frame, frame.t)]
    for b in frame.bodies:
        parts.append(BODY.pack(_name_bytes(b.name), 1 if b.valid else 0, b.x, b.y, b.z, b.yaw))
    return b"".join(parts)


def decode(data: bytes) -> MocapFrame:
    """Parse one datagram. Raises DatagramError naming the first bad field.

    A body whose coordinates are not finite is returned with ``valid`` False.
    """
    if len(data) < HEADER.size:
        raise DatagramError(f"length: {len(data)} bytes (a header is {HEADER.size})")
    magic, version, count, frame_no, t = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise DatagramError(f"magic: {magic!r} (expected {MAGIC!r})")
    if version != VERSION:
        raise DatagramError(f"version: {version} (expected {VERSION})")
    expected = HEADER.size + BODY.size * count
    if len(data) != expected:
        raise DatagramError(f"length: {len(data)} bytes for {count} bodies (expected {expected})")
    if not math.isfinite(t):
        raise DatagramError(f"t: {t} is not finite")
    bodies = []
    seen = set()
    for i in range(count):
        raw_name, valid, x, y, z, yaw = BODY.unpack_from(data, HEADER.size + i * BODY.size)
        stripped = raw_name.rstrip(b"\x00")
        if not stripped or b"\x00" in stripped:
            raise DatagramError(f"body {i} name: {raw_name!r} is empty or has an inner NUL")
        try:
            name = stripped.decode("utf-8")
        except UnicodeDecodeError:
            raise DatagramError(f"body {i} name: {raw_name!r} is not UTF-8") from None
        if name in seen:
            raise DatagramError(f"body {i} name: {name!r} appears twice")
        seen.add(name)
        if valid not in (0, 1):
            raise DatagramError(f"body {name} valid: {valid} (expected 0 or 1)")
        finite = all(math.isfinite(v) for v in (x, y, z, yaw))
        bodies.append(Body(name, bool(valid) and finite, x, y, z, yaw))
    return MocapFrame(frame_no, t, tuple(bodies))
