"""The robot wire format, host side: COBS-framed, CRC-16/DNP-checked, optionally signed frames.

One frame on the wire is the COBS encoding (``cobs`` package) of the bytes below, followed by one
``0x00`` delimiter. All integers are little-endian.

======  ====  ==========  ===============================================================
offset  size  field       meaning
======  ====  ==========  ===============================================================
0       1     ver_type    high nibble: protocol version (1); low nibble: message type
1       1     flags       bit 0: ``TAGGED`` (an 8-byte tag follows the payload);
                          bits 1-7 reserved, must be 0
2       2     seq         u16, the sender's sequence number, +1 per frame, wraps at 65536
4       4     t_ms        u32, the sender's clock in ms (for logs; never used for timeouts)
8       n     payload     fixed size per message type (table below)
8+n     8     tag         only if ``TAGGED``: HMAC-SHA256(key, bytes 0 .. 8+n-1)[:8]
end-2   2     crc         u16, CRC-16/DNP over every byte before it
======  ====  ==========  ===============================================================

===========  ====  =====  ======================================================================
message      type  bytes  payload
===========  ====  =====  ======================================================================
CMD_VEL      1     6      v i16 (mm/s, forward +), omega i16 (mrad/s, CCW +), ttl u16 (ms;
                          0 = the firmware's default command timeout)
ARM          2     0      leave DISARMED / ESTOP / FAULT; the only way out of a latched stop
ESTOP        3     0      stop now and latch until the next ARM
HEARTBEAT    4     0      keep the link alive without commanding motion
TELEM        5     32     ticks_left i32, ticks_right i32 (encoder counts, CCW wheel +),
                          speed_left i16, speed_right i16 (mm/s, measured), v_set i16 (mm/s),
                          omega_set i16 (mrad/s) (the setpoint after the limits), state u8
                          (0 DISARMED, 1 ARMED, 2 ESTOP, 3 FAULT), fault u8 (0 none, 1 link
                          silence, 2 driver), last_seq u16 (last accepted seq from the PC),
                          rejected 6 x u16 (sync, length, crc, tag, seq, decode; wrap at 65536)
===========  ====  =====  ======================================================================

A receiver checks, in this order, and counts each rejection by reason: COBS (``sync``), size
(``length``), CRC (``crc``), header fields (``decode``), size for the type (``length``), the tag
compared with :func:`hmac.compare_digest` (``tag``), then the sequence (``seq``): a frame is
accepted only if its seq is ahead of the last accepted one by 1 .. 32767 (modulo 65536). The
replay state is updated only after every check has passed, so a forged frame with a far-ahead
seq cannot lock genuine frames out. A receiver with a key requires every frame to be tagged; a
receiver without a key rejects tagged frames (it cannot check them).
"""

from __future__ import annotations

import hashlib
import hmac
import struct
from dataclasses import dataclass, field
from enum import IntEnum

from cobs import cobs
from crc import Calculator, Crc16

VERSION = 1
FLAG_TAGGED = 0x01
TAG_LEN = 8
CRC_LEN = 2
HEADER = struct.Struct("<BBHI")
SEQ_MOD = 1 << 16
SEQ_WINDOW = 1 << 15  # a seq ahead by 1 .. SEQ_WINDOW - 1 counts as "advancing"
REASONS = ("sync", "length", "crc", "tag", "seq", "decode")


class MsgType(IntEnum):
    """Message type, the low nibble of byte 0."""

    CMD_VEL = 1
    ARM = 2
    ESTOP = 3
    HEARTBEAT = 4
    TELEM = 5


class State(IntEnum):
    """Firmware state reported in TELEM."""

    DISARMED = 0
    ARMED = 1
    ESTOP = 2
    FAULT = 3


class Fault(IntEnum):
    """Why the firmware latched FAULT."""

    NONE = 0
    LINK_SILENCE = 1
    DRIVER = 2


PAYLOADS: dict[MsgType, struct.Struct] = {
    MsgType.CMD_VEL: struct.Struct("<hhH"),
    MsgType.ARM: struct.Struct("<"),
    MsgType.ESTOP: struct.Struct("<"),
    MsgType.HEARTBEAT: struct.Struct("<"),
    MsgType.TELEM: struct.Struct("<iihhhhBBH6H"),
}
MAX_RAW = HEADER.size + max(s.size for s in PAYLOADS.values()) + TAG_LEN + CRC_LEN
MIN_RAW = HEADER.size + CRC_LEN
MAX_ENCODED = MAX_RAW + MAX_RAW // 254 + 1  # COBS worst case, without the delimiter


def _crc_table() -> tuple[tuple[int, ...], int, int]:
    """The reflected lookup table of CRC-16/DNP, made by the ``crc`` package, with init, xorout.

    For a reflected CRC that starts at 0 the checksum of one byte ``b`` is ``table[b] ^ xorout``,
    so the package's own results are the table. Its per-byte register objects cost about
    200 us per frame (bench/bench_frames.py); the table loop below costs a few us.
    """
    cfg = Crc16.DNP.value
    if not (cfg.reverse_input and cfg.reverse_output and cfg.init_value == 0 and cfg.width == 16):
        raise RuntimeError("crc package: CRC-16/DNP is no longer a reflected CRC starting at 0")
    calc = Calculator(cfg)
    table = tuple(calc.checksum(bytes((b,))) ^ cfg.final_xor_value for b in range(256))
    return table, cfg.init_value, cfg.final_xor_value


_TABLE, _CRC_INIT, _CRC_XOROUT = _crc_table()


def crc16_dnp(data: bytes) -> int:
    """CRC-16/DNP of ``data`` (check value of b"123456789" is 0xEA82)."""
    c, t = _CRC_INIT, _TABLE
    for b in data:
        c = (c >> 8) ^ t[(c ^ b) & 0xFF]
    return c ^ _CRC_XOROUT


def _i16(x: float) -> int:
    return max(-32768, min(32767, round(x)))


@dataclass(frozen=True)
class CmdVel:
    """Velocity command: v (mm/s), omega (mrad/s, CCW +), ttl (ms; 0 = firmware default)."""

    v_mm_s: int
    omega_mrad_s: int
    ttl_ms: int = 0
    TYPE = MsgType.CMD_VEL

    @classmethod
    def from_si(cls, v: float, omega: float, ttl: float = 0.0) -> CmdVel:
        """From v (m/s), omega (rad/s) and ttl (s), rounded and saturated to the field ranges."""
        return cls(_i16(v * 1000.0), _i16(omega * 1000.0), max(0, min(65535, round(ttl * 1e3))))

    @property
    def v(self) -> float:
        """Forward speed, m/s."""
        return self.v_mm_s / 1000.0

    @property
    def omega(self) -> float:
        """Turn rate, rad/s (CCW positive)."""
        return self.omega_mrad_s / 1000.0

    def fields(self) -> tuple:
        return (self.v_mm_s, self.omega_mrad_s, self.ttl_ms)


@dataclass(frozen=True)
class Arm:
    """Leave DISARMED, ESTOP or FAULT."""

    TYPE = MsgType.ARM

    def fields(self) -> tuple:
        return ()


@dataclass(frozen=True)
class Estop:
    """Stop now; latched until the next ARM."""

    TYPE = MsgType.ESTOP

    def fields(self) -> tuple:
        return ()


@dataclass(frozen=True)
class Heartbeat:
    """Keeps the link alive (resets the link-silence watchdog), commands no motion."""

    TYPE = MsgType.HEARTBEAT

    def fields(self) -> tuple:
        return ()


@dataclass(frozen=True)
class Telem:
    """Firmware telemetry; see the module's table for units."""

    ticks_left: int
    ticks_right: int
    speed_left_mm_s: int
    speed_right_mm_s: int
    v_set_mm_s: int
    omega_set_mrad_s: int
    state: int
    fault: int
    last_seq: int
    rejected: tuple[int, int, int, int, int, int] = (0, 0, 0, 0, 0, 0)
    TYPE = MsgType.TELEM

    def fields(self) -> tuple:
        return (
            self.ticks_left,
            self.ticks_right,
            self.speed_left_mm_s,
            self.speed_right_mm_s,
            self.v_set_mm_s,
            self.omega_set_mrad_s,
            self.state,
            self.fault,
            self.last_seq,
            *self.rejected,
        )

    @property
    def rejected_by_reason(self) -> dict[str, int]:
        """The firmware's rejection counters keyed by reason (sync, length, crc, ...)."""
        return dict(zip(REASONS, self.rejected, strict=True))


Message = CmdVel | Arm | Estop | Heartbeat | Telem


def _message(kind: MsgType, values: tuple) -> Message:
    if kind is MsgType.CMD_VEL:
        return CmdVel(*values)
    if kind is MsgType.TELEM:
        return Telem(*values[:9], rejected=tuple(values[9:]))
    return {MsgType.ARM: Arm, MsgType.ESTOP: Estop, MsgType.HEARTBEAT: Heartbeat}[kind]()


@dataclass(frozen=True)
class Frame:
    """A decoded frame: the message, the sender's seq and clock (ms), whether it was tagged."""

    message: Message
    seq: int
    t_ms: int
    tagged: bool


class FrameError(ValueError):
    """A frame failed a check; ``reason`` is one of :data:`REASONS`."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


def tag(key: bytes, signed: bytes) -> bytes:
    """The 8-byte truncated HMAC-SHA256 of ``signed`` (header + payload) under ``key``."""
    return hmac.new(key, signed, hashlib.sha256).digest()[:TAG_LEN]


def pack(message: Message, seq: int, t_ms: int, key: bytes | None = None) -> bytes:
    """The raw frame (before COBS): header, payload, tag if ``key``, CRC."""
    kind = message.TYPE
    if not 0 <= seq < SEQ_MOD:
        raise ValueError(f"seq: {seq} is not in 0 .. 65535")
    flags = FLAG_TAGGED if key is not None else 0
    body = HEADER.pack((VERSION << 4) | int(kind), flags, seq, t_ms & 0xFFFFFFFF)
    body += PAYLOADS[kind].pack(*message.fields())
    if key is not None:
        body += tag(key, body)
    return body + struct.pack("<H", crc16_dnp(body))


def encode(message: Message, seq: int, t_ms: int, key: bytes | None = None) -> bytes:
    """One frame ready for the wire: COBS of :func:`pack`'s bytes plus the 0x00 delimiter."""
    return cobs.encode(pack(message, seq, t_ms, key)) + b"\x00"


def unpack(raw: bytes, key: bytes | None = None) -> Frame:
    """Check and parse one raw frame (COBS already removed). Raises :class:`FrameError`.

    Checks CRC, header, length and tag; the sequence check belongs to :class:`Receiver`.
    """
    n = len(raw)
    if n < MIN_RAW or n > MAX_RAW:
        raise FrameError("length", f"{n} bytes (allowed {MIN_RAW} .. {MAX_RAW})")
    body, crc = raw[:-CRC_LEN], int.from_bytes(raw[-CRC_LEN:], "little")
    if crc16_dnp(body) != crc:
        raise FrameError("crc", f"crc 0x{crc:04x} does not match")
    ver_type, flags, seq, t_ms = HEADER.unpack_from(body)
    if ver_type >> 4 != VERSION:
        raise FrameError("decode", f"version {ver_type >> 4} (expected {VERSION})")
    try:
        kind = MsgType(ver_type & 0x0F)
    except ValueError:
        raise FrameError("decode", f"message type {ver_type & 0x0F} is unknown") from None
    if flags & ~FLAG_TAGGED:
        raise FrameError("decode", f"reserved flag bits set (flags 0x{flags:02x})")
    tagged = bool(flags & FLAG_TAGGED)
    layout = PAYLOADS[kind]
    expected = HEADER.size + layout.size + (TAG_LEN if tagged else 0)
    if len(body) != expected:
        raise FrameError("length", f"{kind.name} frame of {n} bytes (expected {expected + 2})")
    if key is not None:
        if not tagged:
            raise FrameError("tag", "frame is not tagged and a key is set")
        signed = body[:-TAG_LEN]
        if not hmac.compare_digest(body[-TAG_LEN:], tag(key, signed)):
            raise FrameError("tag", "tag does not match the key")
    elif tagged:
        raise FrameError("tag", "frame is tagged and no key is set")
    values = layout.unpack_from(body, HEADER.size)
    return Frame(_message(kind, values), seq, t_ms, tagged)


def seq_advances(seq: int, last: int | None) -> bool:
    """True if ``seq`` is ahead of ``last`` by 1 .. 32767 modulo 65536 (or nothing seen yet)."""
    if last is None:
        return True
    return 0 < (seq - last) % SEQ_MOD < SEQ_WINDOW


@dataclass
class Receiver:
    """Stream decoder: bytes in, accepted frames out, each rejection counted by reason.

    ``key`` None means unsigned frames only. ``last_seq`` is the replay state: it changes only
    when a frame has passed every check. ``max_encoded`` bounds the bytes buffered between
    delimiters; longer runs are dropped whole and counted once as ``length``.
    """

    key: bytes | None = None
    last_seq: int | None = None
    max_encoded: int = MAX_ENCODED
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REASONS, 0))
    accepted: int = 0
    _buf: bytearray = field(default_factory=bytearray, repr=False)
    _overflow: bool = field(default=False, repr=False)

    def feed(self, data: bytes) -> list[Frame]:
        """Consume ``data`` (any chunking); return the frames accepted, oldest first."""
        out: list[Frame] = []
        start, n = 0, len(data)
        while start < n:
            i = data.find(0, start)
            if i < 0:
                if not self._overflow:
                    self._buf += data[start:]
                    if len(self._buf) > self.max_encoded:
                        self._overflow = True
                        self._buf.clear()
                break
            if not self._overflow:
                self._buf += data[start:i]
                if len(self._buf) > self.max_encoded:
                    self._overflow = True
            if self._overflow:
                self.counts["length"] += 1
                self._overflow = False
            elif self._buf:
                frame = self.accept_packet(bytes(self._buf))
                if frame is not None:
                    out.append(frame)
            self._buf.clear()
            start = i + 1
        return out

    def accept_packet(self, packet: bytes) -> Frame | None:
        """Check one COBS packet (no delimiter); the frame if accepted, else None (counted)."""
        try:
            raw = cobs.decode(packet)
        except cobs.DecodeError:
            self.counts["sync"] += 1
            return None
        try:
            frame = unpack(raw, self.key)
        except FrameError as err:
            self.counts[err.reason] += 1
            return None
        if not seq_advances(frame.seq, self.last_seq):
            self.counts["seq"] += 1
            return None
        self.last_seq = frame.seq  # every check passed: only now does the replay state move
        self.accepted += 1
        return frame

    def reset(self) -> None:
        """Forget the replay state and any partial frame (after a reconnect to a rebooted peer)."""
        self.last_seq = None
        self._buf.clear()
        self._overflow = False

    @property
    def rejected(self) -> int:
        """Frames rejected, all reasons."""
        return sum(self.counts.values())


@dataclass
class Sender:
    """Numbers frames: ``seq`` of the next frame (wraps at 65536); signs them if ``key``."""

    key: bytes | None = None
    seq: int = 0

    def resume_after(self, last_seq: int) -> None:
        """Number the next frame ``last_seq + 1``: a restarted sender continues after what the
        receiver accepted last (the firmware reports it in TELEM's ``last_seq``)."""
        self.seq = (last_seq + 1) % SEQ_MOD

    def encode(self, message: Message, t_ms: int) -> bytes:
        """Wire bytes of ``message`` with the next seq and sender clock ``t_ms`` (ms)."""
        data = encode(message, self.seq, t_ms, self.key)
        self.seq = (self.seq + 1) % SEQ_MOD
        return data


def load_key(path: str) -> bytes:
    """Read a shared key file: hex text (32 .. 128 hex digits, whitespace ignored).

    Raises ValueError with one line naming the file and what is wrong.
    """
    try:
        with open(path, encoding="ascii") as fh:
            text = "".join(fh.read().split())
    except FileNotFoundError:
        raise ValueError(f"key file: {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"key file: cannot read {path} ({err})") from None
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise ValueError(f"key file: {path} is not hex text") from None
    if not 16 <= len(key) <= 64:
        raise ValueError(f"key file: {path} holds {len(key)} bytes (expected 16 .. 64)")
    return key
