"""The virtual robot: firmware core + simulated wheels + obstacles + LSMC publisher."""

import math
import signal
import socket
import subprocess
import sys
import time

import pytest
import serial
from typer.testing import CliRunner

from losavoid.cli.app import app
from losavoid.rig.virtual import (
    Obstacles,
    PlantParams,
    VirtualRobot,
    Wiggle,
    parse_mocap_target,
)
from losavoid.robot import mocap_udp
from losavoid.robot import protocol as proto
from losavoid.scenario import load_scenario, scenario_from_dict
from losavoid_fw import core, hal_host

KEY = bytes(range(32))


class Pc:
    """The PC's side over an in-memory link."""

    def __init__(self, robot, link, key=KEY):
        self.robot, self.link = robot, link
        self.tx, self.rx = proto.Sender(key, session=robot.fw.session), proto.Receiver(key)

    def send(self, msg):
        self.link.inbox += self.tx.encode(msg, 0)

    def drive(self, v, w, seconds, every=0.02):
        t = self.robot.now
        end = t + seconds
        while t < end - 1e-9:
            self.send(proto.CmdVel.from_si(v, w, 0.25))
            t += every
            self.robot.step_to(t)

    def telem(self):
        out = [f.message for f in self.rx.feed(bytes(self.link.outbox))]
        self.link.outbox.clear()
        return out


def _robot(scenario="thesis-1", **kw):
    link = hal_host.MemoryLink()
    robot = VirtualRobot(load_scenario(scenario), link, KEY, **kw)
    return robot, Pc(robot, link)


def test_starts_at_the_scenario_pose_and_holds_obstacles_until_armed():
    robot, pc = _robot("thesis-3")
    s = load_scenario("thesis-3")
    robot.step_to(2.0)
    st = robot.state
    assert (st.x, st.y, st.heading) == (s.robot.start.x, s.robot.start.y, s.robot.start.heading)
    o = s.obstacles[0]
    assert robot.obstacles.pos[0] == [o.start.x, o.start.y]
    pc.send(proto.Arm())
    robot.step_to(2.8)
    assert robot.t_arm == pytest.approx(2.001, abs=1e-6)
    moved = (2.8 - robot.t_arm) * math.hypot(o.velocity.x, o.velocity.y)
    ox, oy = robot.obstacles.pos[0]
    assert math.hypot(ox - o.start.x, oy - o.start.y) == pytest.approx(moved, rel=1e-6)
    assert pc.telem()[-1].state == proto.State.ARMED
    assert robot.state.x == s.robot.start.x  # armed, but no motion commanded


def test_drives_straight_and_on_a_circle_from_wheel_speeds():
    robot, pc = _robot()
    pc.send(proto.Arm())
    robot.step_to(0.1)
    h = robot.state.heading
    x0, y0 = robot.state.x, robot.state.y
    pc.drive(0.4, 0.0, 3.0)
    d = math.hypot(robot.state.x - x0, robot.state.y - y0)
    assert 0.4 * 3.0 * 0.85 < d < 0.4 * 3.0
    assert math.atan2(robot.state.y - y0, robot.state.x - x0) == pytest.approx(h, abs=0.02)
    pc.drive(0.4, 0.8, 4.0)
    assert robot.state.omega == pytest.approx(0.8, abs=0.05)
    assert robot.state.v == pytest.approx(0.4, abs=0.02)
    # the turn rate measured from the wheel speeds is the firmware's (same geometry)
    t = pc.telem()[-1]
    b = robot.fw.robot["wheel_base"]
    assert (t.speed_right_mm_s - t.speed_left_mm_s) / 1000 / b == pytest.approx(0.8, abs=0.08)


def test_pc_silence_stops_the_robot_and_it_keeps_publishing():
    robot, pc = _robot()
    pc.send(proto.Arm())
    pc.drive(0.5, 0.0, 1.5)
    assert robot.state.v > 0.45
    t_last = robot.now
    robot.step_to(t_last + 1.0)
    assert robot.state.v == pytest.approx(0.0, abs=0.01)
    assert robot.fw.state == core.FAULT
    f = robot.mocap_frame(1, robot.now)
    assert [b.name for b in f.bodies] == ["robot", "obstacle_0"]
    assert mocap_udp.decode(mocap_udp.encode(f)) == f


def test_pursuit_obstacle_closes_in():
    sc = scenario_from_dict(
        {
            "name": "p",
            "duration": 10.0,
            "dt": 0.01,
            "robot": {"start": {"x": 0.0, "y": 0.0, "heading": 0.0}, "speed": 0.5},
            "obstacles": [{"start": {"x": 3.0, "y": 4.0}, "kind": "pursuit", "speed": 0.5}],
        }
    )
    obs = Obstacles(sc)
    for _ in range(200):
        obs.step(0.01, (0.0, 0.0, 0.0, 0.0))
    x, y = obs.pos[0]
    assert math.hypot(x, y) == pytest.approx(5.0 - 1.0, abs=1e-6)


def test_wiggle_is_smooth_seeded_lateral_noise():
    sc = load_scenario("thesis-3")
    plain, wig = Obstacles(sc), Obstacles(sc, Wiggle(0.15, seed=3))
    again = Obstacles(sc, Wiggle(0.15, seed=3))
    lat, prev = [], None
    for _ in range(4000):
        for o in (plain, wig, again):
            o.step(0.01, (0.0, 0.0, 0.0, 0.0))
        (px, py, _), (wx, wy, _) = plain.published()[0], wig.published()[0]
        assert again.published()[0][:2] == (wx, wy)
        vx, vy = plain.vel[0]
        n = math.hypot(vx, vy)
        along = ((wx - px) * vx + (wy - py) * vy) / n
        assert abs(along) < 1e-9  # purely lateral
        off = (-(wx - px) * vy + (wy - py) * vx) / n
        if prev is not None:
            assert abs(off - prev) < 0.01  # smooth: < 1 m/s of lateral speed
        prev = off
        lat.append(off)
    rms = math.sqrt(sum(x * x for x in lat) / len(lat))
    assert 0.07 < rms < 0.3
    assert Obstacles(sc, Wiggle(0.15, seed=4)).wiggle != wig.wiggle


def test_packetized_driver_mode():
    robot, pc = _robot(plant=PlantParams(driver_mode="packetized"))
    pc.send(proto.Arm())
    pc.drive(0.3, 0.0, 1.0)
    assert robot.state.v == pytest.approx(0.3, abs=0.03)
    assert robot.hal.driver_port.timeout_ms == 300


def test_mocap_target_urls():
    assert parse_mocap_target("udp://127.0.0.1:9000") == ("127.0.0.1", 9000)
    for bad in ("tcp://x:1", "udp://host", "udp://:5", "udp://h:99999"):
        with pytest.raises(ValueError, match="--mocap"):
            parse_mocap_target(bad)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--mocap", "http://x"], "--mocap"),
        (["--mocap", "udp://127.0.0.1:9", "--key-file", "/nonexistent/k"], "key file"),
        (["--mocap", "udp://127.0.0.1:9", "--driver", "fast"], "--driver"),
    ],
)
def test_cli_bad_input_is_one_line_exit_2(args, match):
    res = CliRunner().invoke(app, ["virtual-robot", "--scenario", "thesis-1", *args])
    assert res.exit_code == 2
    assert match in res.output
    assert "Traceback" not in res.output


def _newest(sock) -> mocap_udp.MocapFrame:
    """The newest capture frame waiting on ``sock`` (waits for one if none is)."""
    sock.settimeout(5)
    frame = mocap_udp.decode(sock.recv(4096))
    sock.setblocking(False)
    try:
        while True:
            frame = mocap_udp.decode(sock.recv(4096))
    except BlockingIOError:
        pass
    return frame


def test_process_end_to_end_over_a_real_pty_and_udp(tmp_path):
    """The CLI process: link line, pty file, signed frames in, TELEM out, LSMC on UDP; it
    survives the PC side closing the port, and exits cleanly on SIGTERM."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(10)
    port = sock.getsockname()[1]
    key_file = tmp_path / "key"
    key_file.write_text(KEY.hex())
    pty_file = tmp_path / "pty"
    cmd = [sys.executable, "-c", "from losavoid.cli.app import app; app()", "virtual-robot"]
    proc = subprocess.Popen(
        [*cmd, "--scenario", "thesis-1", "--mocap", f"udp://127.0.0.1:{port}",
         "--key-file", str(key_file), "--pty-link", str(pty_file)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        line = proc.stdout.readline()
        assert line.startswith("link: /dev/pts/")
        device = line.split(":", 1)[1].strip()
        assert pty_file.read_text().strip() == device
        first = mocap_udp.decode(sock.recv(4096))
        start = first.body("robot")
        port_ = serial.Serial(device, 115200, timeout=0)
        tx, rx = proto.Sender(KEY), proto.Receiver(KEY)
        t_end = time.monotonic() + 2.0
        while rx.session is None and time.monotonic() < t_end:  # learn the firmware's session
            rx.feed(port_.read(4096))
            time.sleep(0.01)
        tx.session = rx.session
        port_.write(tx.encode(proto.Arm(), 0))
        t_end = time.monotonic() + 2.0
        telem = []
        while time.monotonic() < t_end:
            port_.write(tx.encode(proto.CmdVel.from_si(0.4, 0.0, 0.25), 0))
            time.sleep(0.02)
            telem += [f.message for f in rx.feed(port_.read(4096))]
        assert telem and telem[-1].state == proto.State.ARMED
        assert telem[-1].v_set_mm_s == 400
        latest = _newest(sock)
        moved = math.hypot(latest.body("robot").x - start.x, latest.body("robot").y - start.y)
        assert 0.4 < moved < 0.8  # ~2 s at up to 0.4 m/s
        port_.close()  # the PC side goes away
        time.sleep(1.5)
        a = _newest(sock).body("robot")
        time.sleep(0.3)
        b = _newest(sock).body("robot")
        assert proc.poll() is None  # still running, still publishing
        assert math.hypot(b.x - a.x, b.y - a.y) < 1e-3  # stopped by the firmware's watchdog
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
        assert proc.returncode == 0, err
        assert "stopped: FAULT" in out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        sock.close()
