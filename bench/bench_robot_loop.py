"""The robot runtime's loop timing in the rig, at 50 Hz and 200 Hz.

Runs ``losavoid sil`` (runtime and virtual robot as separate processes over a
pseudo-terminal and loopback UDP) for a few seconds of control at each rate
and prints the runtime's own figures: period jitter |period - 1/rate| and the
pose-to-command latency (pose received -> CMD_VEL queued), p50 / p99 / max,
and overruns. The baseline in the same run is the sleep floor: a bare
``deadline += period`` loop that only sleeps, at the same rates, so the
runtime's extra jitter is what its own work adds on this (loaded) machine.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from losavoid.rig.sil import run_sil

SECONDS = 5.0


def bare_loop(rate: float, seconds: float) -> np.ndarray:
    """Jitter (s) of a loop that does nothing but sleep to its deadlines."""
    period = 1.0 / rate
    deadline = time.monotonic()
    last, out = None, []
    end = deadline + seconds
    while deadline < end:
        now = time.monotonic()
        if last is not None:
            out.append(abs(now - last - period))
        last = now
        deadline += period
        time.sleep(max(0.0, deadline - time.monotonic()))
    return np.asarray(out)


def ms(x: float) -> str:
    return f"{x * 1e3:7.3f}"


def main() -> None:
    robot = None
    if "--fake" in sys.argv:  # the PC side alone, against the tests' fake robot
        robot = [sys.executable, str(Path(__file__).parents[1] / "tests/fake_virtual_robot.py")]
    print(
        f"{'rate':>6} {'what':>8} | jitter p50    p99    max (ms) | latency p50    p99    max (ms)"
        " | overruns"
    )
    for rate in (50.0, 200.0):
        base = bare_loop(rate, 2.0)
        p50, p99 = np.percentile(base, 50), np.percentile(base, 99)
        print(f"{rate:6.0f} {'sleep':>8} | {ms(p50)} {ms(p99)} {ms(base.max())} |" + " " * 31 + "|")
        with tempfile.TemporaryDirectory() as tmp:
            s = run_sil(
                "thesis-2",
                Path(tmp),
                rate=rate,
                start_delay=1.0,
                duration=SECONDS,
                robot_command=robot,
            )
        r = s["runtime"]
        print(
            f"{rate:6.0f} {'runtime':>8} | {ms(r['jitter_p50'])} {ms(r['jitter_p99'])}"
            f" {ms(r['jitter_max'])} | {ms(r['latency_p50'])} {ms(r['latency_p99'])}"
            f" {ms(r['latency_max'])} | {r['overruns']}"
        )


if __name__ == "__main__":
    main()
