"""Links over a real pseudo-terminal and real loopback UDP sockets; XBee frames and URLs."""

from __future__ import annotations

import os
import select
import socket
import time

import pytest
from hypothesis import given
from hypothesis import strategies as st

from losavoid.robot.links import (
    LinkError,
    UdpLink,
    open_link,
    parse_link_url,
    parse_xbee_dest,
)


def _read_fd(fd: int, n: int, timeout: float = 2.0) -> bytes:
    out = b""
    end = time.monotonic() + timeout
    while len(out) < n and time.monotonic() < end:
        r, _, _ = select.select([fd], [], [], 0.05)
        if r:
            out += os.read(fd, 4096)
    return out


def _receive_all(link, n: int, timeout: float = 2.0) -> bytes:
    out = b""
    end = time.monotonic() + timeout
    while len(out) < n and time.monotonic() < end:
        chunk = link.receive(0.05)
        if chunk:
            out += chunk
    return out


def _raw_pty() -> tuple[int, int, str]:
    import tty

    master, slave = os.openpty()
    tty.setraw(slave)
    return master, slave, os.ttyname(slave)


def test_serial_link_round_trip_over_a_pty():
    master, slave, name = _raw_pty()
    link = open_link(f"serial://{name}?baud=115200")
    try:
        assert link.state == "connected"
        link.send(b"\x01\x02hello\x00")
        assert _read_fd(master, 8) == b"\x01\x02hello\x00"
        os.write(master, b"telem\x00")
        assert _receive_all(link, 6) == b"telem\x00"
        t0 = time.monotonic()
        assert link.receive(0.1) is None  # a timeout, not a hang
        assert 0.05 < time.monotonic() - t0 < 1.0
    finally:
        link.close()
        os.close(master)
        os.close(slave)
    assert link.state == "closed"
    assert link.send(b"x") is False


def test_serial_link_reconnects_after_the_cable_is_pulled(tmp_path):
    """The device path is a symlink (as the virtual robot's --pty-link): pull, replug, talk."""
    path = tmp_path / "robot"
    m1, s1, n1 = _raw_pty()
    path.symlink_to(n1)
    link = open_link(f"serial://{path}")
    try:
        os.write(m1, b"a")
        assert _receive_all(link, 1) == b"a"
        os.close(s1)
        os.close(m1)  # cable pulled: reads on the device fail
        end = time.monotonic() + 3
        while link.state != "lost" and time.monotonic() < end:
            time.sleep(0.02)
        assert link.state == "lost"
        assert link.send(b"lost") is True  # queued and counted as dropped, never raises
        m2, s2, n2 = _raw_pty()
        path.unlink()
        path.symlink_to(n2)
        end = time.monotonic() + 3
        while link.state != "connected" and time.monotonic() < end:
            time.sleep(0.02)
        assert link.state == "connected"
        link.send(b"back\x00")
        assert _read_fd(m2, 5).endswith(b"back\x00")
        os.write(m2, b"ok")
        assert _receive_all(link, 2) == b"ok"
        assert link.stats["opened"] == 2
        os.close(m2)
        os.close(s2)
    finally:
        link.close()


def test_udp_link_round_trip_over_loopback():
    server = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    server.bind(("127.0.0.1", 0))
    server.settimeout(2.0)
    port = server.getsockname()[1]
    link = open_link(f"udp://127.0.0.1:{port}")
    try:
        link.send(b"cmd")
        data, addr = server.recvfrom(100)
        assert data == b"cmd"
        server.sendto(b"telem", addr)
        assert link.receive(2.0) == b"telem"
        assert link.receive(0.0) is None
    finally:
        link.close()
        server.close()


def test_udp_link_survives_an_absent_peer():
    """Port unreachable errors are counted, never raised into the loop."""
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    link = UdpLink("127.0.0.1", port)
    try:
        for _ in range(5):
            assert link.send(b"x")
        time.sleep(0.2)
        assert link.receive(0.05) is None
        assert link.state == "connected"
    finally:
        link.close()


@pytest.mark.parametrize(
    ("url", "message"),
    [
        ("tcp://h:1", "unknown scheme tcp (known: serial, xbee, udp)"),
        ("/dev/ttyUSB0", "unknown scheme (none) (known: serial, xbee, udp)"),
        ("udp://127.0.0.1:abc", "udp: bad port"),
        ("udp://127.0.0.1", "udp: bad port"),
        ("udp://127.0.0.1:70000", "udp: bad port"),
        ("udp://:5000", "udp: missing host"),
        ("serial:///dev/does-not-exist-42", "serial: no such device /dev/does-not-exist-42"),
        ("serial://", "serial: missing device path"),
        ("serial:///dev/null?baud=fast", "serial: bad baud 'fast'"),
        ("serial:///dev/null?speed=9600", "serial: unknown option 'speed' (known: baud)"),
        ("xbee:///dev/null", "xbee: missing dest"),
        ("xbee:///dev/null?dest=12", "xbee: bad dest '12'"),
        ("xbee:///dev/nope-42?dest=broadcast", "xbee: no such device /dev/nope-42"),
    ],
)
def test_bad_urls_fail_with_one_line(url, message):
    with pytest.raises(LinkError) as err:
        open_link(url)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_url_parts():
    u = parse_link_url("xbee:///dev/ttyUSB0?dest=0013a20040a1b2c3&baud=57600")
    assert (u.scheme, u.path, u.options["baud"]) == ("xbee", "/dev/ttyUSB0", "57600")
    assert parse_xbee_dest(u.options["dest"]) == "0013A20040A1B2C3"
    assert parse_xbee_dest("BROADCAST") == "broadcast"
    assert parse_link_url("udp://localhost:9000").port == 9000


@given(st.integers(1, 65535))
def test_udp_ports_parse(port):
    assert parse_link_url(f"udp://10.0.0.2:{port}").port == port


@given(st.binary(min_size=1, max_size=100), st.integers(0, 2**64 - 1), st.integers(1, 255))
def test_xbee_transmit_frames_round_trip(payload, address, frame_id):
    """What XBeeLink hands the radio: digi-xbee's own API frames, escaped or not."""
    from digi.xbee.models.address import XBee16BitAddress, XBee64BitAddress
    from digi.xbee.models.mode import OperatingMode
    from digi.xbee.packets.common import TransmitPacket

    x64 = XBee64BitAddress.from_hex_string(f"{address:016X}")
    packet = TransmitPacket(frame_id, x64, XBee16BitAddress.UNKNOWN_ADDRESS, 0, 0, payload)
    from digi.xbee.packets.base import XBeePacket

    escaped = packet.output(escaped=True)
    assert b"\x11" not in escaped[1:] and b"\x13" not in escaped[1:]  # XON/XOFF escaped
    for raw in (packet.output(), XBeePacket.unescape_data(escaped)):
        back = TransmitPacket.create_packet(raw, OperatingMode.API_MODE)
        assert back.rf_data == payload
        assert back.x64bit_dest_addr == x64
        assert back.frame_id == frame_id


def test_xbee_transmit_status_names_are_counted():
    """The writer counts each radio transmit status by name (unicast delivery is surfaced)."""
    from digi.xbee.models.address import XBee16BitAddress
    from digi.xbee.models.mode import OperatingMode
    from digi.xbee.models.status import TransmitStatus
    from digi.xbee.packets.common import TransmitStatusPacket

    from losavoid.robot.links import XBeeLink

    pkt = TransmitStatusPacket(7, XBee16BitAddress.UNKNOWN_ADDRESS, 3, TransmitStatus.NO_ACK)
    back = TransmitStatusPacket.create_packet(pkt.output(), OperatingMode.API_MODE)
    assert back.transmit_status == TransmitStatus.NO_ACK
    link = XBeeLink.__new__(XBeeLink)
    from collections import Counter

    from losavoid.robot.links import MAX_TX_FAILURES

    link.stats, link.last_status, link.tx_failures = Counter(), "", 0
    link._state, link._device, link._on_error, link.last_error = "connected", object(), None, ""
    link._status(back.transmit_status.description)
    assert link.stats["tx_status_no_acknowledgement_received"] == 1
    assert link.last_status == "No acknowledgement received"
    for _ in range(MAX_TX_FAILURES - 1):
        link._status(back.transmit_status.description)
    assert link.state == "lost"  # undelivered frames in a row: the runtime e-stops on this
    link._status(TransmitStatus.SUCCESS.description)
    assert link.state == "connected" and link.tx_failures == 0
