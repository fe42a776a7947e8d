"""The host-side wire protocol: framing, CRC, tag, replay window, rejection counters."""

import struct

import pytest
from cobs import cobs
from crc import Calculator, Crc16
from hypothesis import given
from hypothesis import strategies as st

from frame_strategies import messages, u16
from losavoid.robot import protocol as proto

KEY = bytes(range(32))

keys = st.one_of(st.none(), st.binary(min_size=16, max_size=64))


def test_crc16_dnp_check_value():
    assert proto.crc16_dnp(b"123456789") == 0xEA82


@given(st.binary(max_size=200))
def test_crc16_dnp_equals_the_crc_package(data):
    assert proto.crc16_dnp(data) == Calculator(Crc16.DNP).checksum(data)


def test_byte_layout_of_a_signed_cmd_vel():
    raw = proto.pack(proto.CmdVel(300, -150, 250), seq=0x1234, t_ms=0x01020304, key=KEY)
    assert raw[0] == 0x11  # version 1, type CMD_VEL
    assert raw[1] == proto.FLAG_TAGGED
    assert raw[2:4] == b"\x34\x12"
    assert raw[4:8] == b"\x04\x03\x02\x01"
    assert struct.unpack("<hhH", raw[8:14]) == (300, -150, 250)
    assert raw[14:22] == proto.tag(KEY, raw[:14])
    assert int.from_bytes(raw[22:24], "little") == proto.crc16_dnp(raw[:22])
    assert len(raw) == 24


def test_cmd_vel_from_si_rounds_and_saturates():
    c = proto.CmdVel.from_si(0.5, -0.25, 0.25)
    assert (c.v_mm_s, c.omega_mrad_s, c.ttl_ms) == (500, -250, 250)
    assert c.v == 0.5 and c.omega == -0.25
    big = proto.CmdVel.from_si(100.0, -100.0, 1000.0)
    assert (big.v_mm_s, big.omega_mrad_s, big.ttl_ms) == (32767, -32768, 65535)


@given(messages, u16, st.integers(0, 2**32 - 1), keys)
def test_round_trip(message, seq, t_ms, key):
    wire = proto.encode(message, seq, t_ms, key)
    assert wire.endswith(b"\x00") and b"\x00" not in wire[:-1]
    frame = proto.unpack(cobs.decode(wire[:-1]), key)
    assert frame == proto.Frame(message, seq, t_ms, key is not None)


@given(messages, u16, keys, st.data())
def test_every_single_bit_flip_is_rejected(message, seq, key, data):
    raw = proto.pack(message, seq, 7, key)
    bit = data.draw(st.integers(0, 8 * len(raw) - 1))
    bad = bytearray(raw)
    bad[bit // 8] ^= 1 << (bit % 8)
    with pytest.raises(proto.FrameError):
        proto.unpack(bytes(bad), key)


@given(messages, u16, keys, st.data())
def test_every_truncation_is_rejected(message, seq, key, data):
    raw = proto.pack(message, seq, 7, key)
    cut = data.draw(st.integers(0, len(raw) - 1))
    with pytest.raises(proto.FrameError):
        proto.unpack(raw[:cut], key)
    # and on the stream: a truncated packet never yields a frame
    rx = proto.Receiver(key=key)
    assert rx.feed(cobs.encode(raw[:cut]) + b"\x00") == []
    assert rx.rejected == 1


def test_every_single_bit_flip_on_the_wire_is_counted_and_never_accepted():
    wire = proto.encode(proto.CmdVel(123, 45, 250), 9, 1, KEY)
    for bit in range(8 * (len(wire) - 1)):
        bad = bytearray(wire)
        bad[bit // 8] ^= 1 << (bit % 8)
        rx = proto.Receiver(key=KEY)
        assert rx.feed(bytes(bad)) == []
        assert rx.accepted == 0


def test_stream_any_chunking_and_noise_between_frames():
    tx = proto.Sender(key=KEY)
    wire = b"".join(tx.encode(proto.CmdVel(i, -i, 100), i) for i in range(20))
    rx = proto.Receiver(key=KEY)
    frames = []
    junk = b"\x05\x07\x09\x00"  # a short bad packet: COBS decodes, too short -> length
    stream = junk + wire
    for i in range(0, len(stream), 7):
        frames += rx.feed(stream[i : i + 7])
    assert [f.message.v_mm_s for f in frames] == list(range(20))
    assert rx.counts["length"] + rx.counts["sync"] == 1
    assert rx.last_seq == 19


def test_overlong_run_without_delimiter_is_dropped_once_then_resyncs():
    rx = proto.Receiver()
    good = proto.encode(proto.Heartbeat(), 1, 0)
    frames = rx.feed(b"\x01" * 500 + b"\x00" + good)
    assert len(frames) == 1
    assert rx.counts["length"] == 1


def test_reasons_counted():
    rx = proto.Receiver(key=KEY)
    good = proto.pack(proto.Arm(), 5, 0, KEY)
    rx.feed(b"\x00\x02\x00")  # COBS code 0x02 then the delimiter: an incomplete block
    rx.feed(cobs.encode(b"\x11\x00\x05") + b"\x00")  # decodes, too short
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    rx.feed(cobs.encode(bytes(bad_crc)) + b"\x00")
    rx.feed(proto.encode(proto.Arm(), 5, 0, b"x" * 32))  # wrong key
    rx.feed(proto.encode(proto.Arm(), 5, 0, None))  # untagged while a key is set
    body = bytearray(good[:-2])
    body[0] = 0x1F  # unknown type, CRC recomputed
    rx.feed(cobs.encode(bytes(body) + proto.crc16_dnp(bytes(body)).to_bytes(2, "little")) + b"\x00")
    assert rx.feed(cobs.encode(good) + b"\x00")[0].seq == 5
    rx.feed(cobs.encode(good) + b"\x00")  # replayed
    assert rx.counts == {"sync": 1, "length": 1, "crc": 1, "tag": 2, "seq": 1, "decode": 1}
    assert rx.accepted == 1


def test_bad_tag_frame_with_future_sequence_leaves_replay_state_unchanged():
    rx = proto.Receiver(key=KEY)
    assert rx.feed(proto.encode(proto.CmdVel(100, 0, 250), 10, 0, KEY))
    forged = proto.encode(proto.CmdVel(1000, 0, 250), 10 + 30000, 0, b"attacker-key-0123456789")
    assert rx.feed(forged) == []
    assert rx.counts["tag"] == 1
    assert rx.last_seq == 10
    # the genuine sender's next frame is still accepted
    assert [f.seq for f in rx.feed(proto.encode(proto.CmdVel(100, 0, 250), 11, 0, KEY))] == [11]


@pytest.mark.parametrize(
    ("last", "seq", "ok"),
    [
        (None, 0, True),
        (10, 11, True),
        (10, 10, False),
        (10, 9, False),
        (65535, 0, True),  # wraparound
        (65530, 3, True),
        (3, 65530, False),
        (0, 32767, True),
        (0, 32768, False),
    ],
)
def test_seq_window(last, seq, ok):
    assert proto.seq_advances(seq, last) is ok


def test_sender_wraps_and_receiver_follows():
    tx = proto.Sender(seq=65534)
    rx = proto.Receiver()
    seqs = [f.seq for i in range(4) for f in rx.feed(tx.encode(proto.Heartbeat(), i))]
    assert seqs == [65534, 65535, 0, 1]


def test_load_key(tmp_path):
    f = tmp_path / "k"
    f.write_text(KEY.hex() + "\n")
    assert proto.load_key(str(f)) == KEY
    f.write_text("zz")
    with pytest.raises(ValueError, match="not hex"):
        proto.load_key(str(f))
    f.write_text("00ff")
    with pytest.raises(ValueError, match="2 bytes"):
        proto.load_key(str(f))
    with pytest.raises(ValueError, match="does not exist"):
        proto.load_key(str(tmp_path / "missing"))


def test_a_restarted_sender_resumes_after_the_receivers_last_seq():
    rx = proto.Receiver(key=KEY)
    first = proto.Sender(key=KEY, seq=65000)
    for i in range(600):  # wraps past 65535
        rx.feed(first.encode(proto.Heartbeat(), i))
    restarted = proto.Sender(key=KEY)
    assert rx.feed(restarted.encode(proto.Heartbeat(), 0)) == []  # seq 0 is behind
    restarted.resume_after(rx.last_seq)
    assert [f.seq for f in rx.feed(restarted.encode(proto.Heartbeat(), 0))] == [64]
