"""The virtual robot: the real firmware core on the host HAL, a pseudo-terminal and motion capture.

It runs ``losavoid_fw.core`` (the same file a board runs) on a pseudo-terminal link, drives two
simulated DC-motor wheels through the simulated Sabertooth, integrates the unicycle motion the
wheels produce and publishes its own pose and the obstacles' as LSMC datagrams
(``losavoid.robot.mocap_udp``) on UDP, like a motion-capture system.

Conventions: metres, seconds, radians, CCW positive; the pose is that of the wheel-axle
centre. Scenario time (the obstacles' clock) starts when the firmware is first ARMED; until
then obstacles hold their start positions, as the thesis's controller started at t = 5 s.

Obstacles follow the simulator's models (``losavoid.sim.models``): constant velocity,
waypoints, schedule, pursuit and intercept of the robot. ``wiggle`` (m) adds a smooth seeded
lateral offset to every obstacle, like an obstacle pushed by hand (the thesis's case 3).

If the PC side dies the virtual robot keeps running: the firmware's watchdog stops the wheels.
"""

from __future__ import annotations

import math
import select
import socket
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from losavoid.robot import mocap_udp
from losavoid.scenario import Scenario
from losavoid_fw import core, hal_host, sabertooth

ROBOT_BODY = "robot"


@dataclass(frozen=True)
class PlantParams:
    """The simulated robot. Wheel geometry comes from the firmware's ROBOT settings.

    ``v_free`` (m/s): wheel rim speed at full duty, no load; ``tau`` (s): the motors'
    mechanical time constant; ``substep`` (s): integration step of the motion.
    """

    v_free: float = 1.0
    tau: float = 0.08
    substep: float = 0.001
    driver_mode: str = "simplified"
    # the robot as built, where it differs from its config (bring-up finds these): wheel
    # radius and base (m; None: as configured) and the wiring (hal_host.HostHal's ``wiring``)
    wheel_radius: float | None = None
    wheel_base: float | None = None
    wiring: tuple[tuple[str, int], ...] | None = None


@dataclass(frozen=True)
class Wiggle:
    """Smooth lateral noise: sum of ``terms`` sines, periods 3 .. 12 s, RMS ``amplitude`` (m)."""

    amplitude: float = 0.0
    seed: int = 0
    terms: int = 4

    def offsets(self, n: int) -> list[list[tuple[float, float, float]]]:
        """Per obstacle, (amplitude m, angular frequency rad/s, phase rad) of each sine."""
        import random

        r = random.Random(self.seed)
        out = []
        a = self.amplitude * math.sqrt(2.0 / self.terms)
        for _ in range(n):
            out.append(
                [
                    (a, 2 * math.pi / r.uniform(3.0, 12.0), r.uniform(0, 2 * math.pi))
                    for _ in range(self.terms)
                ]
            )
        return out


class Obstacles:
    """The scenario's obstacles moved by the simulator's world step (``sim.world``)."""

    def __init__(self, scenario: Scenario, wiggle: Wiggle = Wiggle()):
        from losavoid.sim.engine import Batch  # the obstacles packed as the engine packs them

        b = Batch.from_scenarios([scenario])
        n = int(b.n_obs[0])
        self.bundle = b.subset(np.array([0])).obstacles()
        self._world = np.ascontiguousarray(b.obs0[:1, :, :], float).copy()  # (1, M, 2)
        self._vel = np.zeros_like(self._world)
        self._n = n
        self.wiggle = wiggle.offsets(n) if wiggle.amplitude > 0 else None
        self.t = 0.0
        self.step(0.0, (0.0, 0.0, 0.0, 0.0))  # compiled (or loaded) now, not in the live loop
        self._vel[:] = 0.0

    @property
    def pos(self) -> list[list[float]]:
        """Every obstacle's position ``[x, y]`` (m)."""
        return self._world[0, : self._n].tolist()

    @property
    def vel(self) -> list[list[float]]:
        """Every obstacle's velocity ``[vx, vy]`` (m/s) over the last step."""
        return self._vel[0, : self._n].tolist()

    def step(self, dt: float, robot: tuple[float, float, float, float]) -> None:
        """Advance scenario time by ``dt`` (s); ``robot`` = (x, y, vx, vy) for pursuit."""
        from losavoid.sim.world import step_obstacles

        r = np.array([robot], float)
        step_obstacles(self.t, dt, self._world, self._vel, self.bundle, r)
        self.t += dt

    def published(self) -> list[tuple[float, float, float]]:
        """Positions (x, y) and yaw (direction of motion) as the capture system sees them."""
        out = []
        for i, (x, y) in enumerate(self.pos):
            vx, vy = self.vel[i]
            speed = math.hypot(vx, vy)
            yaw = math.atan2(vy, vx) if speed > 0 else 0.0
            if self.wiggle is not None:
                off = sum(a * math.sin(w * self.t + p) for a, w, p in self.wiggle[i])
                if speed > 0:
                    x, y = x - off * vy / speed, y + off * vx / speed
                else:
                    off2 = sum(a * math.cos(w * self.t + p) for a, w, p in self.wiggle[i])
                    x, y = x + off, y + off2
            out.append((x, y, yaw))
        return out


@dataclass
class RobotState:
    """Pose (m, m, rad) and forward speed / turn rate (m/s, rad/s) of the axle centre."""

    x: float
    y: float
    heading: float
    v: float = 0.0
    omega: float = 0.0


@dataclass
class VirtualRobot:
    """Firmware + plant + motion-capture publisher. ``step_to(t)`` advances to time t (s).

    Time is the caller's (``time.monotonic()`` in :func:`serve`, a fake clock in tests).
    """

    scenario: Scenario
    link: object
    key: bytes | None = None
    plant: PlantParams = PlantParams()
    wiggle: Wiggle = Wiggle()
    t0: float = 0.0
    robot_id: int = 0  # u8, the robot byte of its frames
    fw_config: dict = field(default_factory=dict)  # the robot config file (robot_config.load)
    lifted: bool = False  # wheels off the ground: they turn, the robot stays put
    fw: core.Firmware = field(init=False)
    hal: hal_host.HostHal = field(init=False)
    loop: core.Loop = field(init=False)
    state: RobotState = field(init=False)
    obstacles: Obstacles = field(init=False)

    def __post_init__(self) -> None:
        self.now = self.t0
        self.fw = core.Firmware.from_config(self.fw_config, key=self.key, robot_id=self.robot_id)
        self._clock_ms = lambda: int(round((self.now - self.t0) * 1000.0))
        built = dict(self.fw.robot)
        if self.plant.wheel_radius is not None:
            built["wheel_radius"] = self.plant.wheel_radius
        self.wheel_base = self.plant.wheel_base or built["wheel_base"]
        self.hal = hal_host.HostHal(
            self.link,
            built,
            mode=self.plant.driver_mode,
            clock=self._clock_ms,
            v_free=self.plant.v_free,
            tau=self.plant.tau,
            wiring=dict(self.plant.wiring) if self.plant.wiring is not None else None,
        )
        driver = sabertooth.make(
            {"mode": self.plant.driver_mode, "address": 128},
            self.fw.watchdog["driver_timeout_ms"],
        )
        self.loop = core.Loop(self.fw, self.hal, driver)
        s = self.scenario.robot.start
        self.state = RobotState(s.x, s.y, s.heading)
        self.obstacles = Obstacles(self.scenario, self.wiggle)
        self.t_arm: float | None = None

    def step_to(self, t: float) -> None:
        """Run firmware and plant from the last time to ``t`` (s) in substeps."""
        h = self.plant.substep
        while self.now + 1e-12 < t:
            dt = min(h, t - self.now)
            self.now += dt
            armed = self.t_arm is not None  # scenario time runs from the first ARM on
            self.loop.poll(self._clock_ms())
            if not armed and self.fw.state == core.ARMED:
                self.t_arm = self.now
            vl, vr = self.hal.step_plant(dt)
            if not self.lifted:
                self._integrate(vl, vr, dt)
            if armed:
                st = self.state
                robot = (st.x, st.y, st.v * math.cos(st.heading), st.v * math.sin(st.heading))
                self.obstacles.step(dt, robot)

    def _integrate(self, vl: float, vr: float, dt: float) -> None:
        st = self.state
        b = self.wheel_base
        st.v = 0.5 * (vl + vr)
        st.omega = (vr - vl) / b
        mid = st.heading + 0.5 * st.omega * dt
        st.x += st.v * math.cos(mid) * dt
        st.y += st.v * math.sin(mid) * dt
        st.heading = math.atan2(
            math.sin(st.heading + st.omega * dt), math.cos(st.heading + st.omega * dt)
        )

    def mocap_frame(self, frame_no: int, capture_time: float) -> mocap_udp.MocapFrame:
        """The capture frame of now: ``robot`` then ``obstacle_0``, ``obstacle_1``, ..."""
        st = self.state
        bodies = [mocap_udp.Body(ROBOT_BODY, True, st.x, st.y, 0.0, st.heading)]
        for i, (x, y, yaw) in enumerate(self.obstacles.published()):
            bodies.append(mocap_udp.Body(f"obstacle_{i}", True, x, y, 0.0, yaw))
        return mocap_udp.MocapFrame(frame_no % 65536, capture_time, tuple(bodies))


class InProcessLink:
    """The PC's end of a VirtualRobot on a ``hal_host.MemoryLink`` (a ``links.Link``).

    For the bring-up steps in simulated time: their clock is ``robot.now`` and their sleep
    ``robot.step_to(robot.now + dt)`` (:func:`simulated_time`).
    """

    state = "connected"

    def __init__(self, robot: VirtualRobot):
        self.robot = robot

    def send(self, data: bytes) -> bool:
        self.robot.link.inbox += data
        return True

    def receive(self, timeout: float) -> bytes | None:
        out = self.robot.link.outbox
        data = bytes(out)
        out.clear()
        return data or None

    def close(self) -> None:
        pass


def simulated_time(robot: VirtualRobot):
    """(clock, sleep) that run ``robot`` in simulated time, for a bring-up Session."""

    def sleep(dt: float) -> None:
        robot.step_to(robot.now + dt)

    return (lambda: robot.now), sleep


def turn_wheel_by_hand(robot: VirtualRobot, side: str, turns: float = 0.25) -> None:
    """Roll one wheel of a (lifted) virtual robot forward by ``turns`` of a wheel turn."""
    wheel = robot.hal.left if side == "left" else robot.hal.right
    rim = 2.0 * math.pi * (robot.plant.wheel_radius or robot.fw.robot["wheel_radius"])
    wheel.position += robot.hal.wiring[f"{side}_motor"] * turns * rim


def parse_mocap_target(url: str) -> tuple[str, int]:
    """``udp://HOST:PORT`` -> (host, port). Raises ValueError naming the URL."""
    from urllib.parse import urlparse

    u = urlparse(url)
    if u.scheme != "udp":
        raise ValueError(f"--mocap: {url!r}: scheme must be udp (udp://HOST:PORT)")
    try:
        port = u.port
    except ValueError:
        port = None
    if not u.hostname or port is None or port == 0:
        raise ValueError(f"--mocap: {url!r}: needs a host and a port 1 .. 65535")
    from losavoid.io.hostnames import host_problem

    if why := host_problem(u.hostname):
        raise ValueError(f"--mocap: {why}")
    return u.hostname, port


def serve(
    robot: VirtualRobot,
    link: hal_host.PtyLink,
    target: tuple[str, int],
    rate: float = 100.0,
    stop: threading.Event | None = None,
    duration: float | None = None,
) -> dict:
    """Run in real time until ``stop`` is set (or ``duration`` s): wake on link input, on the
    firmware's next control/telemetry time and on the next capture frame. Returns counters.
    """
    stop = stop or threading.Event()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    period = 1.0 / rate
    start = time.monotonic()
    next_pub = start
    frame_no = 0
    sent = send_errors = 0
    fw_period = robot.fw.loop["control_period_ms"] / 1000.0 / 2
    try:
        while not stop.is_set():
            now = time.monotonic()
            if duration is not None and now - start >= duration:
                break
            robot.step_to(now)
            if now >= next_pub:
                data = mocap_udp.encode(robot.mocap_frame(frame_no, now))
                try:
                    sock.sendto(data, target)
                    sent += 1
                except OSError:
                    send_errors += 1  # nobody listening yet, or the PC side is gone
                frame_no += 1
                next_pub += period
                if next_pub <= now:
                    next_pub = now + period
            wait = max(0.0, min(next_pub, now + fw_period) - time.monotonic())
            select.select([link.master], [], [], wait)
    finally:
        sock.close()
    return {"mocap_frames": sent, "mocap_send_errors": send_errors}
