"""The firmware's own codec against the PC side's cobs / crc / hmac packages and protocol.py."""

import hashlib
import hmac

from cobs import cobs
from crc import Calculator, Crc16
from hypothesis import given
from hypothesis import strategies as st

from frame_strategies import messages as host_messages
from frame_strategies import u32
from losavoid.robot import protocol as proto
from losavoid_fw import codec

KEY = bytes(range(32))
CALC = Calculator(Crc16.DNP.value)

keys = st.one_of(st.none(), st.binary(min_size=1, max_size=100))
robots = st.integers(0, 255)
sessions = st.integers(1, 2**32 - 1)


def _to_robot(message) -> bool:
    return proto.direction_of(message.TYPE) == proto.Direction.TO_ROBOT


def _ends(message, key, robot, session):
    """(host receiver, firmware-codec receiver) at the end ``message`` travels to."""
    to_robot = _to_robot(message)
    way = proto.Direction.TO_ROBOT if to_robot else proto.Direction.TO_HOST
    return (
        proto.Receiver(key, robot, way, session),
        codec.Receiver(key, robot, session, to_robot),
    )


def _fw_pack(message, seq, t_ms, key, robot, session):
    mac = codec.link_mac(key, _to_robot(message), robot)
    return codec.pack(int(message.TYPE), message.fields(), seq, t_ms, mac, robot, session)


def test_derived_keys_match_hkdf_and_differ_per_direction_and_robot():
    """The firmware's HKDF is RFC 5869's (checked with the host's hmac by the RFC's steps)."""
    prk = hmac.new(codec.KDF_SALT, KEY, hashlib.sha256).digest()
    seen = set()
    for robot in (0, 1, 255):
        for to_robot, info in ((True, b"to-robot"), (False, b"to-host")):
            k = codec.derive_key(KEY, to_robot, robot)
            way = proto.Direction.TO_ROBOT if to_robot else proto.Direction.TO_HOST
            assert k == proto.derive_key(KEY, way, robot)
            assert k == hmac.new(prk, info + bytes((robot,)) + b"\x01", hashlib.sha256).digest()
            seen.add(k)
    assert len(seen) == 6


def test_constants_match_the_host_protocol():
    assert codec.VERSION == proto.VERSION
    assert codec.FLAG_TAGGED == proto.FLAG_TAGGED
    assert codec.FLAG_FROM_ROBOT == proto.FLAG_FROM_ROBOT
    assert codec.SEQ_MAX == proto.SEQ_MAX and codec.KDF_SALT == proto.KDF_SALT
    assert set(codec.TO_ROBOT_TYPES) == set(proto.TYPES[proto.Direction.TO_ROBOT])
    assert set(codec.TO_HOST_TYPES) == set(proto.TYPES[proto.Direction.TO_HOST])
    assert (
        proto.TAG_LEN,
        proto.CRC_LEN,
        proto.HEADER.size,
    ) == (codec.TAG_LEN, codec.CRC_LEN, codec.HEADER_LEN)
    for kind in proto.MsgType:
        assert getattr(codec, kind.name) == int(kind)
        assert codec.PAYLOAD_FORMATS[int(kind)] == proto.PAYLOADS[kind].format
    assert codec.REASONS == proto.REASONS
    assert (codec.MAX_RAW, codec.MAX_ENCODED) == (proto.MAX_RAW, proto.MAX_ENCODED)


@given(st.binary(max_size=600))
def test_crc_matches_crc_package(data):
    assert codec.crc16_dnp(data) == CALC.checksum(data)


@given(st.binary(max_size=600))
def test_cobs_matches_cobs_package(data):
    enc = codec.cobs_encode(data)
    assert enc == cobs.encode(data)
    assert codec.cobs_decode(enc) == data


@given(st.binary(max_size=80))
def test_cobs_decode_agrees_on_arbitrary_input(data):
    try:
        expected = cobs.decode(data)
    except cobs.DecodeError:
        expected = None
    assert codec.cobs_decode(data) == expected


@given(st.binary(max_size=130), st.binary(max_size=200))
def test_hmac_matches_hmac_module(key, msg):
    assert codec.Hmac(key).digest(msg) == hmac.new(key, msg, hashlib.sha256).digest()


def test_equal_is_a_plain_comparison():
    assert codec.equal(b"abc", b"abc")
    assert not codec.equal(b"abc", b"abd")
    assert not codec.equal(b"abc", b"ab")


@given(host_messages, u32, st.integers(0, 2**32 - 1), keys, robots, sessions)
def test_same_wire_bytes_as_host_and_each_decodes_the_other(message, seq, t_ms, key, robot, sn):
    host = proto.pack(message, seq, t_ms, key, robot=robot, session=sn)
    fw = _fw_pack(message, seq, t_ms, key, robot, sn)
    assert fw == host
    hrx, rx = _ends(message, key, robot, sn)
    wire = codec.cobs_encode(fw) + b"\x00"
    assert rx.feed(wire) == [(int(message.TYPE), message.fields(), seq, t_ms, sn)]
    assert hrx.feed(wire)[0].message == message


@given(host_messages, u32, keys, robots, sessions, st.data())
def test_every_single_bit_flip_rejected_same_reason_as_host(message, seq, key, robot, sn, data):
    raw = _fw_pack(message, seq, 3, key, robot, sn)
    bit = data.draw(st.integers(0, 8 * len(raw) - 1))
    bad = bytearray(raw)
    bad[bit // 8] ^= 1 << (bit % 8)
    hrx, rx = _ends(message, key, robot, sn)
    wire = codec.cobs_encode(bytes(bad)) + b"\x00"
    assert rx.feed(wire) == [] and hrx.feed(wire) == []
    assert rx.counts == [hrx.counts[r] for r in proto.REASONS]
    assert sum(rx.counts) == 1


@given(host_messages, u32, keys, robots, sessions, st.data())
def test_every_truncation_rejected(message, seq, key, robot, sn, data):
    raw = _fw_pack(message, seq, 3, key, robot, sn)
    cut = data.draw(st.integers(0, len(raw) - 1))
    _hrx, rx = _ends(message, key, robot, sn)
    assert isinstance(codec.unpack(raw[:cut], rx.mac, robot, rx.to_robot), int)
    assert rx.feed(codec.cobs_encode(raw[:cut]) + b"\x00") == []
    assert sum(rx.counts) == 1


@given(st.lists(st.binary(max_size=80), max_size=8), st.integers(1, 40))
def test_stream_counts_match_host_receiver(chunks, step):
    """Garbage and genuine frames interleaved, fed in pieces: same frames, same counters."""
    wire = bytearray()
    for i, c in enumerate(chunks):
        wire += c + b"\x00"
        wire += proto.encode(proto.CmdVel(i, 0, 0), i + 1, 0, KEY, session=9)
    wire += b"\x07" * 120 + b"\x00"  # an overlong run
    host = proto.Receiver(KEY, 0, proto.Direction.TO_ROBOT, 9)
    fw = codec.Receiver(KEY, 0, 9)
    got_h, got_f = [], []
    for i in range(0, len(wire), step):
        got_h += [f.seq for f in host.feed(bytes(wire[i : i + step]))]
        got_f += [f[2] for f in fw.feed(bytes(wire[i : i + step]))]
    assert got_f == got_h == list(range(1, len(chunks) + 1))
    assert fw.counts == [host.counts[r] for r in proto.REASONS]


def _cmd(seq, key=KEY, **ids):
    ids = {"session": 7} | ids
    return proto.encode(proto.CmdVel(900, 0, 250), seq, 0, key, **ids)


def test_forged_future_seq_leaves_firmware_replay_state():
    rx = codec.Receiver(KEY, 0, 7)
    assert rx.feed(_cmd(100))
    assert rx.feed(_cmd(2**32 - 1, b"\x01" * 32)) == []
    assert rx.last_seq == 100 and rx.counts[codec.TAG] == 1
    assert rx.feed(_cmd(101))
    assert rx.feed(_cmd(101)) == []
    assert rx.counts[codec.SEQ] == 1


def test_firmware_refuses_its_own_frames_reflected_other_robots_and_other_sessions():
    rx = codec.Receiver(KEY, 3, 7)
    echoed = codec.encode(codec.TELEM, (0,) * 19, 5000, 0, codec.link_mac(KEY, False, 3), 3, 7)
    assert rx.feed(echoed) == [] and rx.counts[codec.DIRECTION] == 1
    # a keyholder's TELEM marked as going to the robot is refused too (wrong type that way)
    odd = proto.encode(
        proto.Telem(0, 0, 0, 0, 0, 0, 0, 0, 0),
        9,
        0,
        KEY,
        robot=3,
        session=7,
        direction=proto.Direction.TO_ROBOT,
    )
    assert rx.feed(odd) == [] and rx.counts[codec.DIRECTION] == 2
    assert rx.feed(_cmd(10, robot=4)) == [] and rx.counts[codec.ROBOT] == 1
    assert rx.feed(_cmd(10, robot=3, session=8)) == [] and rx.counts[codec.SESSION] == 1
    assert rx.feed(_cmd(10, robot=3, session=0)) == [] and rx.counts[codec.SESSION] == 2
    assert rx.last_seq is None and rx.accepted == 0
    assert rx.feed(_cmd(10, robot=3))


def test_no_wrap_a_frame_from_half_a_counter_ago_is_old():
    """The old 16-bit window took a frame 40,000 behind as 25,536 ahead: a 32-bit counter
    that never wraps refuses anything not above the last accepted seq."""
    rx = codec.Receiver(KEY, 0, 7)
    assert rx.feed(_cmd(40_001))
    for old in (1, 40_001 - 32_768, 40_001 - 25_536, 40_000, 40_001):  # every recorded frame
        assert rx.feed(_cmd(old)) == []
    assert rx.last_seq == 40_001
