"""The host-side wire protocol: framing, CRC, tag, replay window, rejection counters."""

import struct

import pytest
from cobs import cobs
from crc import Calculator, Crc16
from hypothesis import given
from hypothesis import strategies as st

from frame_strategies import messages, u32
from losavoid.robot import protocol as proto

KEY = bytes(range(32))

keys = st.one_of(st.none(), st.binary(min_size=16, max_size=64))
TO_ROBOT, TO_HOST = proto.Direction.TO_ROBOT, proto.Direction.TO_HOST
SESSION = 0x5E551011


def _end(message, key, robot=0, session=SESSION) -> proto.Receiver:
    """The receiver at the end ``message`` travels to (the firmware's has its session fixed)."""
    way = proto.direction_of(message.TYPE)
    return proto.Receiver(key, robot, way, session)


def _cmd(seq, key=KEY, v=300, **ids) -> bytes:
    return proto.encode(proto.CmdVel(v, 0, 250), seq, 0, key, **({"session": SESSION} | ids))


def _telem(seq, key=KEY, **ids) -> bytes:
    msg = proto.Telem(0, 0, 0, 0, 0, 0, 1, 0, 0)
    return proto.encode(msg, seq, 0, key, **({"session": SESSION} | ids))


def test_crc16_dnp_check_value():
    assert proto.crc16_dnp(b"123456789") == 0xEA82


@given(st.binary(max_size=200))
def test_crc16_dnp_equals_the_crc_package(data):
    assert proto.crc16_dnp(data) == Calculator(Crc16.DNP).checksum(data)


def test_byte_layout_of_a_signed_cmd_vel():
    raw = proto.pack(
        proto.CmdVel(300, -150, 250),
        seq=0x12345678,
        t_ms=0x01020304,
        key=KEY,
        robot=9,
        session=0xA1B2C3D4,
    )
    assert raw[0] == 0x21  # version 2, type CMD_VEL
    assert raw[1] == proto.FLAG_TAGGED  # FROM_ROBOT clear: the PC's frame
    assert raw[2] == 9
    assert raw[3:7] == b"\xd4\xc3\xb2\xa1"
    assert raw[7:11] == b"\x78\x56\x34\x12"
    assert raw[11:15] == b"\x04\x03\x02\x01"
    assert struct.unpack("<hhH", raw[15:21]) == (300, -150, 250)
    k = proto.derive_key(KEY, TO_ROBOT, 9)
    assert k != KEY and k != proto.derive_key(KEY, TO_HOST, 9) != proto.derive_key(KEY, TO_ROBOT, 8)
    assert raw[21:29] == proto.tag(k, raw[:21])
    assert int.from_bytes(raw[29:31], "little") == proto.crc16_dnp(raw[:29])
    assert len(raw) == 31


def test_telem_and_imu_carry_the_from_robot_flag():
    raw = proto.pack(proto.Imu(123, 0.5, -1.25, 9.81), 1, 0, KEY, session=1)
    assert raw[0] == 0x26 and raw[1] == proto.FLAG_TAGGED | proto.FLAG_FROM_ROBOT
    f = proto.unpack(raw, KEY, robot=0, direction=TO_HOST)
    assert f.message == proto.Imu(123, 0.5, -1.25, 9.81)
    assert struct.unpack("<Iihh", raw[15:27]) == (123, 500_000, -1250, 9810)


def test_cmd_vel_from_si_rounds_and_saturates():
    c = proto.CmdVel.from_si(0.5, -0.25, 0.25)
    assert (c.v_mm_s, c.omega_mrad_s, c.ttl_ms) == (500, -250, 250)
    assert c.v == 0.5 and c.omega == -0.25
    big = proto.CmdVel.from_si(100.0, -100.0, 1000.0)
    assert (big.v_mm_s, big.omega_mrad_s, big.ttl_ms) == (32767, -32768, 65535)


@given(messages, u32, st.integers(0, 2**32 - 1), keys, st.integers(0, 255), u32)
def test_round_trip(message, seq, t_ms, key, robot, session):
    wire = proto.encode(message, seq, t_ms, key, robot=robot, session=session)
    assert wire.endswith(b"\x00") and b"\x00" not in wire[:-1]
    way = proto.direction_of(message.TYPE)
    frame = proto.unpack(cobs.decode(wire[:-1]), key, robot=robot, direction=way)
    assert frame == proto.Frame(message, seq, t_ms, key is not None, robot, session, way)


@given(messages, u32, keys, st.data())
def test_every_single_bit_flip_is_rejected(message, seq, key, data):
    raw = proto.pack(message, seq, 7, key, session=SESSION)
    bit = data.draw(st.integers(0, 8 * len(raw) - 1))
    bad = bytearray(raw)
    bad[bit // 8] ^= 1 << (bit % 8)
    rx = _end(message, key)
    assert rx.feed(cobs.encode(bytes(bad)) + b"\x00") == []
    assert rx.rejected == 1


@given(messages, u32, keys, st.data())
def test_every_truncation_is_rejected(message, seq, key, data):
    raw = proto.pack(message, seq, 7, key, session=SESSION)
    cut = data.draw(st.integers(0, len(raw) - 1))
    with pytest.raises(proto.FrameError):
        proto.unpack(raw[:cut], key)
    rx = _end(message, key)
    assert rx.feed(cobs.encode(raw[:cut]) + b"\x00") == []
    assert rx.rejected == 1


def test_every_single_bit_flip_on_the_wire_is_counted_and_never_accepted():
    wire = _cmd(9)
    for bit in range(8 * (len(wire) - 1)):
        bad = bytearray(wire)
        bad[bit // 8] ^= 1 << (bit % 8)
        rx = proto.Receiver(KEY, 0, TO_ROBOT, SESSION)
        assert rx.feed(bytes(bad)) == []
        assert rx.accepted == 0


def test_stream_any_chunking_and_noise_between_frames():
    tx = proto.Sender(KEY, session=SESSION)
    wire = b"".join(tx.encode(proto.CmdVel(i, -i, 100), i) for i in range(20))
    rx = proto.Receiver(KEY, 0, TO_ROBOT, SESSION)
    frames = []
    junk = b"\x05\x07\x09\x00"  # a short bad packet: COBS decodes, too short -> length
    stream = junk + wire
    for i in range(0, len(stream), 7):
        frames += rx.feed(stream[i : i + 7])
    assert [f.message.v_mm_s for f in frames] == list(range(20))
    assert rx.counts["length"] + rx.counts["sync"] == 1
    assert rx.last_seq == 20


def test_overlong_run_without_delimiter_is_dropped_once_then_resyncs():
    rx = proto.Receiver(None, 0, TO_ROBOT, SESSION)
    frames = rx.feed(b"\x01" * 500 + b"\x00" + _cmd(1, None))
    assert len(frames) == 1
    assert rx.counts["length"] == 1


def test_reasons_counted():
    rx = proto.Receiver(KEY, 0, TO_ROBOT, SESSION)
    good = proto.pack(proto.Arm(5), 5, 0, KEY, session=SESSION)
    rx.feed(b"\x00\x02\x00")  # COBS code 0x02 then the delimiter: an incomplete block
    rx.feed(cobs.encode(b"\x21\x00\x05") + b"\x00")  # decodes, too short
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    rx.feed(cobs.encode(bytes(bad_crc)) + b"\x00")
    rx.feed(proto.encode(proto.Arm(), 5, 0, b"x" * 32, session=SESSION))  # wrong key
    rx.feed(proto.encode(proto.Arm(), 5, 0, None, session=SESSION))  # untagged while a key is set
    body = bytearray(good[:-2])
    body[0] = 0x2F  # unknown type, CRC recomputed
    rx.feed(cobs.encode(bytes(body) + proto.crc16_dnp(bytes(body)).to_bytes(2, "little")) + b"\x00")
    rx.feed(_telem(6))  # the robot's own frame sent back: wrong direction
    rx.feed(_cmd(6, robot=1))  # another robot's
    rx.feed(_cmd(6, session=SESSION + 1))  # another session (before a reboot)
    assert rx.feed(cobs.encode(good) + b"\x00")[0].seq == 5
    rx.feed(cobs.encode(good) + b"\x00")  # replayed
    assert rx.counts == {
        "sync": 1,
        "length": 1,
        "crc": 1,
        "tag": 2,
        "seq": 1,
        "decode": 1,
        "direction": 1,
        "robot": 1,
        "session": 1,
    }
    assert rx.accepted == 1


def test_bad_tag_frame_with_future_sequence_leaves_replay_state_unchanged():
    rx = proto.Receiver(KEY, 0, TO_ROBOT, SESSION)
    assert rx.feed(_cmd(10))
    forged = _cmd(2**32 - 1, b"attacker-key-0123456789", v=1000)
    assert rx.feed(forged) == []
    assert rx.counts["tag"] == 1
    assert rx.last_seq == 10
    assert [f.seq for f in rx.feed(_cmd(11))] == [11]


@pytest.mark.parametrize(
    ("last", "seq", "ok"),
    [
        (None, 0, True),
        (10, 11, True),
        (10, 10, False),
        (10, 9, False),
        (65535, 0, False),  # no wraparound: what a 16-bit window took as "ahead"
        (40_001, 1, False),  # a frame from 40,000 frames (13 min at 50 Hz) ago
        (0, 2**32 - 1, True),
        (2**32 - 1, 0, False),
    ],
)
def test_seq_window(last, seq, ok):
    assert proto.seq_advances(seq, last) is ok


def test_sender_never_wraps():
    tx = proto.Sender(session=SESSION, seq=2**32 - 2)
    rx = proto.Receiver(None, 0, TO_ROBOT, SESSION)
    assert [f.seq for f in rx.feed(tx.encode(proto.Heartbeat(), 0))] == [2**32 - 2]
    assert [f.seq for f in rx.feed(tx.encode(proto.Heartbeat(), 0))] == [2**32 - 1]
    with pytest.raises(OverflowError, match="renewed"):
        tx.encode(proto.Heartbeat(), 0)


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


def test_load_key_refuses_devices_fifos_directories_and_huge_files(tmp_path):
    import os

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)  # open() would wait for a writer forever
    with pytest.raises(ValueError, match="FIFO"):
        proto.load_key(str(fifo))
    with pytest.raises(ValueError, match="device"):
        proto.load_key("/dev/zero")  # read() would never end
    with pytest.raises(ValueError, match="directory"):
        proto.load_key(str(tmp_path))
    big = tmp_path / "big"
    big.write_text("00" * 10_000)
    with pytest.raises(ValueError, match="larger than"):
        proto.load_key(str(big))


def test_a_restarted_sender_resumes_after_the_receivers_last_seq():
    rx = proto.Receiver(KEY, 0, TO_ROBOT, SESSION)
    first = proto.Sender(KEY, session=SESSION, seq=65000)
    for i in range(600):
        rx.feed(first.encode(proto.Heartbeat(), i))
    restarted = proto.Sender(KEY, session=SESSION)
    assert rx.feed(restarted.encode(proto.Heartbeat(), 0)) == []  # seq 1 is behind
    restarted.resume_after(rx.last_seq)
    assert [f.seq for f in rx.feed(restarted.encode(proto.Heartbeat(), 0))] == [65600]


# -- reflection, foreign robots, old sessions: the PC's receiver --------------------------------


def test_pc_refuses_its_own_cmd_vel_echoed_and_genuine_telem_still_passes():
    """Reflection: with one key for both ways, an echoed CMD_VEL once passed the PC's receiver
    and moved its replay state past the firmware's TELEM numbers."""
    rx = proto.Receiver(KEY, 0, TO_HOST)
    assert rx.feed(_telem(1))
    assert rx.feed(_cmd(50_000)) == []  # the PC's own frame, sent back by a relay
    # the same bytes with the FROM_ROBOT flag set by a relay fail the tag (the direction's key)
    raw = bytearray(proto.pack(proto.CmdVel(300, 0, 250), 50_001, 0, KEY, session=SESSION))
    raw[1] |= proto.FLAG_FROM_ROBOT
    raw[-2:] = proto.crc16_dnp(bytes(raw[:-2])).to_bytes(2, "little")
    assert rx.feed(cobs.encode(bytes(raw)) + b"\x00") == []
    assert rx.counts["direction"] == 2 and rx.last_seq == 1
    assert [f.seq for f in rx.feed(_telem(2))] == [2]


def test_pc_learns_the_session_once_and_refuses_other_robots():
    rx = proto.Receiver(KEY, 5, TO_HOST)
    assert rx.feed(_telem(1, robot=4)) == [] and rx.counts["robot"] == 1
    assert rx.session is None  # a refused frame teaches nothing
    assert rx.feed(_telem(1, robot=5, session=77))
    assert rx.session == 77
    assert rx.feed(_telem(2, robot=5, session=78)) == []  # a reboot's (or a recording's) frame
    assert rx.counts["session"] == 1


def test_a_signed_frame_for_one_direction_never_verifies_for_the_other():
    """Even with the header checks skipped, the tag binds direction and robot (derived keys)."""
    raw = proto.pack(proto.Telem(0, 0, 0, 0, 0, 0, 1, 0, 0), 1, 0, KEY, session=SESSION)
    body = raw[: -proto.CRC_LEN - proto.TAG_LEN]
    tag = raw[-proto.CRC_LEN - proto.TAG_LEN : -proto.CRC_LEN]
    assert tag == proto.tag(proto.derive_key(KEY, TO_HOST, 0), body)
    assert tag != proto.tag(proto.derive_key(KEY, TO_ROBOT, 0), body)
    assert tag != proto.tag(proto.derive_key(KEY, TO_HOST, 1), body)
    assert tag != proto.tag(KEY, body)
