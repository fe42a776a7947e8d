"""The thesis's Chapter 5 in the rig: the four cases, and repeated link cuts.

Each case runs in ``losavoid sil`` at real time (virtual robot and runtime as processes, 50 Hz,
the controller starting 5 s in, as on the thesis's robot; case 3's obstacle on a hand-wiggled
path), and its minimum separation is printed beside the simulator's for the same scenario.
Then ``TRIALS`` link cuts at t = 8 s of thesis-2 print their stop latencies against the bound
ttl + one control period + the firmware's ramp-down (+ the TELEM interval that resolves it).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from losavoid.rig.faults import parse_fault
from losavoid.rig.sil import run_sil

CASES = ("thesis-1", "thesis-2", "thesis-3-wiggly", "thesis-4")
TRIALS = 5
TTL, RATE = 0.2, 50.0
OUT = Path("out/bench-robot")  # each case's summary.json, log.mcap and figures are kept here


def main() -> None:
    cases = [a for a in sys.argv[1:] if not a.startswith("-")] or CASES
    print(f"{'case':16s} {'rig min sep':>11s} {'sim min sep':>11s} {'diff':>7s}  status")
    for name in cases:
        s = run_sil(name, OUT / name, rate=RATE, start_delay=5.0, ttl=TTL)
        rig, sim = s["min_distance"], s["sim"]["min_distance"]
        print(
            f"{name:16s} {rig:9.3f} m {sim:9.3f} m {s['min_distance_vs_sim']:+7.1%}  "
            f"{s['runtime']['status']} {s['runtime'].get('reason', '')}, "
            f"safety violation {s['safety_violation']}"
        )
    if "--no-cuts" in sys.argv:
        return
    print(f"\nlink cut at t = 8 s of thesis-2, {TRIALS} trials (ttl {TTL} s, {RATE:g} Hz):")
    for trial in range(TRIALS):
        with tempfile.TemporaryDirectory() as tmp:
            s = run_sil(
                "thesis-2",
                Path(tmp),
                [parse_fault("link-cut@8")],
                rate=RATE,
                start_delay=1.0,
                ttl=TTL,
                duration=9.0,
                seed=trial,
                plots=False,
            )
        (f,) = s["faults"]
        bound = TTL + 1 / RATE + f["ramp_down"]
        print(
            f"  trial {trial}: setpoint zero {f['setpoint_zero_latency'] * 1e3:6.1f} ms, "
            f"wheels at rest {f['stop_latency'] * 1e3:6.1f} ms "
            f"(resolution {f['resolution'] * 1e3:4.1f} ms; bound ttl + period + ramp "
            f"{bound * 1e3:6.1f} ms; speed at the cut {f['speed_at_fault']:.2f} m/s)"
        )


if __name__ == "__main__":
    main()
