"""The robot runtime: a fixed-rate loop from motion capture to velocity commands.

Each tick (period ``1 / rate`` s on ``time.monotonic()``, ``deadline +=
period``; ticks missed by more than a period are skipped and counted as
overruns) the loop

1. reads the firmware's frames (TELEM) from the link without waiting;
2. reads the robot's and the obstacles' latest poses; a pose older than
   ``max_pose_age`` s (by receive time) or marked invalid is a fault; the sources keep
   only poses whose capture stamp advances in step with their arrival
   (``losavoid.robot.freshness``), so a frozen, repeated, late or reordered stream ages
   out, and the fault names the cause;
3. turns them into the ``Measurement`` the law may see (body-frame bearing,
   range to the surface for the trigger) and calls the same ``Supervisor``
   the simulator calls;
4. sends ``CMD_VEL`` with a time-to-live ``ttl`` s (the firmware stops the
   wheels when it lapses), or a ``HEARTBEAT`` before the controller starts.

Phases: ``wait`` for the first poses and telemetry, hold still with
heartbeats for ``start_delay`` s, send ``ARM`` and wait for the firmware to
report ARMED (motion commands before that are refused, never sent), then
``control`` until the scenario's duration has passed (scenario time ``ts`` is
0 at ARM). It ends with a zero command and ``ESTOP``. Any fault - a stale
or invalid pose, no telemetry for ``telem_timeout`` s, the firmware leaving
ARMED, the link lost, Ctrl-C, SIGTERM, or any exception in the loop - sends
``ESTOP`` (three times: frames can be lost) and ends the run: nothing in the
loop raises past the e-stop. Every pose, measurement, command, telemetry
frame, tick and event is logged (``losavoid.robot.log``).

Units: m, s, rad (CCW positive); the wire carries mm/s and mrad/s.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from losavoid.geometry import bearing_from_los
from losavoid.laws.supervisor import Measurement, Pose, Supervisor, SupervisorState
from losavoid.robot import preflight, protocol
from losavoid.robot.camera_size import apparent_size_from_poses
from losavoid.robot.mocap import BodyPose, PoseSource
from losavoid.scenario import Scenario
from losavoid.scenario_records import supervisor_for

ROBOT_BODY = "robot"
ARM_RETRY = 0.1  # s between ARM frames until the firmware reports ARMED
POLL_BUDGET = 16384  # bytes read from the link per tick: ~150 TELEM frames, 3 s at 50 Hz
OBSTACLE_PREFIX = "obstacle_"


def make_supervisor(scenario: Scenario) -> Supervisor:
    """The scenario's supervisor, built the way the simulator builds it (the one place)."""
    return supervisor_for(scenario)


@dataclass(frozen=True)
class RuntimeConfig:
    """Loop settings: rate (Hz), times (s), body names."""

    rate: float = 50.0
    start_delay: float = 5.0
    ttl: float = 0.2  # CMD_VEL time-to-live: the firmware stops the wheels after it
    max_pose_age: float = 0.2
    telem_timeout: float = 0.5
    arm_timeout: float = 1.0
    wait_timeout: float = 10.0  # for the first poses and telemetry
    duration: float | None = None  # scenario time to run (default: the scenario's)
    robot_body: str = ROBOT_BODY
    # before ARM the robot must stand at the scenario's start within these (m, rad); None: off
    start_tolerance: tuple[float, float] | None = (0.3, math.radians(20.0))
    arena: preflight.Geofence | None = None  # leaving it ends the run with an e-stop


class RefusedError(RuntimeError):
    """A motion command before ARM (never sent)."""


class CommandLink:
    """The firmware's side of the link: numbered (and signed) frames out, TELEM in.

    Motion before ``arm()`` is refused (``RefusedError``), as an environment refuses
    ``step`` before ``reset``; ``estop()`` disarms again. Frames go to robot ``robot`` (u8) in
    the firmware's session, learnt from its first accepted TELEM; until then nothing is sent
    (the firmware would refuse it; counted as ``no session``). ``nonce`` (random u32) is this
    run's: ARM carries it, and only a TELEM whose ``armed_by`` is it counts as armed by this
    run (:meth:`armed_here`; not a recording of an earlier run's, nor another PC's).
    """

    def __init__(
        self,
        link,
        key: bytes | None,
        clock: Callable[[], float] = time.monotonic,
        robot: int = 0,
        nonce: int | None = None,
    ):
        self.link = link
        self.sender = protocol.Sender(key, robot=robot)
        self.receiver = protocol.Receiver(key, robot=robot)
        self.nonce = nonce if nonce else int.from_bytes(os.urandom(4), "little") or 1
        self.clock = clock
        self.t0 = clock()
        self.armed = False
        self.sent: Counter[str] = Counter()
        self.flooded = 0  # polls that stopped at their byte budget

    def _send(self, message) -> int:
        seq = self.sender.seq
        if self.receiver.session is None:
            self.sent["no session"] += 1
            return seq
        self.sender.session = self.receiver.session
        t_ms = int((self.clock() - self.t0) * 1000.0)
        self.link.send(self.sender.encode(message, t_ms))
        self.sent[type(message).__name__] += 1
        return seq

    def arm(self) -> int:
        """Send ARM; motion commands are allowed from now on."""
        self.armed = True
        return self._send(protocol.Arm(self.nonce))

    def armed_here(self, telem: protocol.Telem) -> bool:
        """True if ``telem`` reports ARMED by this run's ARM (its nonce)."""
        return telem.state == protocol.State.ARMED and telem.armed_by == self.nonce

    def cmd_vel(self, v: float, omega: float, ttl: float) -> int:
        """Send CMD_VEL (m/s, rad/s, ttl s); its seq. Raises RefusedError before ``arm()``."""
        if not self.armed:
            self.sent["refused"] += 1
            raise RefusedError("CMD_VEL before ARM")
        return self._send(protocol.CmdVel.from_si(v, omega, ttl))

    def heartbeat(self) -> int:
        return self._send(protocol.Heartbeat())

    def estop(self, repeat: int = 3) -> None:
        """Send ESTOP ``repeat`` times (frames can be lost) and disarm."""
        self.armed = False
        for _ in range(repeat):
            self._send(protocol.Estop())

    def poll(self, budget: int = POLL_BUDGET) -> list[protocol.Frame]:
        """Frames received since the last call (never waits), from at most about ``budget``
        bytes: a link flooded with bytes (a stuck radio, a hostile sender) cannot hold the
        loop inside this call; what is left waits for the next tick, and if genuine
        telemetry drowns in it, the telemetry timeout e-stops the run."""
        frames = []
        taken = 0
        while taken < budget and (chunk := self.link.receive(0.0)) is not None:
            taken += len(chunk)
            frames += self.receiver.feed(chunk)
        if taken >= budget:
            self.flooded += 1
        return frames


@dataclass
class RunStats:
    """What a run measured: tick periods and pose-to-command latencies (s), counters."""

    periods: list[float] = field(default_factory=list)
    latencies: list[float] = field(default_factory=list)
    ticks: int = 0
    overruns: int = 0
    status: str = "running"
    reason: str = ""
    t_arm: float | None = None  # s (runtime clock): the firmware first reported ARMED
    t_end: float | None = None
    min_range: float = math.inf

    def figures(self, rate: float) -> dict:
        """Jitter |period - 1/rate| and latency, p50/p99/max in s; counts."""
        out = {"ticks": self.ticks, "overruns": self.overruns, "rate": rate}
        if self.periods:
            jitter = np.abs(np.asarray(self.periods) - 1.0 / rate)
            out |= {
                f"jitter_{k}": float(v)
                for k, v in zip(("p50", "p99", "max"), _pcts(jitter), strict=True)
            }
        if self.latencies:
            out |= {
                f"latency_{k}": float(v)
                for k, v in zip(
                    ("p50", "p99", "max"), _pcts(np.asarray(self.latencies)), strict=True
                )
            }
        return out


def _pcts(x: np.ndarray) -> tuple[float, float, float]:
    return float(np.percentile(x, 50)), float(np.percentile(x, 99)), float(x.max())


def measure(robot: BodyPose, obstacles: list[tuple[BodyPose, float]]) -> dict:
    """The nearest obstacle's geometry seen from the robot: what the law and the log get.

    ``obstacles`` pairs each pose with the obstacle's radius (m). Returns d
    (m, centre to centre), range (m, to the surface), lambda (rad, LOS angle),
    bearing (rad, body frame), the obstacle's position and its apparent size
    (rad, ``robot.camera_size``); range is inf (size nan) when no obstacle is seen.
    """
    best = None
    for pose, radius in obstacles:
        dx, dy = pose.x - robot.x, pose.y - robot.y
        rng = math.sqrt(dx * dx + dy * dy) - radius
        if best is None or rng < best[0]:
            best = (rng, dx, dy, pose, radius)
    out = {"x": robot.x, "y": robot.y, "heading": robot.yaw}
    if best is None:
        nothing = {"range": math.inf, "d": math.inf, "lambda": 0.0, "bearing": 0.0}
        return out | nothing | {"size": math.nan}
    rng, dx, dy, pose, radius = best
    lam = math.atan2(dy, dx)
    bearing = float(bearing_from_los(robot.yaw, lam))
    return out | {
        "range": rng,
        "d": math.hypot(dx, dy),
        "lambda": lam,
        "bearing": bearing,
        "ox": pose.x,
        "oy": pose.y,
        "size": apparent_size_from_poses(rng, radius),
    }


class Runtime:
    """One run of the loop (module docstring). ``run()`` returns the ``RunStats``."""

    def __init__(
        self,
        scenario: Scenario,
        poses: PoseSource,
        link: CommandLink,
        config: RuntimeConfig = RuntimeConfig(),
        log=None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        progress: Callable[[str, float], None] | None = None,
        perception=None,
    ):
        self.scenario = scenario
        # camera mode (losavoid.robot.camera_runtime): the obstacle from images, no obstacle poses
        self.perception = perception
        self.supervisor = make_supervisor(scenario)
        self.poses = poses
        self.link = link
        self.config = config
        self.log = log
        self.clock, self.sleep = clock, sleep
        self.progress = progress
        self.stats = RunStats()
        self.state = SupervisorState()
        self.duration = config.duration if config.duration is not None else scenario.duration
        self.radii = {f"{OBSTACLE_PREFIX}{j}": o.radius for j, o in enumerate(scenario.obstacles)}
        if perception is not None:
            self.radii = {}
        self.telem: protocol.Telem | None = None
        self.t_telem = -math.inf
        self._last_pose_rx: dict[str, float] = {}
        self.t0 = clock()

    # -- helpers ------------------------------------------------------------
    def _t(self) -> float:
        return self.clock() - self.t0

    def _event(self, kind: str, detail: str = "") -> None:
        if self.log is not None:
            self.log.event(self._t(), kind, detail)

    def _read_telem(self, t: float) -> None:
        for frame in self.link.poll():
            msg = frame.message
            if self.perception is not None:
                self.perception.on_message(msg, t + self.t0)
            if isinstance(msg, protocol.Telem):
                if self.telem is None:  # continue after what the firmware accepted last
                    self.link.sender.resume_after(msg.last_seq)  # (a restarted runtime)
                self.telem, self.t_telem = msg, t
                if self.log is not None:
                    self.log.write("/losavoid/telem", t, telem_record(msg))

    def _fresh_poses(self, now: float) -> tuple[BodyPose | None, list, str]:
        """Robot pose, obstacle (pose, radius) pairs, and why they are unusable ('' if fine)."""
        cfg = self.config
        robot = self.poses.latest(cfg.robot_body)
        obstacles = [(self.poses.latest(n), r) for n, r in self.radii.items()]
        seen = [p for p in [robot] + [o for o, _ in obstacles] if p is not None]
        new = [p for p in seen if self._last_pose_rx.get(p.name) != p.receive_time]
        if new and self.log is not None:
            self.log.pose(now - self.t0, new)
        for p in new:
            self._last_pose_rx[p.name] = p.receive_time
        for name, p in [(cfg.robot_body, robot)] + [
            (n, o) for n, (o, _) in zip(self.radii, obstacles, strict=True)
        ]:
            if p is None:
                return None, [], f"no pose of {name}"
            if not p.valid:
                return None, [], f"{name} pose invalid"
            age = now - p.receive_time
            if age > cfg.max_pose_age:
                cause = getattr(self.poses, "stale_cause", lambda _n: "")(name)
                cause = f": {cause}" if cause else ""
                return None, [], f"{name} pose {age:.3f} s old (max {cfg.max_pose_age:g}){cause}"
        if self.perception is not None:
            return robot, obstacles, self.perception.fault(now)
        return robot, obstacles, ""

    # -- the loop -----------------------------------------------------------
    def run(self) -> RunStats:
        """Run to the end or to an e-stop; never raises (the reason is in ``stats``)."""
        previous = _sigterm_as_interrupt()
        try:
            self._loop()
            self._finish("completed", "")
        except KeyboardInterrupt:
            self._estop("interrupted")
        except _FaultError as err:
            self._estop(str(err))
        except BaseException as err:  # nothing gets past the e-stop
            self._estop(f"error: {type(err).__name__}: {err}")
        finally:
            with contextlib.suppress(Exception):
                signal.signal(signal.SIGTERM, previous)
        return self.stats

    def _loop(self) -> None:
        cfg = self.config
        period = 1.0 / cfg.rate
        phase = "wait"
        t_phase = 0.0
        deadline = self.clock()
        last_tick = None
        self._event("start", f"rate {cfg.rate:g} Hz, start delay {cfg.start_delay:g} s")
        while True:
            now = self.clock()
            t = now - self.t0
            if last_tick is not None:
                self.stats.periods.append(now - last_tick)
            last_tick = now
            self.stats.ticks += 1
            self._read_telem(t)
            robot, obstacles, why = self._fresh_poses(now)

            if phase == "wait":
                if not why and self.telem is not None:
                    phase, t_phase = "hold", t
                    self._event("ready", "poses and telemetry")
                elif t > cfg.wait_timeout:
                    raise _FaultError(why or "no telemetry from the firmware")
                self.link.heartbeat()
            elif phase == "hold":
                if why:
                    raise _FaultError(why)
                self._check_telem(t, armed=False)
                if t - t_phase >= cfg.start_delay:
                    self._preflight(robot)
                    self.link.arm()
                    phase, t_phase, t_rearm = "arming", t, t
                    self._event("arm")
                else:
                    self.link.heartbeat()
            elif phase == "arming":
                if why:
                    raise _FaultError(why)
                if self.telem is not None and _armed_here(self.link, self.telem):
                    phase = "control"  # scenario time starts now (the obstacle's too)
                    self.stats.t_arm = self.t_telem
                    self._event("armed")
                elif t - t_phase > cfg.arm_timeout:
                    raise _FaultError(f"firmware not ARMED {cfg.arm_timeout:g} s after ARM")
                elif t - t_rearm >= ARM_RETRY:
                    t_rearm = t
                    self.link.arm()  # the ARM frame may have been lost
                else:
                    self.link.heartbeat()
            if phase == "control":
                if why:
                    raise _FaultError(why)
                self._check_telem(t, armed=True)
                ts = t - self.stats.t_arm
                if ts > self.duration:
                    return
                if cfg.arena is not None and (why := cfg.arena.problem(robot.x, robot.y)):
                    raise _FaultError(why)
                self._control(robot, obstacles, t, ts)
                if self.progress is not None:
                    self.progress("control", ts)

            deadline += period
            late = self.clock() - deadline
            if late > 0:
                skipped = int(late // period) + 1
                self.stats.overruns += skipped
                deadline += skipped * period
                if self.log is not None:
                    self.log.write("/losavoid/loop", t, {"period": period, "overrun": True})
            self.sleep(max(0.0, deadline - self.clock()))

    def _preflight(self, robot: BodyPose) -> None:
        """The checks before ARM (``losavoid.robot.preflight``); a problem ends the run."""
        cfg, s = self.config, self.scenario.robot.start
        why = ""
        if cfg.start_tolerance is not None:
            why = preflight.start_pose_problem(
                robot.x, robot.y, robot.yaw, (s.x, s.y, s.heading), *cfg.start_tolerance
            )
        if not why and cfg.arena is not None:
            why = cfg.arena.problem(robot.x, robot.y)
        if why:
            raise _FaultError(f"not armed: {why}")

    def _check_telem(self, t: float, armed: bool) -> None:
        if t - self.t_telem > self.config.telem_timeout:
            raise _FaultError(f"no telemetry for {t - self.t_telem:.3f} s")
        if self.link.link.state == "lost":
            raise _FaultError("link lost")
        state = self.telem.state
        if armed and state == protocol.State.ARMED and not _armed_here(self.link, self.telem):
            raise _FaultError("firmware ARMED by another run's ARM (armed_by does not match)")
        if armed and state != protocol.State.ARMED:
            name = protocol.State(state).name
            fault = protocol.Fault(self.telem.fault).name
            raise _FaultError(f"firmware reports {name} (fault {fault})")

    def _control(self, robot: BodyPose, obstacles: list, t: float, ts: float) -> None:
        m = measure(robot, obstacles)
        own = Pose(robot.x, robot.y, robot.yaw)
        meas = Measurement(m["bearing"], m["range"], m["size"])
        if self.perception is not None:  # bearing and size from the camera, no range
            meas = self.perception.measurement(t + self.t0)
            m |= {"bearing": meas.bearing, "size": meas.size}
        cmd, self.state = self.supervisor.step(own, meas, ts, self.state)
        seq = self.link.cmd_vel(cmd.speed, cmd.turn_rate, self.config.ttl)
        sent = self.clock()
        latency = sent - robot.receive_time
        self.stats.latencies.append(latency)
        self.stats.min_range = min(self.stats.min_range, m["range"])
        if self.log is not None:
            m |= {"ts": ts, "eta": self.state.eta, "active": self.state.active}
            self.log.measurement(t, m, cmd)
            self.log.write(
                "/losavoid/command",
                t,
                {
                    "ts": ts,
                    "speed": cmd.speed,
                    "turn_rate": cmd.turn_rate,
                    "ttl": self.config.ttl,
                    "seq": seq,
                    "latency": latency,
                },
            )

    def _finish(self, status: str, reason: str) -> None:
        with contextlib.suppress(Exception):
            if self.link.armed:
                self.link.cmd_vel(0.0, 0.0, self.config.ttl)
            self.link.estop()
        self.stats.status, self.stats.reason = status, reason
        self.stats.t_end = self._t()
        with contextlib.suppress(Exception):
            self._event("end", status)

    def _estop(self, reason: str) -> None:
        with contextlib.suppress(Exception):
            self.link.estop()
        self.stats.status, self.stats.reason = "estop", reason
        self.stats.t_end = self._t()
        with contextlib.suppress(Exception):
            self._event("estop", reason)


def _armed_here(link, telem: protocol.Telem) -> bool:
    """ARMED, by this run's ARM where the link can tell (a ROS 2 base has no firmware nonce)."""
    check = getattr(link, "armed_here", None)
    return check(telem) if check is not None else telem.state == protocol.State.ARMED


class _FaultError(RuntimeError):
    """A condition that ends the run with an e-stop."""


def _sigterm_as_interrupt():
    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        return signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        return signal.SIG_DFL


def telem_record(msg: protocol.Telem) -> dict:
    """A TELEM frame in SI units (m/s, rad/s) and names, for the log."""
    return {
        "speed_left": msg.speed_left_mm_s / 1000.0,
        "speed_right": msg.speed_right_mm_s / 1000.0,
        "v_set": msg.v_set_mm_s / 1000.0,
        "omega_set": msg.omega_set_mrad_s / 1000.0,
        "ticks_left": msg.ticks_left,
        "ticks_right": msg.ticks_right,
        "state": _name(protocol.State, msg.state),
        "fault": _name(protocol.Fault, msg.fault),
        "last_seq": msg.last_seq,
        "rejected": msg.rejected_by_reason,
    }


def _name(enum, value: int) -> str:
    try:
        return enum(value).name
    except ValueError:
        return str(value)
