"""Frame codec for MicroPython: COBS, CRC-16/DNP and HMAC-SHA256 on ``hashlib.sha256`` only.

The same wire format (version 2) as the PC side (docs/robot.md, "Wire format"); the tests run
this file under MicroPython and CPython with the same vectors and against the PC side's
``cobs``/``crc``/``hmac``. Only ``struct`` and ``hashlib`` are imported (``os`` for the boot
nonce, if the port has it): MicroPython has no ``hmac`` module, so HMAC (RFC 2104) and HKDF
(RFC 5869) are built here over ``hashlib.sha256``.

A frame binds its direction (flag ``FROM_ROBOT``), its robot (byte 2) and the firmware's
session (its boot nonce, bytes 3-6) under a tag made with that direction's derived key; its
32-bit counter never wraps within a session, so the replay window is "greater than the last".
"""

import hashlib
import struct

VERSION = 2
CMD_VEL = 1
ARM = 2
ESTOP = 3
HEARTBEAT = 4
TELEM = 5
IMU = 6
TO_ROBOT_TYPES = (CMD_VEL, ARM, ESTOP, HEARTBEAT)
TO_HOST_TYPES = (TELEM, IMU)
FLAG_TAGGED = 0x01
FLAG_FROM_ROBOT = 0x02
FLAGS_KNOWN = FLAG_TAGGED | FLAG_FROM_ROBOT
TAG_LEN = 8
CRC_LEN = 2
HEADER = "<BBBIII"
HEADER_LEN = 15
PAYLOAD_FORMATS = {
    CMD_VEL: "<hhH",
    ARM: "<I",
    ESTOP: "<",
    HEARTBEAT: "<",
    TELEM: "<iihhhhBBII9H",
    IMU: "<Iihh",
}
PAYLOAD_LENS = {}
for _k in PAYLOAD_FORMATS:
    PAYLOAD_LENS[_k] = struct.calcsize(PAYLOAD_FORMATS[_k])
MIN_RAW = HEADER_LEN + CRC_LEN
MAX_RAW = HEADER_LEN + max(PAYLOAD_LENS.values()) + TAG_LEN + CRC_LEN
MAX_ENCODED = MAX_RAW + MAX_RAW // 254 + 1
SEQ_MAX = 0xFFFFFFFF  # the counter never wraps: a session ends before it would
KDF_SALT = b"losavoid frames v2"
# rejection reasons, the index into Receiver.counts (and TELEM's rejected field)
SYNC = 0
LENGTH = 1
CRC = 2
TAG = 3
SEQ = 4
DECODE = 5
DIRECTION = 6
ROBOT = 7
SESSION = 8
REASONS = ("sync", "length", "crc", "tag", "seq", "decode", "direction", "robot", "session")


def _crc_table():
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = (c >> 1) ^ 0xA6BC if c & 1 else c >> 1  # 0x3D65 reflected
        table.append(c)
    return table


_TABLE = _crc_table()


def crc16_dnp(data):
    """CRC-16/DNP (poly 0x3D65 reflected, init 0, xorout 0xFFFF) of ``data``."""
    c = 0
    t = _TABLE
    for b in data:
        c = (c >> 8) ^ t[(c ^ b) & 0xFF]
    return c ^ 0xFFFF


def cobs_encode(data):
    """COBS encoding of ``data`` (no delimiter appended), byte-identical to the cobs package."""
    out = bytearray(b"\x00")
    code_at = 0
    code = 1
    n = len(data)
    for i in range(n):
        b = data[i]
        if b == 0:
            out[code_at] = code
            code_at = len(out)
            out.append(0)
            code = 1
        else:
            out.append(b)
            code += 1
            if code == 0xFF:
                out[code_at] = code
                code = 1
                if i + 1 < n:  # a full block at the very end needs no empty block after it
                    code_at = len(out)
                    out.append(0)
                else:
                    code_at = -1
    if code_at >= 0:
        out[code_at] = code
    return bytes(out)


def cobs_decode(data):
    """Inverse of :func:`cobs_encode`; None if ``data`` is not valid COBS."""
    out = bytearray()
    i = 0
    n = len(data)
    while i < n:
        code = data[i]
        if code == 0 or i + code > n:
            return None
        end = i + code
        i += 1
        while i < end:
            b = data[i]
            if b == 0:
                return None
            out.append(b)
            i += 1
        if code < 0xFF and i < n:
            out.append(0)
    return bytes(out)


class Hmac:
    """HMAC-SHA256 with a fixed key (RFC 2104), key pads computed once."""

    def __init__(self, key):
        if len(key) > 64:
            key = hashlib.sha256(key).digest()
        key = key + bytes(64 - len(key))
        self._ipad = bytes([b ^ 0x36 for b in key])
        self._opad = bytes([b ^ 0x5C for b in key])

    def digest(self, msg):
        inner = hashlib.sha256(self._ipad)
        inner.update(msg)
        outer = hashlib.sha256(self._opad)
        outer.update(inner.digest())
        return outer.digest()

    def tag(self, msg):
        """The 8-byte truncated tag of ``msg``."""
        return self.digest(msg)[:TAG_LEN]


def equal(a, b):
    """Constant-time comparison of two byte strings (no early exit on the first difference)."""
    if len(a) != len(b):
        return False
    d = 0
    for i in range(len(a)):
        d |= a[i] ^ b[i]
    return d == 0


def derive_key(key, to_robot, robot):
    """HKDF-SHA256 (RFC 5869) of the shared ``key``: one direction's key of one robot's link."""
    prk = Hmac(KDF_SALT).digest(key)
    info = (b"to-robot" if to_robot else b"to-host") + bytes((robot,))
    return Hmac(prk).digest(info + b"\x01")


def link_mac(key, to_robot, robot):
    """The Hmac of one direction of ``robot``'s link, or None without a key."""
    if key is None:
        return None
    return Hmac(derive_key(key, to_robot, robot))


_drawn = [0]


def random_nonce():
    """A random non-zero u32: the session (boot nonce) of this run of the firmware.

    ``os.urandom`` (the RP2040's ring oscillator on the board); else ``random``; else, on a
    port with neither (the WASI build the tests use), a hash of the clock and a counter: it
    differs from boot to boot but is not secret, so a board needs ``os.urandom``.
    """
    n = 0
    try:
        import os

        b = os.urandom(4)
        n = b[0] | (b[1] << 8) | (b[2] << 16) | (b[3] << 24)
    except Exception:
        try:
            import random

            n = random.getrandbits(32)
        except Exception:
            import time

            _drawn[0] += 1
            t = time.ticks_us() if hasattr(time, "ticks_us") else time.time_ns()
            h = hashlib.sha256(str((t, _drawn[0])).encode()).digest()
            n = h[0] | (h[1] << 8) | (h[2] << 16) | (h[3] << 24)
    return n or 1


def pack(kind, values, seq, t_ms, mac=None, robot=0, session=0, from_robot=None):
    """Raw frame bytes (before COBS) of message ``kind`` with payload ``values``.

    ``mac`` is the direction's :func:`link_mac`; ``from_robot`` defaults to the type's own
    direction (TELEM and IMU go to the PC, the rest to the robot).
    """
    if from_robot is None:
        from_robot = kind in TO_HOST_TYPES
    flags = (FLAG_TAGGED if mac is not None else 0) | (FLAG_FROM_ROBOT if from_robot else 0)
    body = struct.pack(
        HEADER,
        (VERSION << 4) | kind,
        flags,
        robot & 0xFF,
        session & 0xFFFFFFFF,
        seq & 0xFFFFFFFF,
        t_ms & 0xFFFFFFFF,
    )
    body += struct.pack(PAYLOAD_FORMATS[kind], *values)
    if mac is not None:
        body += mac.tag(body)
    c = crc16_dnp(body)
    return body + bytes((c & 0xFF, c >> 8))


def encode(kind, values, seq, t_ms, mac=None, robot=0, session=0, from_robot=None):
    """Wire bytes: COBS of :func:`pack` plus the 0x00 delimiter."""
    return cobs_encode(pack(kind, values, seq, t_ms, mac, robot, session, from_robot)) + b"\x00"


def unpack(raw, mac=None, robot=None, to_robot=True):
    """Check one raw frame: (kind, values, seq, t_ms, session) or an int rejection reason.

    Checks length, CRC, header, length for the type, direction (``to_robot``: this end is the
    robot), the robot byte (if ``robot`` is not None), then the tag under ``mac`` (this
    direction's key); not the session or the sequence.
    """
    n = len(raw)
    if n < MIN_RAW or n > MAX_RAW:
        return LENGTH
    body = raw[: n - CRC_LEN]
    if crc16_dnp(body) != raw[n - 2] | (raw[n - 1] << 8):
        return CRC
    ver_type, flags, robot_id, session, seq, t_ms = struct.unpack_from(HEADER, body, 0)
    kind = ver_type & 0x0F
    if ver_type >> 4 != VERSION or kind not in PAYLOAD_FORMATS or flags & ~FLAGS_KNOWN & 0xFF:
        return DECODE
    tagged = flags & FLAG_TAGGED
    expected = HEADER_LEN + PAYLOAD_LENS[kind] + (TAG_LEN if tagged else 0)
    if len(body) != expected:
        return LENGTH
    from_robot = flags & FLAG_FROM_ROBOT
    if to_robot:
        if from_robot or kind not in TO_ROBOT_TYPES:
            return DIRECTION
    elif not from_robot or kind not in TO_HOST_TYPES:
        return DIRECTION
    if robot is not None and robot_id != robot:
        return ROBOT
    if mac is not None:
        if not tagged:
            return TAG
        if not equal(body[expected - TAG_LEN :], mac.tag(body[: expected - TAG_LEN])):
            return TAG
    elif tagged:
        return TAG
    values = struct.unpack_from(PAYLOAD_FORMATS[kind], body, HEADER_LEN)
    return (kind, values, seq, t_ms, session)


def seq_advances(seq, last):
    """True if ``seq`` is greater than ``last`` (or ``last`` is None): no wrap, no window."""
    return last is None or seq > last


class Receiver:
    """Bytes in, accepted frames out; rejections counted in ``counts`` by reason index.

    ``to_robot`` True is the firmware's end (frames from the PC); ``robot`` is this robot's id;
    ``session`` the boot nonce every frame must carry (None: learnt from the first frame that
    passes every other check, as the PC does). The replay state (``last_seq``, ``session``)
    moves only after a frame passed every check.
    """

    def __init__(self, key=None, robot=0, session=None, to_robot=True):
        self.to_robot = to_robot
        self.robot = robot
        self.session = session
        self.mac = link_mac(key, to_robot, robot)
        self.last_seq = None
        self.counts = [0] * len(REASONS)
        self.accepted = 0
        self._buf = bytearray()
        self._overflow = False

    def reset(self, session=None):
        """A new session: forget the replay state and any partial frame."""
        self.session = session
        self.last_seq = None
        self._buf = bytearray()
        self._overflow = False

    def feed(self, data):
        """Consume bytes; return a list of accepted (kind, values, seq, t_ms, session)."""
        out = []
        start = 0
        n = len(data)
        while start < n:
            i = data.find(b"\x00", start)
            if i < 0:
                if not self._overflow:
                    self._buf.extend(data[start:])
                    if len(self._buf) > MAX_ENCODED:
                        self._overflow = True
                        self._buf = bytearray()
                break
            if not self._overflow:
                self._buf.extend(data[start:i])
                if len(self._buf) > MAX_ENCODED:
                    self._overflow = True
            if self._overflow:
                self.counts[LENGTH] += 1
                self._overflow = False
            elif len(self._buf):
                frame = self.accept_packet(bytes(self._buf))
                if frame is not None:
                    out.append(frame)
            self._buf = bytearray()
            start = i + 1
        return out

    def accept_packet(self, packet):
        """Check one COBS packet (without the delimiter); the frame or None (counted)."""
        raw = cobs_decode(packet)
        if raw is None:
            self.counts[SYNC] += 1
            return None
        r = unpack(raw, self.mac, self.robot, self.to_robot)
        if isinstance(r, int):
            self.counts[r] += 1
            return None
        session = r[4]
        if session == 0 or (self.session is not None and session != self.session):
            self.counts[SESSION] += 1
            return None
        if not seq_advances(r[2], self.last_seq):
            self.counts[SEQ] += 1
            return None
        self.session = session
        self.last_seq = r[2]
        self.accepted += 1
        return r
