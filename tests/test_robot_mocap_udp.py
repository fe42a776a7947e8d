"""The LSMC motion-capture datagram: layout, round trip, clear errors."""

import math
import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st

from losavoid.robot import mocap_udp as mu

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
names = st.text(min_size=1, max_size=16).filter(
    lambda s: "\x00" not in s and len(s.encode("utf-8")) <= 16
)
bodies = st.lists(
    st.tuples(names, st.booleans(), finite, finite, finite, finite),
    max_size=12,
    unique_by=lambda b: b[0],
).map(lambda bs: tuple(mu.Body(*b) for b in bs))
frames = st.builds(mu.MocapFrame, st.integers(0, 65535), finite, bodies)


@given(frames)
def test_round_trip(frame):
    data = mu.encode(frame)
    assert len(data) == 16 + 56 * len(frame.bodies)
    assert mu.decode(data) == frame


def test_layout():
    f = mu.MocapFrame(7, 1.5, (mu.Body("robot", True, 1.0, 2.0, 0.0, math.pi / 2),))
    data = mu.encode(f)
    assert data[:16] == struct.pack("<4sBBHd", b"LSMC", 1, 1, 7, 1.5)
    assert data[16:32] == b"robot" + b"\x00" * 11
    assert data[32] == 1 and data[33:40] == bytes(7)
    assert struct.unpack("<dddd", data[40:]) == (1.0, 2.0, 0.0, math.pi / 2)
    assert mu.decode(data).body("robot").yaw == math.pi / 2
    assert mu.decode(data).body("nope") is None


@given(frames, st.data())
def test_truncated_or_extended_datagram_rejected(frame, data):
    raw = mu.encode(frame)
    cut = data.draw(st.integers(0, len(raw) - 1))
    with pytest.raises(mu.DatagramError, match="length"):
        mu.decode(raw[:cut])
    with pytest.raises(mu.DatagramError, match="length"):
        mu.decode(raw + b"\x00")


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda d: b"XXXX" + d[4:], "magic"),
        (lambda d: d[:4] + b"\x02" + d[5:], "version"),
        (lambda d: d[:16] + b"\x00" * 16 + d[32:], "name"),
        (lambda d: d[:16] + b"\xff" * 16 + d[32:], "not UTF-8"),
        (lambda d: d[:32] + b"\x02" + d[33:], "valid"),
        (lambda d: d[:8] + struct.pack("<d", math.inf) + d[16:], "t: inf"),
    ],
)
def test_bad_fields_named(mutate, match):
    raw = mu.encode(mu.MocapFrame(1, 0.0, (mu.Body("robot", True, 0.0, 0.0),)))
    with pytest.raises(mu.DatagramError, match=match):
        mu.decode(mutate(raw))


def test_non_finite_pose_is_invalid_and_encode_checks_fields():
    raw = mu.encode(mu.MocapFrame(1, 0.0, (mu.Body("robot", True, math.nan, 0.0),)))
    assert mu.decode(raw).bodies[0].valid is False
    with pytest.raises(mu.DatagramError, match="body name"):
        mu.encode(mu.MocapFrame(1, 0.0, (mu.Body("x" * 17, True, 0.0, 0.0),)))
    with pytest.raises(mu.DatagramError, match="duplicate"):
        mu.encode(mu.MocapFrame(1, 0.0, (mu.Body("a", True, 0, 0), mu.Body("a", True, 0, 0))))
    with pytest.raises(mu.DatagramError, match="frame"):
        mu.encode(mu.MocapFrame(70000, 0.0, ()))
