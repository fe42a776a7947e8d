"""Command links to the robot, opened from URLs: serial, XBee (API mode), UDP.

Every link has the same small face (``Link``): ``send(data)`` queues bytes and
returns at once, ``receive(timeout)`` returns the next chunk of received bytes
or ``None`` when ``timeout`` seconds pass, ``close()``, and ``state`` (one of
``LINK_STATES``). A reader thread fills a queue and polls with a timeout so it
sees its stop flag; a writer thread drains the send queue. Neither ever raises
into the caller: errors are counted in ``stats`` and the last one is kept in
``last_error``. A serial or XBee link whose device disappears (a cable pulled)
goes to ``lost`` and reopens the same path every ``reconnect_interval`` s.

Bytes are a stream on serial (frames are split on the 0x00 delimiter by the
caller), one datagram per chunk on UDP, one RF payload per chunk on XBee.

URLs (registered in ``losavoid.io.urls``, which ``losavoid schemes`` lists; nothing is
guessed)::

    serial:///dev/ttyUSB0?baud=115200     pyserial, 8N1; baud defaults to 115200
    xbee:///dev/ttyUSB0?dest=0013A20040A1B2C3[&baud=9600]
                                          digi-xbee, API mode, unicast to the 64-bit
                                          address with the transmit status counted;
                                          dest=broadcast sends unacknowledged broadcasts
    udp://host:port                       datagrams to host:port; replies are read on the
                                          same socket (development, the rig)
"""

from __future__ import annotations

import contextlib
import os
import queue
import socket
import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Protocol

from losavoid.io import urls
from losavoid.io.urls import RobotURL

LINK_STATES = ("connecting", "connected", "lost", "closed")
DEFAULT_BAUD = 115200
XBEE_DEFAULT_BAUD = 9600
SEND_QUEUE = 64  # frames; when full the oldest is dropped (the newest command matters)
POLL = 0.05  # s: how often reader threads look at their stop flag
MAX_TX_FAILURES = 10  # XBee unicast: this many undelivered frames in a row -> state "lost"


class LinkError(ValueError):
    """A link that cannot be opened; the message is one line naming the part at fault."""


class Link(Protocol):
    """The transport face the runtime uses."""

    url: str

    def send(self, data: bytes) -> bool:
        """Queue ``data``; False when the link is closed. Never blocks."""
        ...

    def receive(self, timeout: float) -> bytes | None:
        """The next received chunk, or None after ``timeout`` s."""
        ...

    def close(self) -> None: ...

    @property
    def state(self) -> str: ...


LinkURL = RobotURL  # a link URL split by ``losavoid.io.urls.split_url``


def parse_link_url(url: str) -> RobotURL:
    """Split ``url`` and check it as its driver would; LinkError with one line otherwise."""
    return urls.check_url("link", url)


def _check_options(u: RobotURL, known: tuple[str, ...]) -> None:
    urls.unknown_options(u, known, LinkError)


def _baud(u: RobotURL, default: int) -> int:
    raw = u.options.get("baud", str(default))
    try:
        baud = int(raw)
    except ValueError:
        baud = 0
    if baud <= 0:
        raise LinkError(f"{u.scheme}: bad baud {raw!r} (a positive integer)")
    return baud


def _device_path(u: RobotURL) -> str:
    if not u.path or u.path == "/":
        raise LinkError(f"{u.scheme}: missing device path (e.g. {u.scheme}:///dev/ttyUSB0)")
    return u.path


def _device(u: RobotURL) -> str:
    """The device path, which must exist now (checked when the link opens)."""
    _device_path(u)
    if not os.path.exists(u.path):
        raise LinkError(f"{u.scheme}: no such device {u.path}")
    return u.path


class _Threaded:
    """Reader/writer threads, queues, counters and the connection state."""

    def __init__(self, url: str, on_error: Callable[[str], None] | None = None):
        self.url = url
        self._rx: queue.Queue[bytes] = queue.Queue()
        self._tx: queue.Queue[bytes] = queue.Queue(SEND_QUEUE)
        self._stop = threading.Event()
        self._state = "connecting"
        self.stats: Counter[str] = Counter()
        self.last_error = ""
        self._on_error = on_error
        self._threads: list[threading.Thread] = []

    @property
    def state(self) -> str:
        """``connecting``, ``connected``, ``lost`` (reconnecting) or ``closed``."""
        return self._state

    def _start(self, *targets: Callable[[], None]) -> None:
        for target in targets:
            th = threading.Thread(target=self._guard(target), daemon=True, name=self.url)
            th.start()
            self._threads.append(th)

    def _guard(self, target: Callable[[], None]) -> Callable[[], None]:
        def run() -> None:
            while not self._stop.is_set():
                try:
                    target()
                    return
                except Exception as err:  # the thread must survive anything
                    self._error("thread", err)
                    time.sleep(POLL)

        return run

    def _error(self, where: str, err: BaseException | str) -> None:
        self.stats[f"error_{where}"] += 1
        self.last_error = f"{where}: {err}"
        if self._on_error is not None:
            with contextlib.suppress(Exception):
                self._on_error(self.last_error)

    def send(self, data: bytes) -> bool:
        """Queue ``data`` for the writer thread (drops the oldest when full)."""
        if self._state == "closed":
            return False
        while True:
            try:
                self._tx.put_nowait(bytes(data))
                return True
            except queue.Full:
                with contextlib.suppress(queue.Empty):
                    self._tx.get_nowait()
                    self.stats["tx_dropped_full"] += 1

    def receive(self, timeout: float) -> bytes | None:
        """The next received chunk, or None after ``timeout`` s (0: do not wait)."""
        try:
            if timeout <= 0:
                return self._rx.get_nowait()
            return self._rx.get(timeout=timeout)
        except queue.Empty:
            return None

    def _next_tx(self) -> bytes | None:
        try:
            return self._tx.get(timeout=POLL)
        except queue.Empty:
            return None

    def _writer(self) -> None:
        """The writer thread: every queued frame to :meth:`_write`, until stopped."""
        while not self._stop.is_set():
            data = self._next_tx()
            if data is not None:
                self._write(data)

    def _write(self, data: bytes) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def close(self, drain: float = 0.5) -> None:
        """Send what is queued (up to ``drain`` s), stop the threads, release the device."""
        end = time.monotonic() + drain
        while self._state == "connected" and not self._tx.empty() and time.monotonic() < end:
            time.sleep(0.005)
        time.sleep(0.01 if self._state == "connected" else 0.0)  # the last write in flight
        self._stop.set()
        self._state = "closed"
        for th in self._threads:
            th.join(timeout=1.0)
        self._release()

    def _release(self) -> None:  # pragma: no cover - overridden
        pass


class SerialLink(_Threaded):
    """pyserial link with reconnection; ``serial:///dev/ttyX?baud=N``."""

    def __init__(self, path: str, baud: int, url: str = "", reconnect_interval: float = 0.2):
        super().__init__(url or f"serial://{path}?baud={baud}")
        self.path, self.baud, self.reconnect_interval = path, baud, reconnect_interval
        self._port = None
        self._lock = threading.Lock()
        self._open()  # the first open fails loudly (LinkError); later ones retry quietly
        self._start(self._reader, self._writer)

    def _open(self) -> None:
        import serial

        try:
            port = serial.Serial(self.path, self.baud, timeout=POLL, write_timeout=POLL)
        except (serial.SerialException, OSError) as err:
            raise LinkError(f"serial: cannot open {self.path}: {err}") from None
        with self._lock:
            self._port = port
        self._state = "connected"
        self.stats["opened"] += 1

    def _drop(self, where: str, err: BaseException) -> None:
        with self._lock:
            port, self._port = self._port, None
        if port is not None:
            with contextlib.suppress(Exception):
                port.close()
        if self._state != "closed":
            self._state = "lost"
            self._error(where, err)

    def _reader(self) -> None:
        import serial

        while not self._stop.is_set():
            port = self._port
            if port is None:
                try:
                    self._open()
                except LinkError:
                    self._stop.wait(self.reconnect_interval)
                continue
            try:
                data = port.read(max(1, port.in_waiting))
            except (serial.SerialException, OSError, TypeError, AttributeError) as err:
                self._drop("read", err)
                continue
            if data:
                self.stats["rx_bytes"] += len(data)
                self._rx.put(data)

    def _write(self, data: bytes) -> None:
        import serial

        port = self._port
        if port is None:
            self.stats["tx_dropped_lost"] += 1
            return
        try:
            port.write(data)
            self.stats["tx_frames"] += 1
        except serial.SerialTimeoutException:
            self.stats["tx_dropped_timeout"] += 1
        except (serial.SerialException, OSError, TypeError, AttributeError) as err:
            self._drop("write", err)

    def _release(self) -> None:
        with self._lock:
            port, self._port = self._port, None
        if port is not None:
            with contextlib.suppress(Exception):
                port.close()


class UdpLink(_Threaded):
    """Datagrams to ``host:port``; replies read on the same (ephemeral) socket."""

    def __init__(self, host: str, port: int, url: str = ""):
        super().__init__(url or f"udp://{host}:{port}")
        try:
            self.remote = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)[0][4]
        except (OSError, UnicodeError) as err:
            raise LinkError(f"udp: cannot resolve {host}: {err}") from None
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("0.0.0.0" if host not in ("127.0.0.1", "localhost") else host, 0))
        self.sock.settimeout(POLL)
        self._state = "connected"
        self._start(self._reader, self._writer)

    def _reader(self) -> None:
        while not self._stop.is_set():
            try:
                data, _addr = self.sock.recvfrom(65535)
            except TimeoutError:
                continue
            except OSError as err:  # ICMP port unreachable and the like: keep going
                if self._stop.is_set():
                    return
                self._error("read", err)
                self._stop.wait(POLL)
                continue
            self.stats["rx_bytes"] += len(data)
            self._rx.put(data)

    def _write(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.remote)
            self.stats["tx_frames"] += 1
        except OSError as err:
            self._error("write", err)

    def _release(self) -> None:
        self.sock.close()


class XBeeLink(_Threaded):
    """digi-xbee in API mode: unicast with the transmit status counted, or broadcast.

    Unicast sends wait for the radio's transmit status in the writer thread
    (never in the caller); ``stats`` counts ``tx_status_<name>`` for each
    status and ``last_status`` keeps the latest. Broadcast frames get no
    acknowledgement (``tx_broadcast``).
    """

    def __init__(self, path: str, baud: int, dest: str, url: str = "", device=None):
        super().__init__(url or f"xbee://{path}?dest={dest}&baud={baud}")
        self.path, self.baud, self.dest = path, baud, dest
        self.last_status = ""
        self.tx_failures = 0  # unicast frames in a row without a successful transmit status
        self._device = device
        self._remote = None
        self._open_device()
        self._start(self._writer, self._watch)

    def _open_device(self) -> None:
        from digi.xbee.devices import RemoteXBeeDevice, XBeeDevice
        from digi.xbee.exception import XBeeException
        from digi.xbee.models.address import XBee64BitAddress

        try:
            if self._device is None:
                self._device = XBeeDevice(self.path, self.baud)
            if not self._device.is_open():
                self._device.open()
        except (XBeeException, OSError) as err:
            self._device = None
            raise LinkError(f"xbee: cannot open {self.path}: {err}") from None
        if self.dest != "broadcast":
            self._remote = RemoteXBeeDevice(
                self._device, XBee64BitAddress.from_hex_string(self.dest)
            )
        self._device.add_data_received_callback(self._received)
        self._state = "connected"
        self.stats["opened"] += 1

    def _received(self, message) -> None:
        data = bytes(message.data)
        self.stats["rx_bytes"] += len(data)
        self._rx.put(data)

    def _write(self, data: bytes) -> None:
        from digi.xbee.exception import TimeoutException, TransmitException, XBeeException

        dev = self._device
        if dev is None:
            self.stats["tx_dropped_lost"] += 1
            return
        try:
            if self._remote is None:
                dev.send_data_broadcast(data)
                self.stats["tx_broadcast"] += 1
            else:
                response = dev.send_data(self._remote, data)
                self._status(response.transmit_status.description)
        except TransmitException as err:
            self._status(err.transmit_status.description)
        except TimeoutException as err:
            self._status("timeout")
            self._error("write", err)
        except (XBeeException, OSError) as err:
            self._lose("write", err)

    def _status(self, description: str) -> None:
        """Count a transmit status; ``MAX_TX_FAILURES`` failures in a row mean the link is lost
        (the runtime e-stops on that), the next success that it is back."""
        self.last_status = description
        key = "".join(c if c.isalnum() else "_" for c in description.lower()).strip("_")
        self.stats[f"tx_status_{key}"] += 1
        if key == "success":
            self.tx_failures = 0
            if self._state == "lost" and self._device is not None:
                self._state = "connected"
        else:
            self.tx_failures += 1
            if self.tx_failures >= MAX_TX_FAILURES and self._state == "connected":
                self._state = "lost"
                self._error("delivery", f"{self.tx_failures} unicast frames not delivered")

    def _lose(self, where: str, err: BaseException) -> None:
        dev, self._device = self._device, None
        if dev is not None:
            with contextlib.suppress(Exception):
                dev.close()
        if self._state != "closed":
            self._state = "lost"
            self._error(where, err)

    def _watch(self) -> None:
        """Reopen the radio after it disappears (a cable pulled)."""
        while not self._stop.is_set():
            self._stop.wait(0.2)
            dev = self._device
            if dev is not None and not dev.is_open():
                self._lose("device", "closed")
            if self._device is None and not self._stop.is_set():
                with contextlib.suppress(LinkError):
                    self._open_device()

    def _release(self) -> None:
        dev, self._device = self._device, None
        if dev is not None:
            with contextlib.suppress(Exception):
                dev.close()


def _check_serial(u: RobotURL) -> None:
    _check_options(u, ("baud",))
    _baud(u, DEFAULT_BAUD)
    _device_path(u)


def _open_serial(u: RobotURL) -> Link:
    return SerialLink(_device(u), _baud(u, DEFAULT_BAUD), u.url)


XBEE_DEST_HINT = "16 hex digits, e.g. dest=0013A20040A1B2C3, or dest=broadcast"


def parse_xbee_dest(raw: str | None) -> str:
    """The XBee destination: a 64-bit address as 16 upper-case hex digits, or ``broadcast``."""
    if raw is None:
        raise LinkError(f"xbee: missing dest ({XBEE_DEST_HINT})")
    if raw.lower() == "broadcast":
        return "broadcast"
    hexdigits = "0123456789ABCDEF"
    if len(raw) != 16 or any(c not in hexdigits for c in raw.upper()):
        raise LinkError(f"xbee: bad dest {raw!r} ({XBEE_DEST_HINT})")
    return raw.upper()


def _check_xbee(u: RobotURL) -> None:
    _check_options(u, ("dest", "baud"))
    parse_xbee_dest(u.options.get("dest"))
    _baud(u, XBEE_DEFAULT_BAUD)
    _device_path(u)


def _open_xbee(u: RobotURL) -> Link:
    dest = parse_xbee_dest(u.options.get("dest"))
    return XBeeLink(_device(u), _baud(u, XBEE_DEFAULT_BAUD), dest, u.url)


def _check_udp(u: RobotURL) -> None:
    _check_options(u, ())
    if u.port is None or not 0 < u.port < 65536:
        raise LinkError(f"udp: bad port in {u.url} (expected udp://host:port, port 1-65535)")
    if not u.host:
        raise LinkError(f"udp: missing host in {u.url} (expected udp://host:port)")


def _open_udp(u: RobotURL) -> Link:
    assert u.port is not None
    return UdpLink(u.host, u.port, u.url)


urls.set_error("link", LinkError)
urls.register_scheme(
    "link",
    "serial",
    _open_serial,
    check=_check_serial,
    example="serial:///dev/ttyUSB0?baud=115200",
    help="pyserial, 8N1; baud defaults to 115200",
)
urls.register_scheme(
    "link",
    "xbee",
    _open_xbee,
    check=_check_xbee,
    example="xbee:///dev/ttyUSB0?dest=0013A20040A1B2C3&baud=9600",
    help="digi-xbee in API mode, unicast with transmit status (dest=broadcast: unacknowledged)",
)
urls.register_scheme(
    "link",
    "udp",
    _open_udp,
    check=_check_udp,
    example="udp://HOST:PORT",
    help="datagrams to HOST:PORT, replies on the same socket (development, the rig)",
)


def open_link(url: str) -> Link:
    """Open the link a URL names (see the module docstring); LinkError on a bad URL or device."""
    return urls.open_url("link", url)
