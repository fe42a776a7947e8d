"""The robot wire format, host side: COBS-framed, CRC-16/DNP-checked, signed frames (version 2).

One frame on the wire is the COBS encoding (``cobs`` package) of the bytes below, followed by one
``0x00`` delimiter. All integers are little-endian.

======  ====  ==========  ===============================================================
offset  size  field       meaning
======  ====  ==========  ===============================================================
0       1     ver_type    high nibble: protocol version (2); low nibble: message type
1       1     flags       bit 0 ``TAGGED`` (an 8-byte tag follows the payload); bit 1
                          ``FROM_ROBOT`` (set on frames the firmware sends, clear on the
                          PC's); bits 2-7 reserved, must be 0
2       1     robot       u8, the robot the frame is for (PC to robot) or from (robot to PC)
3       4     session     u32, the firmware's boot nonce (random at every boot, never 0);
                          the PC copies it from the first TELEM it accepts
7       4     seq         u32, the sender's frame counter in this session, +1 per frame;
                          it never wraps (a sender refuses to go past 2^32 - 1)
11      4     t_ms        u32, the sender's clock in ms (for logs; never used for timeouts)
15      n     payload     fixed size per message type (table below)
15+n    8     tag         only if ``TAGGED``: HMAC-SHA256(K_dir, bytes 0 .. 15+n-1)[:8]
end-2   2     crc         u16, CRC-16/DNP over every byte before it
======  ====  ==========  ===============================================================

``K_dir`` is the key of one direction of one robot's link, derived from the shared key ``K`` by
HKDF-SHA256 (RFC 5869; salt ``b"losavoid frames v2"``, info ``b"to-robot"`` or ``b"to-host"``
followed by the robot byte, 32 bytes): a frame signed for one direction or robot does not verify
for another, even before the header checks.

===========  ====  =====  ======================================================================
message      type  bytes  payload
===========  ====  =====  ======================================================================
CMD_VEL      1     6      v i16 (mm/s, forward +), omega i16 (mrad/s, CCW +), ttl u16 (ms;
                          0 = the firmware's default command timeout)
ARM          2     4      nonce u32: the PC's run nonce, echoed in TELEM's ``armed_by``; leaves
                          DISARMED / ESTOP / FAULT (the only way out of a latched stop)
ESTOP        3     0      stop now and latch until the next ARM
HEARTBEAT    4     0      keep the link alive without commanding motion
TELEM        5     44     ticks_left i32, ticks_right i32 (encoder counts, CCW wheel +),
                          speed_left i16, speed_right i16 (mm/s, measured), v_set i16 (mm/s),
                          omega_set i16 (mrad/s) (the setpoint after the limits), state u8
                          (0 DISARMED, 1 ARMED, 2 ESTOP, 3 FAULT), fault u8 (:class:`Fault`),
                          last_seq u32 (last seq accepted from the PC in this session),
                          armed_by u32 (the nonce of the last accepted ARM, 0 before one),
                          rejected 9 x u16 (:data:`REASONS` order; each wraps at 65536)
IMU          6     12     t_ms u32 (the board's capture time, ms), gyro_z i32 (urad/s, CCW +),
                          accel_x i16, accel_y i16 (mm/s^2, body frame, x forward)
===========  ====  =====  ======================================================================

Types 1-4 go to the robot, 5-6 to the PC. A receiver checks, in this order, and counts each
rejection by reason: COBS (``sync``), size (``length``), CRC (``crc``), header fields
(``decode``), size for the type (``length``), direction: the ``FROM_ROBOT`` flag and the type
both belong to the direction this end receives (``direction``), the robot byte (``robot``), the
tag under that direction's key compared with :func:`hmac.compare_digest` (``tag``), the session
(``session``), then the sequence (``seq``): a frame is accepted only if its seq is greater than
the last accepted one (no modular window: the counter cannot wrap within a session). The
replay state (``last_seq``, and the session a PC receiver learns) is updated only after every
check has passed, so a forged, reflected or foreign frame moves nothing. A receiver with a key
requires every frame to be tagged; a receiver without a key rejects tagged frames.
"""

from __future__ import annotations

import functools
import hashlib
import hmac
import struct
from dataclasses import dataclass, field
from enum import IntEnum

from cobs import cobs
from crc import Calculator, Crc16

VERSION = 2
FLAG_TAGGED = 0x01
FLAG_FROM_ROBOT = 0x02
FLAGS_KNOWN = FLAG_TAGGED | FLAG_FROM_ROBOT
TAG_LEN = 8
CRC_LEN = 2
HEADER = struct.Struct("<BBBIII")
SEQ_MOD = 1 << 32  # the counter's range; a sender never wraps it
SEQ_MAX = SEQ_MOD - 1
ROBOT_MAX = 255
REASONS = ("sync", "length", "crc", "tag", "seq", "decode", "direction", "robot", "session")
KDF_SALT = b"losavoid frames v2"


class MsgType(IntEnum):
    """Message type, the low nibble of byte 0."""

    CMD_VEL = 1
    ARM = 2
    ESTOP = 3
    HEARTBEAT = 4
    TELEM = 5
    IMU = 6


class Direction(IntEnum):
    """Which way a frame goes; ``TO_HOST`` frames carry the ``FROM_ROBOT`` flag."""

    TO_ROBOT = 0
    TO_HOST = 1


TYPES = {
    Direction.TO_ROBOT: frozenset({MsgType.CMD_VEL, MsgType.ARM, MsgType.ESTOP, MsgType.HEARTBEAT}),
    Direction.TO_HOST: frozenset({MsgType.TELEM, MsgType.IMU}),
}


class State(IntEnum):
    """Firmware state reported in TELEM."""

    DISARMED = 0
    ARMED = 1
    ESTOP = 2
    FAULT = 3


class Fault(IntEnum):
    """Why the firmware latched FAULT (codes agreed for every firmware; never renumbered)."""

    NONE = 0
    LINK_SILENCE = 1
    DRIVER = 2
    TRACKING = 3
    KILL_INPUT = 4
    NONFINITE = 5


PAYLOADS: dict[MsgType, struct.Struct] = {
    MsgType.CMD_VEL: struct.Struct("<hhH"),
    MsgType.ARM: struct.Struct("<I"),
    MsgType.ESTOP: struct.Struct("<"),
    MsgType.HEARTBEAT: struct.Struct("<"),
    MsgType.TELEM: struct.Struct("<iihhhhBBII9H"),
    MsgType.IMU: struct.Struct("<Iihh"),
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


def _i32(x: float) -> int:
    return max(-(2**31), min(2**31 - 1, round(x)))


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
    """Leave DISARMED, ESTOP or FAULT; ``nonce`` (u32) is the PC's run nonce, echoed in TELEM."""

    nonce: int = 0
    TYPE = MsgType.ARM

    def fields(self) -> tuple:
        return (self.nonce,)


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
    armed_by: int = 0
    rejected: tuple[int, ...] = (0,) * len(REASONS)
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
            self.armed_by,
            *self.rejected,
        )

    @property
    def rejected_by_reason(self) -> dict[str, int]:
        """The firmware's rejection counters keyed by reason (sync, length, crc, ...)."""
        return dict(zip(REASONS, self.rejected, strict=True))


@dataclass(frozen=True)
class Imu:
    """The board's IMU sample: capture time t_ms (ms, board clock), gyro_z (rad/s, CCW +),
    accel_x, accel_y (m/s^2, body frame, x forward). On the wire: u32 ms, i32 urad/s, i16 mm/s^2.
    """

    t_ms: int
    gyro_z: float
    accel_x: float
    accel_y: float
    TYPE = MsgType.IMU

    @classmethod
    def from_wire(cls, t_ms: int, gyro_urad_s: int, ax_mm_s2: int, ay_mm_s2: int) -> Imu:
        """From the wire's integers (ms, urad/s, mm/s^2)."""
        return cls(t_ms, gyro_urad_s * 1e-6, ax_mm_s2 / 1000.0, ay_mm_s2 / 1000.0)

    def fields(self) -> tuple:
        return (
            self.t_ms & 0xFFFFFFFF,
            _i32(self.gyro_z * 1e6),
            _i16(self.accel_x * 1000.0),
            _i16(self.accel_y * 1000.0),
        )


Message = CmdVel | Arm | Estop | Heartbeat | Telem | Imu


def _message(kind: MsgType, values: tuple) -> Message:
    if kind is MsgType.CMD_VEL:
        return CmdVel(*values)
    if kind is MsgType.TELEM:
        return Telem(*values[:10], rejected=tuple(values[10:]))
    if kind is MsgType.IMU:
        return Imu.from_wire(*values)
    if kind is MsgType.ARM:
        return Arm(*values)
    return {MsgType.ESTOP: Estop, MsgType.HEARTBEAT: Heartbeat}[kind]()


def direction_of(kind: MsgType) -> Direction:
    """The one direction a message type travels in."""
    return Direction.TO_HOST if kind in TYPES[Direction.TO_HOST] else Direction.TO_ROBOT


@dataclass(frozen=True)
class Frame:
    """A decoded frame: the message, the sender's seq and clock (ms), whether it was tagged,
    the robot byte, the session (the firmware's boot nonce) and the direction."""

    message: Message
    seq: int
    t_ms: int
    tagged: bool
    robot: int = 0
    session: int = 0
    direction: Direction = Direction.TO_HOST


class FrameError(ValueError):
    """A frame failed a check; ``reason`` is one of :data:`REASONS`."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


@functools.lru_cache(maxsize=64)
def derive_key(key: bytes, direction: Direction, robot: int) -> bytes:
    """HKDF-SHA256 (RFC 5869) of the shared ``key``: the 32-byte key of one direction of one
    robot's link (salt :data:`KDF_SALT`, info ``b"to-robot"``/``b"to-host"`` + robot byte)."""
    prk = hmac.new(KDF_SALT, key, hashlib.sha256).digest()
    info = (b"to-host" if direction == Direction.TO_HOST else b"to-robot") + bytes((robot,))
    return hmac.new(prk, info + b"\x01", hashlib.sha256).digest()


def tag(key: bytes, signed: bytes) -> bytes:
    """The 8-byte truncated HMAC-SHA256 of ``signed`` (header + payload) under ``key`` (the
    direction's derived key, :func:`derive_key`)."""
    return hmac.new(key, signed, hashlib.sha256).digest()[:TAG_LEN]


def _check_ids(robot: int, session: int, seq: int) -> None:
    if not 0 <= robot <= ROBOT_MAX:
        raise ValueError(f"robot: {robot} is not in 0 .. {ROBOT_MAX}")
    if not 0 <= session <= SEQ_MAX:
        raise ValueError(f"session: {session} is not a u32")
    if not 0 <= seq <= SEQ_MAX:
        raise ValueError(f"seq: {seq} is not in 0 .. {SEQ_MAX}")


def pack(
    message: Message,
    seq: int,
    t_ms: int,
    key: bytes | None = None,
    *,
    robot: int = 0,
    session: int = 0,
    direction: Direction | None = None,
) -> bytes:
    """The raw frame (before COBS): header, payload, tag if ``key`` (the shared key), CRC.

    ``direction`` defaults to the message type's own; a frame the other way is only for tests.
    """
    kind = message.TYPE
    _check_ids(robot, session, seq)
    way = direction_of(kind) if direction is None else Direction(direction)
    flags = (FLAG_TAGGED if key is not None else 0) | (
        FLAG_FROM_ROBOT if way == Direction.TO_HOST else 0
    )
    body = HEADER.pack((VERSION << 4) | int(kind), flags, robot, session, seq, t_ms & 0xFFFFFFFF)
    body += PAYLOADS[kind].pack(*message.fields())
    if key is not None:
        body += tag(derive_key(key, way, robot), body)
    return body + struct.pack("<H", crc16_dnp(body))


def encode(message: Message, seq: int, t_ms: int, key: bytes | None = None, **ids) -> bytes:
    """One frame ready for the wire: COBS of :func:`pack`'s bytes plus the 0x00 delimiter."""
    return cobs.encode(pack(message, seq, t_ms, key, **ids)) + b"\x00"


def unpack(
    raw: bytes,
    key: bytes | None = None,
    *,
    robot: int | None = None,
    direction: Direction | None = None,
) -> Frame:
    """Check and parse one raw frame (COBS already removed). Raises :class:`FrameError`.

    Checks size, CRC, header, size for the type, then (if given) that the frame travels in
    ``direction`` and belongs to ``robot``, then the tag; session and sequence belong to
    :class:`Receiver`.
    """
    n = len(raw)
    if n < MIN_RAW or n > MAX_RAW:
        raise FrameError("length", f"{n} bytes (allowed {MIN_RAW} .. {MAX_RAW})")
    body, crc = raw[:-CRC_LEN], int.from_bytes(raw[-CRC_LEN:], "little")
    if crc16_dnp(body) != crc:
        raise FrameError("crc", f"crc 0x{crc:04x} does not match")
    ver_type, flags, robot_id, session, seq, t_ms = HEADER.unpack_from(body)
    if ver_type >> 4 != VERSION:
        raise FrameError("decode", f"version {ver_type >> 4} (expected {VERSION})")
    try:
        kind = MsgType(ver_type & 0x0F)
    except ValueError:
        raise FrameError("decode", f"message type {ver_type & 0x0F} is unknown") from None
    if flags & ~FLAGS_KNOWN:
        raise FrameError("decode", f"reserved flag bits set (flags 0x{flags:02x})")
    tagged = bool(flags & FLAG_TAGGED)
    way = Direction.TO_HOST if flags & FLAG_FROM_ROBOT else Direction.TO_ROBOT
    layout = PAYLOADS[kind]
    expected = HEADER.size + layout.size + (TAG_LEN if tagged else 0)
    if len(body) != expected:
        raise FrameError("length", f"{kind.name} frame of {n} bytes (expected {expected + 2})")
    if direction is not None and (way != direction or kind not in TYPES[direction]):
        raise FrameError(
            "direction", f"{kind.name} going {way.name} (this end takes {direction.name})"
        )
    if kind not in TYPES[way]:
        raise FrameError("direction", f"{kind.name} never goes {way.name}")
    if robot is not None and robot_id != robot:
        raise FrameError("robot", f"frame of robot {robot_id} (this is robot {robot})")
    if key is not None:
        if not tagged:
            raise FrameError("tag", "frame is not tagged and a key is set")
        signed = body[:-TAG_LEN]
        if not hmac.compare_digest(body[-TAG_LEN:], tag(derive_key(key, way, robot_id), signed)):
            raise FrameError("tag", "tag does not match the key")
    elif tagged:
        raise FrameError("tag", "frame is tagged and no key is set")
    values = layout.unpack_from(body, HEADER.size)
    return Frame(_message(kind, values), seq, t_ms, tagged, robot_id, session, way)


def seq_advances(seq: int, last: int | None) -> bool:
    """True if ``seq`` is greater than ``last`` (or nothing was accepted yet): no wrap."""
    return last is None or seq > last


@dataclass
class Receiver:
    """Stream decoder for one end: bytes in, accepted frames out, rejections counted by reason.

    ``direction`` is the direction of the frames this end takes (the PC: ``TO_HOST``; the
    firmware: ``TO_ROBOT``), ``robot`` the robot's id. ``session`` is the firmware's boot
    nonce: fixed on the firmware's side; None on the PC's until the first frame that passes
    every other check sets it (then frames of any other session are refused). ``key`` None
    means unsigned frames only. ``last_seq`` and ``session`` are the replay state: they change
    only when a frame has passed every check. ``max_encoded`` bounds the bytes buffered
    between delimiters; longer runs are dropped whole and counted once as ``length``.
    """

    key: bytes | None = None
    robot: int = 0
    direction: Direction = Direction.TO_HOST
    session: int | None = None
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
            frame = unpack(raw, self.key, robot=self.robot, direction=self.direction)
        except FrameError as err:
            self.counts[err.reason] += 1
            return None
        if self.session is not None and frame.session != self.session:
            self.counts["session"] += 1
            return None
        if frame.session == 0:  # 0 is no firmware's session: a sender that has not learnt it
            self.counts["session"] += 1
            return None
        if not seq_advances(frame.seq, self.last_seq):
            self.counts["seq"] += 1
            return None
        # every check passed: only now does the replay state move
        self.session, self.last_seq = frame.session, frame.seq
        self.accepted += 1
        return frame

    def reset(self) -> None:
        """Forget the replay state, the session and any partial frame."""
        self.last_seq = None
        self.session = None
        self._buf.clear()
        self._overflow = False

    @property
    def rejected(self) -> int:
        """Frames rejected, all reasons."""
        return sum(self.counts.values())


@dataclass
class Sender:
    """Numbers frames of one direction of one robot's link, in one ``session``; signs them if
    ``key``. ``seq`` is the next frame's number; it never wraps (OverflowError past 2^32 - 1)."""

    key: bytes | None = None
    robot: int = 0
    direction: Direction = Direction.TO_ROBOT
    session: int = 0
    seq: int = 1

    def resume_after(self, last_seq: int) -> None:
        """Number the next frame ``last_seq + 1``: a restarted sender continues after what the
        receiver accepted last (the firmware reports it in TELEM's ``last_seq``)."""
        self.seq = max(self.seq, last_seq + 1)

    def encode(self, message: Message, t_ms: int) -> bytes:
        """Wire bytes of ``message`` with the next seq and sender clock ``t_ms`` (ms)."""
        if self.seq > SEQ_MAX:
            raise OverflowError("frame counter exhausted: the session must be renewed")
        data = encode(
            message,
            self.seq,
            t_ms,
            self.key,
            robot=self.robot,
            session=self.session,
            direction=self.direction,
        )
        self.seq += 1
        return data


KEY_FILE_MAX = 4096  # bytes: a key file is 32 .. 128 hex digits and some whitespace


def load_key(path: str) -> bytes:
    """Read a shared key file: hex text (32 .. 128 hex digits, whitespace ignored).

    The file must be a regular file (a FIFO or a device is refused without reading it) of at
    most :data:`KEY_FILE_MAX` bytes. Raises ValueError with one line naming the file and what is
    wrong.
    """
    import os

    from losavoid.io.inputfile import InputFileError, read_bounded

    if not os.path.lexists(path):
        raise ValueError(f"key file: {path} does not exist")
    try:
        raw = read_bounded(path, KEY_FILE_MAX)
    except InputFileError as err:
        raise ValueError(f"key file: {path} {err}") from None
    if len(raw) > KEY_FILE_MAX:
        raise ValueError(f"key file: {path} is larger than {KEY_FILE_MAX} bytes (not a key)")
    try:
        text = "".join(raw.decode("ascii").split())
    except UnicodeDecodeError:
        raise ValueError(f"key file: {path} is not hex text") from None
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise ValueError(f"key file: {path} is not hex text") from None
    if not 16 <= len(key) <= 64:
        raise ValueError(f"key file: {path} holds {len(key)} bytes (expected 16 .. 64)")
    return key
