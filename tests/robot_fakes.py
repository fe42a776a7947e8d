"""A small fake robot for runtime tests: frames on a pty, a unicycle, LSMC poses on UDP.

Not the virtual robot (that runs the firmware core): just enough firmware
behaviour (ARM, ESTOP, ttl) to test the PC side on its own.
"""

from __future__ import annotations

import contextlib
import math
import os
import socket
import threading
import time
import tty

from losavoid.robot import mocap_udp, protocol


class FakeRobot:
    """Reads frames from a pty master, obeys CMD_VEL for its ttl, publishes poses."""

    def __init__(
        self,
        mocap_port: int,
        start=(0.0, 0.0, 0.0),
        obstacle=(5.0, 5.0),
        obstacle_velocity=(0.0, 0.0),
        key: bytes | None = None,
        rate: float = 100.0,
        telem: bool = True,
        mocap: bool = True,
    ):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.device = os.ttyname(self.slave)
        self.session = int.from_bytes(os.urandom(4), "little") | 1  # this "boot"
        self.receiver = protocol.Receiver(key, 0, protocol.Direction.TO_ROBOT, self.session)
        self.sender = protocol.Sender(key, 0, protocol.Direction.TO_HOST, self.session)
        self.armed_by = 0
        self.x, self.y, self.yaw = start
        self.ox, self.oy = obstacle
        self.ovx, self.ovy = obstacle_velocity
        self.state = protocol.State.DISARMED
        self.v = self.w = 0.0
        self.cmd_until = 0.0
        self.t_arm: float | None = None
        self.dt = 1.0 / rate
        self.telem, self.mocap = telem, mocap
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.dest = ("127.0.0.1", mocap_port)
        self.frames: list[protocol.Frame] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        import select

        frame_no = 0
        next_t = time.monotonic()
        while not self.stop.is_set():
            now = time.monotonic()
            r, _, _ = select.select([self.master], [], [], 0)
            if r:
                try:
                    data = os.read(self.master, 4096)
                except OSError:
                    data = b""
                for f in self.receiver.feed(data):
                    self._handle(f, now)
            if now > self.cmd_until or self.state != protocol.State.ARMED:
                self.v = self.w = 0.0
            self.x += self.v * math.cos(self.yaw) * self.dt
            self.y += self.v * math.sin(self.yaw) * self.dt
            self.yaw += self.w * self.dt
            ox, oy = self.ox, self.oy
            if self.t_arm is not None:
                ox += self.ovx * (now - self.t_arm)
                oy += self.ovy * (now - self.t_arm)
            if self.mocap:
                bodies = (
                    mocap_udp.Body("robot", True, self.x, self.y, 0.0, self.yaw),
                    mocap_udp.Body("obstacle_0", True, ox, oy, 0.0, 0.0),
                )
                frame = mocap_udp.MocapFrame(frame_no % 65536, now, bodies)
                self.sock.sendto(mocap_udp.encode(frame), self.dest)
                frame_no += 1
            if self.telem:
                msg = protocol.Telem(
                    0,
                    0,
                    round(self.v * 1000),
                    round(self.v * 1000),
                    round(self.v * 1000),
                    round(self.w * 1000),
                    int(self.state),
                    0,
                    self.receiver.last_seq or 0,
                    self.armed_by,
                    tuple(min(65535, self.receiver.counts[r]) for r in protocol.REASONS),
                )
                with contextlib.suppress(OSError):
                    os.write(self.master, self.sender.encode(msg, int(now * 1000)))
            next_t += self.dt
            self.stop.wait(max(0.0, next_t - time.monotonic()))

    def _handle(self, f: protocol.Frame, now: float) -> None:
        self.frames.append(f)
        m = f.message
        if isinstance(m, protocol.Arm):
            self.state = protocol.State.ARMED
            self.armed_by = m.nonce
            if self.t_arm is None:
                self.t_arm = now
        elif isinstance(m, protocol.Estop):
            self.state = protocol.State.ESTOP
        elif isinstance(m, protocol.CmdVel) and self.state == protocol.State.ARMED:
            self.v, self.w = m.v, m.omega
            self.cmd_until = now + (m.ttl_ms or 250) / 1000.0

    def close(self) -> None:
        self.stop.set()
        self.thread.join(1.0)
        self.sock.close()
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)
