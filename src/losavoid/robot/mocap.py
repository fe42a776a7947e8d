"""Pose sources: the latest pose of each named rigid body from motion capture, opened from URLs.

A ``PoseSource`` keeps, per body name, the latest ``BodyPose``: position
(m), yaw (rad, CCW from the world x axis), validity, the capture time (s, the
capture system's clock) and the receive time (s, this machine's
``time.monotonic()``, stamped on receipt). A worker thread fills it; reading
never blocks. The runtime treats a pose older than its ``max_age`` (by receive
time) or marked invalid as no pose at all, and stops the robot.

URLs (registered in ``losavoid.io.urls``, which ``losavoid schemes`` lists)::

    udp://127.0.0.1:PORT       the LSMC datagram stream (``losavoid.robot.mocap_udp``),
                               listening on PORT (host: the address to bind)
    natnet://HOST[?local=IP&multicast=0|1&timeout=S]
                               OptiTrack Motive through the pure-Python ``natnet`` client
    vicon://HOST, optitrack://HOST, qualisys://HOST, vrpn://HOST, mock://
                               the ``motioncapture`` package (libmotioncapture); its
                               connect blocks without a server, so it runs in a worker and
                               fails after ``timeout`` s (default 5)
    replay:///path/log.mcap[?speed=1]
                               the poses of a recorded runtime log, replayed on the clock
"""

from __future__ import annotations

import contextlib
import math
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from losavoid.io import urls
from losavoid.io.urls import RobotURL
from losavoid.robot import mocap_udp
from losavoid.robot.freshness import BodyFreshness, FreshnessRules

POLL = 0.05  # s: how often workers look at their stop flag
CONNECT_TIMEOUT = 5.0  # s
MOTIONCAPTURE_KINDS = ("vicon", "optitrack", "qualisys", "vrpn", "nokov", "motionanalysis", "mock")


class PoseSourceError(ValueError):
    """A pose source that cannot be opened; one line naming the part at fault."""


@dataclass(frozen=True)
class BodyPose:
    """One body's pose: x, y, z (m), yaw (rad), valid, capture time and receive time (s)."""

    name: str
    x: float
    y: float
    z: float
    yaw: float
    valid: bool
    capture_time: float
    receive_time: float
    frame: int | None = None  # the source's frame number, if it has one (LSMC: u16, wraps)


def yaw_from_quaternion(w: float, x: float, y: float, z: float) -> float:
    """Heading (rad, CCW about +z) of a unit quaternion (w, x, y, z): the ZYX yaw."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class PoseSource:
    """Latest pose per body, filled by a worker thread; ``latest(name)`` never blocks."""

    def __init__(self, url: str, clock: Callable[[], float] = time.monotonic):
        self.url = url
        self.clock = clock
        self._poses: dict[str, BodyPose] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.frames = 0
        self.errors = 0
        self.last_error = ""
        self.rules = FreshnessRules()  # the robot command sets these from its options
        self._fresh: dict[str, BodyFreshness] = {}

    def _run(self, target: Callable[[], None]) -> None:
        def guarded() -> None:
            while not self._stop.is_set():
                try:
                    target()
                    return
                except Exception as err:  # keep the worker alive; count what went wrong
                    self.errors += 1
                    self.last_error = str(err)
                    self._stop.wait(POLL)

        self._thread = threading.Thread(target=guarded, daemon=True, name=self.url)
        self._thread.start()

    def _store(self, poses: list[BodyPose]) -> None:
        """Keep each pose that is new by its capture stamp (``losavoid.robot.freshness``); an
        invalid pose is always kept (the runtime stops on it)."""
        with self._lock:
            for p in poses:
                fresh = self._fresh.get(p.name)
                if fresh is None or fresh.rules is not self.rules:
                    fresh = self._fresh[p.name] = BodyFreshness(self.rules)
                if not p.valid or fresh.admit(p.capture_time, p.receive_time, p.frame):
                    self._poses[p.name] = p
            self.frames += 1

    def refused_counts(self) -> dict[str, dict[str, int]]:
        """Samples refused as not fresh, per body and cause, over the whole stream."""
        with self._lock:
            return {n: dict(f.total) for n, f in self._fresh.items() if f.total}

    def stale_cause(self, name: str) -> str:
        """Why body ``name``'s samples were refused since its last fresh pose ('' if none)."""
        with self._lock:
            fresh = self._fresh.get(name)
            return fresh.cause() if fresh is not None else ""

    def latest(self, name: str) -> BodyPose | None:
        """The latest pose of body ``name``, or None if never seen."""
        with self._lock:
            return self._poses.get(name)

    def names(self) -> list[str]:
        """Names of the bodies seen so far."""
        with self._lock:
            return sorted(self._poses)

    def close(self) -> None:
        """Stop the worker (a daemon thread stuck in a C call is left to die with the process)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        self._release()

    def _release(self) -> None:
        pass


class UdpPoseSource(PoseSource):
    """LSMC datagrams on a bound UDP port; undecodable datagrams are counted in ``errors``."""

    def __init__(self, host: str, port: int, url: str = ""):
        super().__init__(url or f"udp://{host}:{port}")
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError as err:
            self.sock.close()
            raise PoseSourceError(f"udp: cannot listen on {host}:{port}: {err}") from None
        self.sock.settimeout(POLL)
        self.port = self.sock.getsockname()[1]
        self._run(self._reader)

    def _reader(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.sock.recv(65535)
            except TimeoutError:
                continue
            except OSError:
                if self._stop.is_set():
                    return
                raise
            now = self.clock()
            try:
                frame = mocap_udp.decode(data)
            except mocap_udp.DatagramError as err:
                self.errors += 1
                self.last_error = str(err)
                continue
            self._store(
                [
                    BodyPose(b.name, b.x, b.y, b.z, b.yaw, b.valid, frame.t, now, frame.frame)
                    for b in frame.bodies
                ]
            )

    def _release(self) -> None:
        self.sock.close()


def _connect_in_worker(connect: Callable[[], object], what: str, timeout: float) -> object:
    """Run a blocking ``connect`` in a daemon thread; PoseSourceError after ``timeout`` s."""
    box: dict[str, object] = {}

    def work() -> None:
        try:
            box["value"] = connect()
        except Exception as err:
            box["error"] = err

    th = threading.Thread(target=work, daemon=True, name=f"connect {what}")
    th.start()
    th.join(timeout)
    if th.is_alive():
        raise PoseSourceError(f"{what}: no answer within {timeout:g} s")
    if "error" in box:
        raise PoseSourceError(f"{what}: {box['error'] or type(box['error']).__name__}")
    return box["value"]


class MotionCapturePoseSource(PoseSource):
    """The ``motioncapture`` package (Vicon, OptiTrack, Qualisys, VRPN, ...).

    Frames carry no capture time through the Python binding, so the capture
    time is the receive time. A body missing from a frame keeps its last pose,
    which then ages out.
    """

    def __init__(self, kind: str, host: str, timeout: float = CONNECT_TIMEOUT, url: str = ""):
        super().__init__(url or f"{kind}://{host}")
        import motioncapture

        cfg = {"hostname": host} if host else {}
        what = f"{kind}://{host}"
        self.mc = _connect_in_worker(lambda: motioncapture.connect(kind, cfg), what, timeout)
        self._run(self._reader)

    def _reader(self) -> None:
        while not self._stop.is_set():
            self.mc.waitForNextFrame()
            now = self.clock()
            poses = []
            for name, rb in self.mc.rigidBodies.items():
                p, q = rb.position, rb.rotation
                yaw = yaw_from_quaternion(q.w, q.x, q.y, q.z)
                finite = all(math.isfinite(v) for v in (*p, yaw))
                poses.append(BodyPose(name, p[0], p[1], p[2], yaw, finite, now, now))
            self._store(poses)


def natnet_body_poses(frame, names: dict[int, str], now: float) -> list[BodyPose]:
    """BodyPoses of a ``natnet`` DataFrame's rigid bodies (names by id from the model list).

    NatNet quaternions are (x, y, z, w); ``tracking_valid`` None (old servers) counts as valid.
    """
    t = float(frame.suffix.timestamp) if frame.suffix is not None else now
    out = []
    for rb in frame.rigid_bodies:
        qx, qy, qz, qw = rb.rot
        yaw = yaw_from_quaternion(qw, qx, qy, qz)
        valid = rb.tracking_valid is not False and all(math.isfinite(v) for v in (*rb.pos, yaw))
        name = names.get(rb.id_num, str(rb.id_num))
        out.append(BodyPose(name, rb.pos[0], rb.pos[1], rb.pos[2], yaw, valid, t, now))
    return out


class NatNetPoseSource(PoseSource):
    """OptiTrack NatNet through the pure-Python ``natnet`` client (asynchronous threads)."""

    def __init__(
        self,
        host: str,
        local: str = "0.0.0.0",
        multicast: bool = True,
        timeout: float = CONNECT_TIMEOUT,
        url: str = "",
    ):
        super().__init__(url or f"natnet://{host}")
        from natnet import NatNetClient

        self.client = NatNetClient(
            server_ip_address=host, local_ip_address=local, use_multicast=multicast
        )
        self._names: dict[int, str] = {}
        self.client.on_data_description_received_event.handlers.append(self._descriptions)
        self.client.on_data_frame_received_event.handlers.append(self._frame)
        try:
            self.client.connect(timeout=timeout)
        except TimeoutError:
            raise PoseSourceError(
                f"natnet://{host}: no server answered within {timeout:g} s"
            ) from None
        except OSError as err:
            raise PoseSourceError(f"natnet://{host}: {err}") from None
        self.client.request_modeldef()
        self.client.run_async()

    def _descriptions(self, desc) -> None:
        self._names.update({rb.id_num: rb.name for rb in desc.rigid_bodies if rb.name})

    def _frame(self, frame) -> None:
        self._store(natnet_body_poses(frame, self._names, self.clock()))

    def _release(self) -> None:
        with contextlib.suppress(Exception):
            self.client.shutdown()


class ReplayPoseSource(PoseSource):
    """The poses of a recorded runtime log, replayed at ``speed`` x real time from opening."""

    def __init__(self, path: str, speed: float = 1.0, url: str = ""):
        super().__init__(url or f"replay://{path}")
        from losavoid.robot.log import read_log

        try:
            self.records = read_log(path).poses
        except (OSError, ValueError) as err:
            raise PoseSourceError(f"replay: cannot read {path}: {err}") from None
        if not self.records:
            raise PoseSourceError(f"replay: {path} holds no poses")
        self.speed = speed
        self._run(self._player)

    def _player(self) -> None:
        t0_log = self.records[0]["t"]
        t0 = self.clock()
        for rec in self.records:
            due = t0 + (rec["t"] - t0_log) / self.speed
            while not self._stop.is_set() and self.clock() < due:
                self._stop.wait(min(POLL, max(0.0, due - self.clock())))
            if self._stop.is_set():
                return
            now = self.clock()
            self._store(
                [
                    BodyPose(
                        b["name"],
                        b["x"],
                        b["y"],
                        0.0,
                        b["yaw"],
                        b["valid"],
                        b["capture_t"] / self.speed,  # the capture clock played at `speed`
                        now,
                    )
                    for b in rec["bodies"]
                ]
            )


OPTION_RANGES = {"timeout": (0.0, 600.0), "speed": (0.01, 100.0)}  # (exclusive lo, hi)


def _float_option(options: dict[str, str], key: str, default: float, scheme: str) -> float:
    raw = options.get(key)
    if raw is None:
        return default
    try:
        value = float(raw)
    except ValueError:
        value = float("nan")
    lo, hi = OPTION_RANGES.get(key, (0.0, math.inf))
    if not (math.isfinite(value) and lo < value <= hi):
        raise PoseSourceError(f"{scheme}: bad {key} {raw!r} (a number in ({lo:g}, {hi:g}])")
    return value


def _known(u: RobotURL, known: tuple[str, ...]) -> None:
    urls.unknown_options(u, known, PoseSourceError)


def _check_udp(u: RobotURL) -> None:
    _known(u, ())
    if u.port is None:
        raise PoseSourceError(f"udp: bad port in {u.url} (expected udp://host:port, port 0-65535)")


def _open_udp(u: RobotURL) -> PoseSource:
    assert u.port is not None
    return UdpPoseSource(u.host or "0.0.0.0", u.port, u.url)


def _check_natnet(u: RobotURL) -> None:
    _known(u, ("local", "multicast", "timeout"))
    if not u.host:
        raise PoseSourceError(f"natnet: missing host in {u.url} (expected natnet://HOST)")
    multicast = u.options.get("multicast", "1")
    if multicast not in ("0", "1"):
        raise PoseSourceError(f"natnet: bad multicast {multicast!r} (0 or 1)")
    _float_option(u.options, "timeout", CONNECT_TIMEOUT, "natnet")


def _open_natnet(u: RobotURL) -> PoseSource:
    timeout = _float_option(u.options, "timeout", CONNECT_TIMEOUT, "natnet")
    local = u.options.get("local", "0.0.0.0")
    multicast = u.options.get("multicast", "1") == "1"
    return NatNetPoseSource(u.host, local, multicast, timeout, u.url)


def _check_motioncapture(u: RobotURL) -> None:
    _known(u, ("timeout",))
    if u.scheme != "mock" and not u.host:
        raise PoseSourceError(f"{u.scheme}: missing host in {u.url} (expected {u.scheme}://HOST)")
    _float_option(u.options, "timeout", CONNECT_TIMEOUT, u.scheme)


def _open_motioncapture(u: RobotURL) -> PoseSource:
    timeout = _float_option(u.options, "timeout", CONNECT_TIMEOUT, u.scheme)
    host = u.netloc if u.scheme != "mock" else ""
    return MotionCapturePoseSource(u.scheme, host, timeout, u.url)


def _check_replay(u: RobotURL) -> None:
    _known(u, ("speed",))
    if not u.path or u.path == "/":
        raise PoseSourceError(f"replay: missing path in {u.url} (expected replay:///path/log.mcap)")
    _float_option(u.options, "speed", 1.0, "replay")


def _open_replay(u: RobotURL) -> PoseSource:
    return ReplayPoseSource(u.path, _float_option(u.options, "speed", 1.0, "replay"), u.url)


urls.set_error("pose", PoseSourceError)
urls.register_scheme(
    "pose",
    "udp",
    _open_udp,
    check=_check_udp,
    example="udp://127.0.0.1:PORT",
    help="the LSMC datagram stream, listening on PORT (host: the address to bind)",
)
urls.register_scheme(
    "pose",
    "natnet",
    _open_natnet,
    check=_check_natnet,
    example="natnet://HOST?local=IP&multicast=1&timeout=5",
    help="OptiTrack Motive through the pure-Python natnet client",
)
for _kind in MOTIONCAPTURE_KINDS:
    urls.register_scheme(
        "pose",
        _kind,
        _open_motioncapture,
        check=_check_motioncapture,
        example=f"{_kind}://HOST?timeout=5" if _kind != "mock" else "mock://",
        help="the motioncapture package (libmotioncapture); connect fails after timeout s"
        if _kind != "mock"
        else "motioncapture's mock system: moving test bodies, no hardware",
    )
urls.register_scheme(
    "pose",
    "replay",
    _open_replay,
    check=_check_replay,
    example="replay:///path/log.mcap?speed=1",
    help="the poses of a recorded runtime log, replayed on the clock",
)


def open_pose_source(url: str) -> PoseSource:
    """Open the pose source a URL names (module text); PoseSourceError if it cannot."""
    return urls.open_url("pose", url)
