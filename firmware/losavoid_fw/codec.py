"""Frame codec for MicroPython: COBS, CRC-16/DNP and HMAC-SHA256 on ``hashlib.sha256`` only.

The same wire format as the PC side (docs/robot.md, "Wire format"); the tests run this file under
MicroPython and CPython with the same vectors and against the PC side's ``cobs``/``crc``
packages. Only ``struct`` and ``hashlib`` are imported: MicroPython has no ``hmac`` module, so
HMAC (RFC 2104) is built here over ``hashlib.sha256``.
"""

import hashlib
import struct

VERSION = 1
CMD_VEL = 1
ARM = 2
ESTOP = 3
HEARTBEAT = 4
TELEM = 5
FLAG_TAGGED = 0x01
TAG_LEN = 8
CRC_LEN = 2
HEADER = "<BBHI"
HEADER_LEN = 8
PAYLOAD_FORMATS = {
    CMD_VEL: "<hhH",
    ARM: "<",
    ESTOP: "<",
    HEARTBEAT: "<",
    TELEM: "<iihhhhBBH6H",
}
PAYLOAD_LENS = {}
for _k in PAYLOAD_FORMATS:
    PAYLOAD_LENS[_k] = struct.calcsize(PAYLOAD_FORMATS[_k])
MIN_RAW = HEADER_LEN + CRC_LEN
MAX_RAW = HEADER_LEN + max(PAYLOAD_LENS.values()) + TAG_LEN + CRC_LEN
MAX_ENCODED = MAX_RAW + MAX_RAW // 254 + 1
SEQ_MOD = 65536
SEQ_WINDOW = 32768
# rejection reasons, the index into Receiver.counts (and TELEM's rejected field)
SYNC = 0
LENGTH = 1
CRC = 2
TAG = 3
SEQ = 4
DECODE = 5
REASONS = ("sync", "length", "crc", "tag", "seq", "decode")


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


def pack(kind, values, seq, t_ms, mac=None):
    """Raw frame bytes (before COBS) of message ``kind`` with payload ``values``."""
    flags = FLAG_TAGGED if mac is not None else 0
    body = struct.pack(HEADER, (VERSION << 4) | kind, flags, seq & 0xFFFF, t_ms & 0xFFFFFFFF)
    body += struct.pack(PAYLOAD_FORMATS[kind], *values)
    if mac is not None:
        body += mac.tag(body)
    c = crc16_dnp(body)
    return body + bytes((c & 0xFF, c >> 8))


def encode(kind, values, seq, t_ms, mac=None):
    """Wire bytes: COBS of :func:`pack` plus the 0x00 delimiter."""
    return cobs_encode(pack(kind, values, seq, t_ms, mac)) + b"\x00"


def unpack(raw, mac=None):
    """Check one raw frame: (kind, values, seq, t_ms) or an int rejection reason.

    Checks length, CRC, header, length for the type, then the tag; not the sequence.
    """
    n = len(raw)
    if n < MIN_RAW or n > MAX_RAW:
        return LENGTH
    body = raw[: n - CRC_LEN]
    if crc16_dnp(body) != raw[n - 2] | (raw[n - 1] << 8):
        return CRC
    ver_type, flags, seq, t_ms = struct.unpack_from(HEADER, body, 0)
    kind = ver_type & 0x0F
    if ver_type >> 4 != VERSION or kind not in PAYLOAD_FORMATS or flags & ~FLAG_TAGGED & 0xFF:
        return DECODE
    tagged = flags & FLAG_TAGGED
    expected = HEADER_LEN + PAYLOAD_LENS[kind] + (TAG_LEN if tagged else 0)
    if len(body) != expected:
        return LENGTH
    if mac is not None:
        if not tagged:
            return TAG
        if not equal(body[expected - TAG_LEN :], mac.tag(body[: expected - TAG_LEN])):
            return TAG
    elif tagged:
        return TAG
    values = struct.unpack_from(PAYLOAD_FORMATS[kind], body, HEADER_LEN)
    return (kind, values, seq, t_ms)


def seq_advances(seq, last):
    """True if ``seq`` is ahead of ``last`` by 1 .. 32767 modulo 65536 (or ``last`` is None)."""
    if last is None:
        return True
    d = (seq - last) % SEQ_MOD
    return 0 < d < SEQ_WINDOW


class Receiver:
    """Bytes in, accepted frames out; rejections counted in ``counts`` by reason index.

    The replay state ``last_seq`` moves only after a frame passed every check.
    """

    def __init__(self, key=None):
        self.mac = Hmac(key) if key is not None else None
        self.last_seq = None
        self.counts = [0, 0, 0, 0, 0, 0]
        self.accepted = 0
        self._buf = bytearray()
        self._overflow = False

    def feed(self, data):
        """Consume bytes; return a list of accepted (kind, values, seq, t_ms)."""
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
        r = unpack(raw, self.mac)
        if isinstance(r, int):
            self.counts[r] += 1
            return None
        if not seq_advances(r[2], self.last_seq):
            self.counts[SEQ] += 1
            return None
        self.last_seq = r[2]
        self.accepted += 1
        return r
