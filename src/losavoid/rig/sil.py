"""The software-in-the-loop rig: virtual robot + runtime on one machine, with faults.

``run_sil`` starts ``losavoid virtual-robot`` (the firmware core on a
pseudo-terminal, publishing motion-capture datagrams) and ``losavoid robot``
(the runtime) as separate processes, so the runtime can be SIGKILLed. Between
them sit a fault-injecting pty proxy on the command link and a relay on the
pose stream (``losavoid.rig.faults``). A fresh shared key is made for each
run. The scenario runs to its end (or to the runtime's e-stop); then

* ``DIR/log.mcap``: the runtime's log (Foxglove opens it);
* ``DIR/summary.json``: the keys of ``losavoid run`` computed from the log,
  the simulator's figures for the same scenario (``sim``), the runtime's
  loop figures (``runtime``), and ``faults``: per fault its kind, time and
  what was measured (``stop_latency`` s from the fault to both wheels at
  rest, frames rejected by reason at the firmware and at the PC);
* ``DIR/run.png`` (snapshots, d(t), eta(t), as for a simulated run) and
  ``DIR/speeds.png`` (commanded vs achieved speed and turn rate).

Fault times are scenario time (s after ARM, when the controller starts).
"""

from __future__ import annotations

import json
import math
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from losavoid.io import atomic
from losavoid.rig.faults import Fault, LinkProxy, PoseRelay

STARTUP_TIMEOUT = 60.0  # s for the virtual robot to print its link (imports on a loaded machine)
# The rig's poses come from a process on the same (possibly loaded) machine, whose scheduling
# stalls a real motion-capture system does not have: the rig's runtime allows older poses than
# the robot's default (0.2 s) unless told otherwise (--max-pose-age).
RIG_MAX_POSE_AGE = 0.5  # s
SETTLE_TIMEOUT = 3.0  # s to wait, after the runtime has gone, for the wheels to come to rest
SIL_FILES = frozenset({"summary.json", "log.mcap", "run.png", "speeds.png", "rig"})


class Interrupted(BaseException):
    """SIGTERM or SIGINT during a rig run: unwinds to the clean-up, which stops every child
    process, and the summary still gets written (``ended``)."""


def _raise_interrupted(signum, _frame):
    raise Interrupted(signal.Signals(signum).name)


def _on_signals(handler):
    """Install ``handler`` for SIGTERM and SIGINT; the previous handlers (or {} off the main
    thread, where signals cannot be caught)."""
    old = {}
    for sig in (signal.SIGTERM, signal.SIGINT):
        try:
            old[sig] = signal.signal(sig, handler)
        except ValueError:  # not the main thread
            break
    return old


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _losavoid(*args: str) -> list[str]:
    return [sys.executable, "-m", "losavoid", *args]


def _read_link_line(proc: subprocess.Popen, timeout: float, errors: Path) -> str:
    """The ``link: /dev/pts/N`` line the virtual robot prints first; its later output is
    drained by the same thread (so the pipe never fills)."""
    box: dict[str, str] = {}
    found = threading.Event()

    def read() -> None:
        for line in proc.stdout:
            if "device" not in box and line.startswith("link:"):
                box["device"] = line.split(":", 1)[1].strip()
                found.set()

    threading.Thread(target=read, daemon=True).start()
    found.wait(timeout)
    if "device" not in box:
        text = errors.read_text().strip() if errors.exists() else ""
        raise RuntimeError(
            f"virtual-robot printed no 'link:' line within {timeout:g} s"
            + (f": {text.splitlines()[-1]}" if text else "")
        )
    return box["device"]


def _stop(proc: subprocess.Popen | None, timeout: float = 5.0) -> None:
    if proc is None or proc.poll() is not None:
        return
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout)


def run_sil(
    scenario_arg: str,
    out: Path,
    faults: list[Fault] = (),
    rate: float = 50.0,
    start_delay: float = 5.0,
    ttl: float = 0.2,
    duration: float | None = None,
    seed: int = 0,
    progress=None,
    robot_command: list[str] | None = None,
    max_pose_age: float = RIG_MAX_POSE_AGE,
    plots: bool = True,
) -> dict:
    """Run the rig once (module docstring); returns the summary written to ``out``.

    ``robot_command`` starts the robot side instead of ``losavoid virtual-robot``
    (a lab's own rig): it gets ``--scenario S --mocap udp://127.0.0.1:P --key-file F``
    and must print ``link: DEVICE`` first.
    """
    from losavoid.scenario import load_scenario

    scenario = load_scenario(scenario_arg)
    out.mkdir(parents=True, exist_ok=True)
    rig = out / "rig"  # this run's key, the processes' output and the runtime's figures
    if rig.exists():
        shutil.rmtree(rig)
    rig.mkdir()
    key_hex = secrets.token_hex(32)
    key_file = rig / "key"
    key_file.write_text(key_hex + "\n")
    key = bytes.fromhex(key_hex)
    runtime_port = _free_udp_port()
    relay = PoseRelay(runtime_port)
    robot_proc = runtime_proc = proxy = None
    log_path = out / "log.mcap"
    stats_path = rig / "runtime.json"
    measured: list[dict] = []
    robot_err = open(rig / "virtual-robot.err", "w")  # noqa: SIM115 (closed in finally)
    runtime_out = open(rig / "runtime.out", "w")  # noqa: SIM115
    ended = "completed"
    previous = _on_signals(_raise_interrupted)
    try:
        robot_proc = subprocess.Popen(
            [
                *(  # a lab's own program keeps the documented --scenario S
                    [*robot_command, "--scenario", scenario_arg]
                    if robot_command
                    else [*_losavoid("virtual-robot"), scenario_arg]
                ),
                "--mocap",
                f"udp://127.0.0.1:{relay.port}",
                "--key-file",
                str(key_file),
            ],
            stdout=subprocess.PIPE,
            stderr=robot_err,
            text=True,
        )
        device = _read_link_line(robot_proc, STARTUP_TIMEOUT, rig / "virtual-robot.err")
        proxy = LinkProxy(device, key, seed=seed)
        args = [
            "robot",
            scenario_arg,
            "--mocap",
            f"udp://127.0.0.1:{runtime_port}",
            "--link",
            f"serial://{proxy.device}",
            "--key-file",
            str(key_file),
            "--rate",
            str(rate),
            "--start-delay",
            str(start_delay),
            "--ttl",
            str(ttl),
            "--max-pose-age",
            str(max_pose_age),
            "--log",
            str(log_path),
            "--stats",
            str(stats_path),
        ]
        if duration is not None:
            args += ["--duration", str(duration)]
        runtime_proc = subprocess.Popen(
            _losavoid(*args), stdout=runtime_out, stderr=subprocess.STDOUT, text=True
        )
        total = (duration if duration is not None else scenario.duration) + start_delay
        measured = _drive(runtime_proc, proxy, relay, faults, total, progress)
        runtime_proc.wait(timeout=total + STARTUP_TIMEOUT)
        _wait_for_rest(proxy, time.monotonic(), SETTLE_TIMEOUT)  # the robot's own stop, measured
    except Interrupted as sig:
        ended = f"interrupted by {sig}"
    finally:
        _on_signals(signal.SIG_IGN)  # a second signal must not cut the clean-up short
        try:
            _stop(runtime_proc)  # SIGTERM: the runtime e-stops and writes its figures
            _stop(robot_proc)
            if proxy is not None:
                proxy.close()
            relay.close()
            robot_err.close()
            runtime_out.close()
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    if proxy is None:  # interrupted before the rig was up
        summary = {"name": scenario.name, "rig": True, "faults": [], "runtime": {}}
    else:
        summary = _summarise(
            scenario, out, log_path, stats_path, proxy, measured, rate, ttl, runtime_proc, plots
        )
    summary["seed"] = seed
    summary["ended"] = ended
    atomic.write_json(out / "summary.json", summary)
    return summary


def _wait_for_rest(proxy: LinkProxy, t0: float, timeout: float) -> None:
    """Keep the proxy reading TELEM until the wheels are at rest after ``t0`` (or ``timeout``)."""
    end = t0 + timeout
    eps = rest_threshold() * 1e3
    while time.monotonic() < end:
        if proxy.wheels_stopped_after(t0, eps) is not None:
            time.sleep(0.1)  # a few more frames for the record
            return
        time.sleep(0.02)


def _drive(runtime_proc, proxy: LinkProxy, relay: PoseRelay, faults, total, progress) -> list:
    """Wait for ARM, fire each fault at its time, until the runtime exits; the fault records."""
    pending = sorted(faults, key=lambda f: f.t)
    fired: list[dict] = []
    end = time.monotonic() + total + STARTUP_TIMEOUT
    while runtime_proc.poll() is None and time.monotonic() < end:
        time.sleep(0.005)
        if proxy.t_arm is None:
            continue
        ts = time.monotonic() - proxy.t_arm
        if progress is not None:
            progress(ts)
        while pending and ts >= pending[0].t:
            f = pending.pop(0)
            now = time.monotonic()
            rec = {"kind": f.kind, "spec": f.label, "t": now - proxy.t_arm, "_t_mono": now}
            if f.kind == "link-cut":
                proxy.cut()
            elif f.kind == "drop":
                proxy.drop_p = f.p
            elif f.kind == "corrupt":
                proxy.corrupt_p = f.p
            elif f.kind == "forge":
                proxy.forge()
            elif f.kind == "replay":
                rec["injected"] = proxy.replay()
            elif f.kind == "mocap-stop":
                relay.stop_forwarding()
            elif f.kind == "mocap-freeze":
                relay.freeze()
            elif f.kind == "kill-runtime":
                runtime_proc.send_signal(signal.SIGKILL)
            fired.append(rec)
    return fired


def _rejected_at_robot(proxy: LinkProxy, t0: float) -> dict[str, int]:
    """Firmware rejections (from its TELEM counters) since monotonic time ``t0``."""
    from losavoid.robot.protocol import REASONS

    before = [s for s in proxy.telem if s.t < t0]
    base = before[-1].telem.rejected if before else (0,) * len(REASONS)
    last = proxy.telem[-1].telem.rejected if proxy.telem else base
    return {r: (b - a) % 65536 for r, a, b in zip(REASONS, base, last, strict=True)}


def _fault_figures(rec: dict, proxy: LinkProxy, period: float, ttl: float) -> dict:
    t0 = rec.pop("_t_mono")
    rec["rejected_at_robot"] = _rejected_at_robot(proxy, t0)
    if rec["kind"] in ("link-cut", "mocap-stop", "mocap-freeze", "kill-runtime"):
        before = [x for x in proxy.telem if x.t < t0]
        tm = before[-1].telem if before else None
        speed = (abs(tm.speed_left_mm_s) + abs(tm.speed_right_mm_s)) / 2000.0 if tm else 0.0
        rec["speed_at_fault"] = speed
        decel = firmware_deceleration()
        rec["ramp_down"] = speed / decel if decel else 0.0
        eps = rest_threshold()
        found = proxy.wheels_stopped_after(t0, eps * 1e3)
        stopped, resolution = found if found is not None else (None, None)
        rec["stop_latency"] = None if stopped is None else stopped - t0
        rec["resolution"] = resolution  # the TELEM interval: the stop happened within it
        rec["rest_threshold"] = eps
        zero = proxy.wheels_stopped_after(t0, setpoint=True)
        rec["setpoint_zero_latency"] = None if zero is None else zero[0] - t0
        rec["wheels"] = [  # TELEM around the stop: s after the fault, wheel speeds m/s, state
            [
                round(x.t - t0, 4),
                x.telem.speed_left_mm_s / 1e3,
                x.telem.speed_right_mm_s / 1e3,
                x.telem.state,
            ]
            for x in proxy.telem
            if -0.05 <= x.t - t0 <= (rec["stop_latency"] or 1.0) + 0.05
        ]
        last = proxy.last_command_before(t0)
        rec["since_last_command"] = None if stopped is None or last is None else stopped - last
        rec["ttl"] = ttl
        rec["control_period"] = period
    if rec["kind"] in ("drop", "corrupt"):
        rec["frames"] = {"to_robot": proxy.counts.to_robot, "to_runtime": proxy.counts.to_runtime}
    return rec


def firmware_deceleration() -> float | None:
    """The firmware's linear deceleration limit (m/s^2): its timeout ramp-down, or None."""
    try:
        from losavoid_fw.config import LIMITS
    except ImportError:
        return None
    return float(LIMITS["linear.x.max_deceleration"])


def rest_threshold() -> float:
    """m/s below which a wheel counts as at rest: one encoder count per firmware control period
    (the speed the encoders can resolve), from the firmware's config; 0.001 without it."""
    try:
        from losavoid_fw.config import LOOP, ROBOT
    except ImportError:
        return 0.001
    count = 2.0 * math.pi * ROBOT["wheel_radius"] / ROBOT["ticks_per_rev"]  # m per count
    return count / (LOOP["control_period_ms"] / 1000.0)


def ramp_down_time(fault: dict) -> float:
    """s the firmware's ramp-down takes from the speed a fault found the robot at."""
    return float(fault.get("ramp_down") or 0.0)


def _summarise(
    scenario, out, log_path, stats_path, proxy, fired, rate, ttl, runtime_proc, plots
) -> dict:
    from losavoid.robot.log import read_log, recover_partial
    from losavoid.robot.replay import log_summary, plot_log

    recover_partial(log_path)
    summary: dict = {"name": scenario.name, "rig": True, "seed": None}
    runtime = json.loads(stats_path.read_text()) if stats_path.exists() else {}
    if not runtime:
        text = (stats_path.parent / "runtime.out").read_text().strip()
        runtime = {
            "status": "killed" if any(f["kind"] == "kill-runtime" for f in fired) else "failed",
            "output": text.splitlines()[-1] if text else "",
        }
    if log_path.exists():
        log = read_log(log_path)
        summary |= log_summary(log, scenario)
        if plots:
            plot_log(log, scenario, out, summary)
    else:
        summary["error"] = "no log was written"
    if plots:  # the simulator's figures for the same scenario, to compare with
        from losavoid.runs import run_scenario

        sim = run_scenario(scenario).summary
        summary["sim"] = {
            k: sim[k]
            for k in ("min_distance", "time_of_min_distance", "safety_violation", "contact")
        }
        if summary.get("min_distance") is not None and sim["min_distance"]:
            summary["min_distance_vs_sim"] = summary["min_distance"] / sim["min_distance"] - 1.0
    summary["runtime"] = runtime
    summary["runtime_exit"] = None if runtime_proc is None else runtime_proc.returncode
    summary["faults"] = [_fault_figures(r, proxy, 1.0 / rate, ttl) for r in fired]
    summary["link"] = {"to_robot": proxy.counts.to_robot, "to_runtime": proxy.counts.to_runtime}
    if "t0_monotonic" in runtime and runtime.get("t_end") is not None:
        # frames corrupted on their way to the runtime while it was still reading the link
        until = runtime["t0_monotonic"] + runtime["t_end"] - 0.05
        summary["link"]["corrupted_to_runtime_while_read"] = sum(
            1 for t, d in proxy.corrupted_at if d == "to_runtime" and t <= until
        )
    if proxy.telem:
        summary["firmware_rejected"] = proxy.telem[-1].telem.rejected_by_reason
    return summary
