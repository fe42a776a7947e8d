"""What each baseline costs against ``los``: one encounter from 400 random directions.

    python bench/bench_baselines.py        (make bench runs it with the others)

The encounter of ``examples/sweep-speed-gain.yaml`` at one grid point: thesis
case 4, duration 30 s (3000 steps at dt = 0.01 s), bearing noise 0.05 rad, the
obstacle at speed ratio 1.0 on a collision course 14 s in from a heading drawn
uniformly, missing by a uniform -0.5..0.5 m; 400 trials, the same trials for
every method. Each method is run once to warm up (compile or load the cache,
import pyrvo / the QP solver), then timed: compute seconds (the simulation's
own loop, ``simulate_scenarios(..., timing=)``; start-up and the scenarios'
validation excluded), median of 3, and the ratio to ``los`` measured in the same
process. Goal: each baseline at most 3 x ``los``. The same for ``BASELINE``
(the commit before this work, exported with ``git archive``), in its own process,
one round (its ``vo`` alone took about 40 s).

Wall seconds on a possibly shared machine: compare within one run.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from bench_sweep import baseline_src  # noqa: E402

BASELINE = "e6e132d"  # before the method units and the one world step (issue 18)
METHODS = ("los", "apf", "cbf", "orca", "vo")
TRIALS = 400
ROUNDS = 3


def trials(method: str) -> list:
    """The 400 encounters for ``method`` (its own default parameters), seeded."""
    import numpy as np

    from losavoid.experiments.overrides import build_scenario
    from losavoid.scenario import load_scenario

    base = load_scenario("thesis-4").model_dump(mode="json")
    base["avoidance"] = {"method": method}
    rng = np.random.default_rng(20261214)
    heads = rng.uniform(-math.pi, math.pi, TRIALS)
    miss = rng.uniform(-0.5, 0.5, TRIALS)
    fixed = {
        "duration": 30.0,
        "sensor.bearing_noise": 0.05,
        "obstacles.0.collision_time": 14.0,
        "obstacles.0.speed_ratio": 1.0,
    }
    return [
        build_scenario(
            base, {**fixed, "obstacles.0.heading": float(h), "obstacles.0.miss_distance": float(m)}
        )
        for h, m in zip(heads, miss, strict=True)
    ]


def child(methods: list[str], rounds: int = ROUNDS) -> dict:
    """Compute seconds (median of ``rounds``) and mean min distance per method, this process."""
    from losavoid.experiments.baselines.harness import simulate_scenarios

    out = {}
    for m in methods:
        scs = trials(m)
        simulate_scenarios(scs[:2], record=False)  # warm-up: compile / load, imports
        seconds = []
        for _ in range(rounds):
            timing: dict = {}
            res = simulate_scenarios(scs, seeds=3, record=False, timing=timing)
            seconds.append(timing["loop_seconds"])
        out[m] = {
            "compute_s": statistics.median(seconds),
            "min_distance": float(res.metrics["min_distance"].mean()),
        }
    return out


def run_child(src: Path | None, rounds: int = ROUNDS) -> dict:
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(src)
    res = subprocess.run(
        [sys.executable, __file__, "--child", ",".join(METHODS), str(rounds)],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    if res.returncode:
        raise RuntimeError(f"child failed:\n{res.stderr}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    if len(sys.argv) == 4 and sys.argv[1] == "--child":
        print(json.dumps(child(sys.argv[2].split(","), int(sys.argv[3]))))
        return
    with tempfile.TemporaryDirectory() as tmp:
        base = baseline_src(Path(tmp), BASELINE)
        t = time.perf_counter()
        now = run_child(None)
        before = run_child(base, 1) if base else None  # one round: its vo alone took ~40 s
        print(
            f"{TRIALS} encounters (thesis-4, speed ratio 1.0, random heading and miss, 3000 "
            f"steps), compute seconds without start-up, median of {ROUNDS} "
            f"({time.perf_counter() - t:.0f} s in all)"
        )
        head = f"{'method':8s} {'compute s':>10s} {'x los':>6s} {'mean d_min':>10s}"
        if before:
            head += f"   baseline {BASELINE} (1 round): {'compute s':>9s} {'x los':>6s}"
            head += f" {'d_min':>6s}"
        print(head)
        for m in METHODS:
            r = now[m]
            line = (
                f"{m:8s} {r['compute_s']:10.3f} {r['compute_s'] / now['los']['compute_s']:6.1f} "
                f"{r['min_distance']:10.3f}"
            )
            if before:
                b = before[m]
                ratio = b["compute_s"] / before["los"]["compute_s"]
                line += f"   {'':>{len(BASELINE) + 20}s} {b['compute_s']:9.3f} {ratio:6.1f}"
                line += f" {b['min_distance']:6.3f}"
            print(line)
        print("goal: each baseline <= 3 x los; mean d_min (m) equal in both trees: the same runs")


if __name__ == "__main__":
    main()
