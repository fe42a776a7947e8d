"""The firmware's own codec against the PC side's cobs / crc / hmac packages and protocol.py."""

import hashlib
import hmac

import pytest
from cobs import cobs
from crc import Calculator, Crc16
from hypothesis import given
from hypothesis import strategies as st

from frame_strategies import messages as host_messages
from frame_strategies import u16
from losavoid.robot import protocol as proto
from losavoid_fw import codec

KEY = bytes(range(32))
CALC = Calculator(Crc16.DNP.value)

keys = st.one_of(st.none(), st.binary(min_size=1, max_size=100))


def test_constants_match_the_host_protocol():
    assert codec.VERSION == proto.VERSION
    assert codec.FLAG_TAGGED == proto.FLAG_TAGGED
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


@given(host_messages, u16, st.integers(0, 2**32 - 1), keys)
def test_same_wire_bytes_as_host_and_each_decodes_the_other(message, seq, t_ms, key):
    mac = codec.Hmac(key) if key is not None else None
    host = proto.encode(message, seq, t_ms, key)
    fw = codec.encode(int(message.TYPE), message.fields(), seq, t_ms, mac)
    assert fw == host
    rx = codec.Receiver(key)
    assert rx.feed(host) == [(int(message.TYPE), message.fields(), seq, t_ms)]
    hrx = proto.Receiver(key=key)
    assert hrx.feed(fw)[0].message == message


@given(host_messages, u16, keys, st.data())
def test_every_single_bit_flip_rejected_same_reason_as_host(message, seq, key, data):
    mac = codec.Hmac(key) if key is not None else None
    raw = codec.pack(int(message.TYPE), message.fields(), seq, 3, mac)
    bit = data.draw(st.integers(0, 8 * len(raw) - 1))
    bad = bytearray(raw)
    bad[bit // 8] ^= 1 << (bit % 8)
    reason = codec.unpack(bytes(bad), mac)
    assert isinstance(reason, int)
    with pytest.raises(proto.FrameError) as err:
        proto.unpack(bytes(bad), key)
    assert codec.REASONS[reason] == err.value.reason


@given(host_messages, u16, keys, st.data())
def test_every_truncation_rejected(message, seq, key, data):
    mac = codec.Hmac(key) if key is not None else None
    raw = codec.pack(int(message.TYPE), message.fields(), seq, 3, mac)
    cut = data.draw(st.integers(0, len(raw) - 1))
    assert isinstance(codec.unpack(raw[:cut], mac), int)
    rx = codec.Receiver(key)
    assert rx.feed(codec.cobs_encode(raw[:cut]) + b"\x00") == []
    assert sum(rx.counts) == 1


@given(st.lists(st.binary(max_size=80), max_size=8), st.integers(1, 40))
def test_stream_counts_match_host_receiver(chunks, step):
    """Garbage and genuine frames interleaved, fed in pieces: same frames, same counters."""
    wire = bytearray()
    for i, c in enumerate(chunks):
        wire += c + b"\x00"
        wire += proto.encode(proto.CmdVel(i, 0, 0), i, 0, KEY)
    wire += b"\x07" * 120 + b"\x00"  # an overlong run
    host, fw = proto.Receiver(key=KEY), codec.Receiver(KEY)
    got_h, got_f = [], []
    for i in range(0, len(wire), step):
        got_h += [f.seq for f in host.feed(bytes(wire[i : i + step]))]
        got_f += [f[2] for f in fw.feed(bytes(wire[i : i + step]))]
    assert got_f == got_h == list(range(len(chunks)))
    assert fw.counts == [host.counts[r] for r in proto.REASONS]


def test_forged_future_seq_leaves_firmware_replay_state():
    rx = codec.Receiver(KEY)
    assert rx.feed(proto.encode(proto.Arm(), 100, 0, KEY))
    assert rx.feed(proto.encode(proto.Arm(), 20000, 0, b"\x01" * 32)) == []
    assert rx.last_seq == 100 and rx.counts[codec.TAG] == 1
    assert rx.feed(proto.encode(proto.Arm(), 101, 0, KEY))
    assert rx.feed(proto.encode(proto.Arm(), 101, 0, KEY)) == []
    assert rx.counts[codec.SEQ] == 1
