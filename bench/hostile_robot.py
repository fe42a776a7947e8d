"""Hostile cases of the command link, the pose stream and the newer commands (classes 6-12
of bench/hostile.py). Each case passes when the tool fails safe; see bench/hostile.py.

Link cases run a short script against the tree under test (the firmware core and the PC's
receiver, the way a relay on the radio would feed them); they adapt to the wire format they
find, so the same case runs on an old tree (where it shows the hole) and a new one.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

# ----------------------------------------------------------------------------- helpers

PRELUDE = """
import sys
from pathlib import Path
import losavoid
sys.path.insert(0, str(Path(losavoid.__file__).parents[2] / "firmware"))  # the tree under test
from losavoid.robot import protocol as P
from losavoid_fw import core, codec
KEY = bytes(range(32))
V2 = hasattr(P, "Direction")

def firmware(**kw):
    fw = core.Firmware(key=KEY, **kw)
    tx = P.Sender(KEY)
    if V2:
        tx.session = fw.session
        tx.robot = fw.robot_id
    return fw, tx
"""


def py(code: str, timeout: float = 60.0) -> str | None:
    """Run ``code`` (after the prelude); None when its last output line is ``ok``."""
    try:
        p = subprocess.run(
            [sys.executable, "-c", PRELUDE + code],
            capture_output=True,
            text=True,
            timeout=timeout,
            errors="replace",
        )
    except subprocess.TimeoutExpired:
        return f"hung (> {timeout:.0f} s)"
    lines = (p.stdout or "").strip().splitlines()
    if p.returncode == 0 and lines and lines[-1] == "ok":
        return None
    err = (p.stderr or "").strip().splitlines()
    return (lines[-1] if lines else "") or (err[-1][:160] if err else f"exit {p.returncode}")


def register(case, run, clean_error, write, scenario_text: str, spec_text: str) -> None:
    """Add classes 6-12 to bench/hostile.py's table (its ``case``, ``run``, ...)."""

    # ------------------------------------------------------------------ 6: the command link

    @case(6, "firmware takes its own TELEM back (seq jumps, genuine ESTOP refused)")
    def _reflect_fw(d):
        return py("""
fw, tx = firmware()
fw.feed(tx.encode(P.Arm(), 0), 0)
for i in range(5):
    fw.feed(tx.encode(P.CmdVel(500, 0, 250), 0), 10 * i)
fw.tx_seq = 2000
fw.feed(fw.telem(60), 60)
fw.feed(tx.encode(P.Estop(), 0), 70)
print("ok" if fw.state == core.ESTOP else f"state {fw.state} after the genuine ESTOP")
""")

    @case(6, "echoed TELEM counts as link activity (no link-silence FAULT)")
    def _reflect_watchdog(d):
        return py("""
fw, tx = firmware()
fw.feed(tx.encode(P.Arm(), 0), 0)
for t in range(0, 3000, 20):
    fw.feed(fw.telem(t), t)  # the PC is gone; a relay sends the robot's frames back
    fw.update(t, 0, 0)
print("ok" if fw.state == core.FAULT else f"state {fw.state} after 3 s of echoes only")
""")

    @case(6, "PC takes its own CMD_VEL back, then refuses genuine TELEM")
    def _reflect_pc(d):
        return py("""
fw, tx = firmware()
rx = P.Receiver(KEY)
got = rx.feed(fw.telem(0))
tx.seq = 30000
rx.feed(tx.encode(P.CmdVel(800, 0, 250), 0))  # the PC's own frame, echoed
got += rx.feed(fw.telem(20))
print("ok" if len(got) == 2 else f"{len(got)} of 2 genuine TELEM accepted")
""")

    @case(6, "two robots on one radio: robot 1 obeys an ARM meant for robot 2")
    def _two_robots(d):
        return py("""
if V2:
    a, _ = firmware(robot_id=1)
    b, tx = firmware(robot_id=2)
    tx.session = a.session  # even in robot 1's session
    a.feed(tx.encode(P.Arm(), 0), 0)
else:
    a, tx = firmware()
    a.feed(tx.encode(P.Arm(), 0), 0)  # no way to address robot 2 alone
print("ok" if a.state == core.DISARMED else "robot 1 ARMED by robot 2's frame")
""")

    @case(6, "frames recorded before a firmware reboot are accepted after it")
    def _reboot(d):
        return py("""
fw, tx = firmware()
rec = [tx.encode(P.Arm(), 0)] + [tx.encode(P.CmdVel(800, 0, 500), 0) for _ in range(3)]
again, _ = firmware()  # rebooted
for data in rec:
    again.feed(data, 5)
print("ok" if again.state == core.DISARMED else "the rebooted firmware ARMED on a recording")
""")

    # ------------------------------------------------------------------ 7: counter wrap

    @case(7, "CMD_VEL recorded 40,000 frames earlier, replayed to the firmware")
    def _wrap_fw(d):
        return py(
            """
fw, tx = firmware()
fw.feed(tx.encode(P.Arm(), 0), 0)
old = tx.encode(P.CmdVel(900, 0, 500), 0)
for _ in range(40000):
    tx.encode(P.Heartbeat(), 0)
fw.feed(tx.encode(P.CmdVel(0, 0, 250), 0), 10)
before = fw.rx.last_seq
fw.feed(old, 20)
print("ok" if fw.rx.last_seq == before and fw.target_v == 0.0 else "accepted: seq moved back")
""",
            timeout=120,
        )

    @case(7, "TELEM recorded 40,000 frames earlier, replayed to the PC")
    def _wrap_pc(d):
        return py(
            """
fw, _ = firmware()
rx = P.Receiver(KEY)
old = fw.telem(0)
for t in range(40000):
    fw.telem(t)
got = rx.feed(fw.telem(1)) + rx.feed(old)
print("ok" if len(got) == 1 else "the old TELEM was accepted")
""",
            timeout=120,
        )

    # ------------------------------------------------------------------ 8: stale poses

    def _pose_case(d, sends) -> str | None:
        return py(f"""
import socket, time
from losavoid.robot import mocap_udp as M
from losavoid.robot.mocap import open_pose_source
src = open_pose_source("udp://127.0.0.1:0")
tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
def send(frame, t):
    tx.sendto(M.encode(M.MocapFrame(frame, t, (M.Body("robot", True, t, 0.0, 0.0, 0.0),))),
              src.sock.getsockname())
    time.sleep(0.01)
for k in range(20):
    send(k, 100.0 + 0.01 * k)
time.sleep(0.05)
fresh = src.latest("robot").receive_time
{sends}
time.sleep(0.05)
p = src.latest("robot")
src.close()
print("ok" if p.receive_time == fresh else f"stale pose taken as new (capture {{p.capture_time}})")
""")

    @case(8, "a relay repeats one pose datagram (frozen pose, fresh receive times)")
    def _frozen(d):
        return _pose_case(d, "for _ in range(30):\n    send(19, 100.19)")

    @case(8, "poses delivered late and out of order")
    def _late(d):
        return _pose_case(d, "for k in range(10):\n    send(5 + k, 100.05 + 0.01 * k)")

    @case(8, "sil: a frozen pose stream stops the robot, naming the cause")
    def _frozen_rig(d):
        res = run(
            "sil",
            "--scenario",
            "thesis-2",
            "--out",
            d / "o",
            "--fault",
            "mocap-freeze@1.0",
            "--duration",
            "3",
            "--start-delay",
            "0.5",
            cwd=d,
            timeout=120,
        )
        if res[0] is None:
            return "hung"
        summary = d / "o" / "summary.json"
        if not summary.exists():
            return f"exit {res[0]}: {(res[2].strip().splitlines() or [''])[-1][:120]}"
        s = json.loads(summary.read_text())
        reason = s.get("runtime", {}).get("reason", "")
        return None if "repeated" in reason else f"runtime: {s['runtime'].get('status')} {reason}"

    # ------------------------------------------------------------------ 9: certify

    certifiable = scenario_text.replace("speed: 0.5}", "speed: 0.5, speed_limits: [0.2, 1.0]}")
    apf = certifiable.replace("avoidance: {gain: 1.5,", "avoidance: {method: apf, gain: 0.05,")
    cbf = certifiable.replace("avoidance: {gain: 1.5,", "avoidance: {method: cbf,")

    @case(9, "certify a scenario of method apf (--design --write-gain)")
    def _apf(d):
        p = write(d, "s.yaml", apf)
        res = run("certify", p, "--design", "--write-gain", cwd=d)
        if "gain: 0.05" not in p.read_text():
            return "wrote a LOS gain into apf's repulsion gain"
        return clean_error(res, mentions=("method",))

    @case(9, "certify a scenario of method cbf")
    def _cbf(d):
        return clean_error(run("certify", write(d, "s.yaml", cbf), cwd=d), mentions=("method",))

    @case(9, "certify reach.d_min 5 with R = 2")
    def _dmin(d):
        p = write(d, "c.yaml", spec_text + "reach: {d_min: 5.0}\n")
        return clean_error(run("certify", p, "--reach", cwd=d), mentions=("d_min",))

    @case(9, "certify reach.step 1e6")
    def _step(d):
        p = write(d, "c.yaml", spec_text + "reach: {step: 1.0e+6}\n")
        return clean_error(run("certify", p, "--reach", cwd=d), mentions=("step",))

    # ------------------------------------------------------------------ 10: options

    robot = [
        "robot",
        "--scenario",
        "thesis-2",
        "--mocap",
        "udp://127.0.0.1:0",
        "--link",
        "udp://127.0.0.1:9",
    ]
    for opt, value in (
        ("--start-delay", "nan"),
        ("--duration", "nan"),
        ("--ttl", "inf"),
        ("--max-pose-age", "inf"),
        ("--rate", "1e300"),
    ):

        def _opt(d, opt=opt, value=value):
            return clean_error(run(*robot, opt, value, cwd=d, timeout=30), mentions=(opt,))

        case(10, f"robot {opt} {value}")(_opt)

    @case(10, "virtual-robot --wiggle nan")
    def _wiggle(d):
        res = run(
            "virtual-robot",
            "--scenario",
            "thesis-2",
            "--mocap",
            "udp://127.0.0.1:9",
            "--wiggle",
            "nan",
            cwd=d,
            timeout=15,
        )
        return clean_error(res, mentions=("--wiggle",))

    @case(10, "sil --fault forge@inf")
    def _forge_inf(d):
        res = run(
            "sil",
            "--scenario",
            "thesis-2",
            "--out",
            d / "o",
            "--fault",
            "forge@inf",
            cwd=d,
            timeout=60,
        )
        return clean_error(res, mentions=("forge",))

    # ------------------------------------------------------------------ 11: rig, signals

    def _sil_proc(d, out, *extra):
        env = {**os.environ, "MPLBACKEND": "Agg"}
        args = [
            sys.executable,
            "-m",
            "losavoid.cli.app",
            "sil",
            "--scenario",
            "thesis-2",
            "--out",
            str(out),
            "--start-delay",
            "0.5",
            *extra,
        ]
        return subprocess.Popen(
            args,
            cwd=d,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
            env=env,
        )

    def _group_left(pgid: int) -> list[int]:
        left = []
        for st in Path("/proc").glob("[0-9]*/stat"):
            with contextlib.suppress(OSError, IndexError, ValueError):
                fields = st.read_text().rsplit(")", 1)[1].split()
                if int(fields[2]) == pgid and fields[0] != "Z":
                    left.append(int(st.parent.name))
        return left

    @case(11, "SIGTERM to sil: children stopped, summary says how it ended")
    def _sil_term(d):
        p = _sil_proc(d, d / "o", "--duration", "20")
        time.sleep(8.0)
        os.kill(p.pid, signal.SIGTERM)
        try:
            p.wait(timeout=60)
        except subprocess.TimeoutExpired:
            p.kill()
            return "did not end within 60 s of SIGTERM"
        time.sleep(1.0)
        left = _group_left(p.pid)
        for pid in left:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        if left:
            return f"{len(left)} child process(es) left running"
        s = d / "o" / "summary.json"
        if not s.exists():
            return f"exit {p.returncode}, no summary"
        ended = json.loads(s.read_text()).get("ended", "")
        return None if "SIGTERM" in ended else f"summary does not say how it ended ({ended!r})"

    @case(11, "two sil on one --out")
    def _two_sil(d):
        a = _sil_proc(d, d / "o", "--duration", "3")
        time.sleep(1.0)
        b = _sil_proc(d, d / "o", "--duration", "3")
        _out_b, err_b = b.communicate(timeout=120)
        a.communicate(timeout=120)
        if b.returncode != 2:
            return f"second rig: exit {b.returncode}"
        return None if len(err_b.strip().splitlines()) == 1 else "second rig: not one line"

    @case(11, "sil --fault link-cut@100 on a 2 s run (never fires)")
    def _past_end(d):
        res = run(
            "sil",
            "--scenario",
            "thesis-2",
            "--out",
            d / "o",
            "--fault",
            "link-cut@100",
            "--duration",
            "2",
            "--start-delay",
            "0.5",
            cwd=d,
            timeout=120,
        )
        return None if "warning" in res[2].lower() else "no warning"

    # ------------------------------------------------------------------ 12: paths, values

    for host in ("a" * 70, "a..b"):

        def _host(d, host=host):
            res = run(*robot[:-1], f"udp://{host}:5000", cwd=d, timeout=30)
            return clean_error(res, mentions=("host",))

        case(12, f"robot --link udp://{host[:12]}...:5000")(_host)

    def _fifo(d) -> Path:
        f = d / "fifo"
        os.mkfifo(f)
        return f

    @case(12, "robot --key-file /dev/zero")
    def _zero_key(d):
        return clean_error(run(*robot, "--key-file", "/dev/zero", cwd=d, timeout=30))

    @case(12, "robot --key-file FIFO")
    def _fifo_key(d):
        return clean_error(run(*robot, "--key-file", _fifo(d), cwd=d, timeout=30))

    @case(12, "run FIFO (scenario)")
    def _fifo_scenario(d):
        return clean_error(run("run", _fifo(d), "--out", d / "o", cwd=d, timeout=30))

    @case(12, "run thesis-2 --mcap DIR")
    def _mcap_dir(d):
        (d / "m").mkdir()
        res = run("run", "thesis-2", "--out", d / "o", "--mcap", d / "m", cwd=d)
        parts = list(d.glob("**/*.part"))
        return clean_error(res) or (f"left {parts[0].name}" if parts else None)

    @case(12, "robot --log DIR")
    def _log_dir(d):
        (d / "m").mkdir()
        return clean_error(run(*robot, "--log", d / "m", cwd=d, timeout=30))

    @case(12, "virtual-robot --pty-link DIR")
    def _pty_dir(d):
        res = run(
            "virtual-robot",
            "--scenario",
            "thesis-2",
            "--mocap",
            "udp://127.0.0.1:9",
            "--pty-link",
            d,
            cwd=d,
            timeout=15,
        )
        return clean_error(res)

    @case(12, "sil --out FILE")
    def _sil_file(d):
        f = write(d, "f", "x")
        return clean_error(run("sil", "--scenario", "thesis-2", "--out", f, cwd=d, timeout=60))

    @case(12, "replay of a 5-byte file")
    def _replay_short(d):
        return clean_error(run("replay", write(d, "l.mcap", b"\x89MCAP"), cwd=d))

    @case(12, "cbf with solver osqp, alpha 1e300")
    def _alpha(d):
        text = scenario_text.replace(
            "avoidance: {gain: 1.5,", "avoidance: {method: cbf, solver: osqp, alpha: 1.0e+300,"
        )
        return clean_error(
            run("run", write(d, "s.yaml", text), "--out", d / "o", cwd=d), mentions=("alpha",)
        )

    @case(12, "run --live --port 70000")
    def _port_big(d):
        return clean_error(
            run("run", "thesis-2", "--out", d / "o", "--live", "--port", "70000", cwd=d),
            mentions=("port",),
        )

    @case(12, "run --live --port in use")
    def _port_used(d):
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        s.listen()
        try:
            res = run(
                "run",
                "thesis-2",
                "--out",
                d / "o",
                "--live",
                "--port",
                str(s.getsockname()[1]),
                cwd=d,
            )
        finally:
            s.close()
        return clean_error(res)

    @case(12, "8 MB/s of zero bytes on the link: the loop goes on")
    def _flood(d):
        return py(
            """
import threading, time
from losavoid.robot.runtime import CommandLink
class Flood:
    state = "open"
    def receive(self, timeout):
        return bytes(4096)
    def send(self, data):
        pass
link = CommandLink(Flood(), None)
done = []
th = threading.Thread(target=lambda: done.append(link.poll()), daemon=True)
th.start()
th.join(5.0)
print("ok" if done else "poll() never returned")
""",
            timeout=30,
        )
