"""Per-step compute cost of every avoidance method, side by side in one run.

The same encounters for every method (the standard suite's crossings at
speed ratio 0.75, 2 deg bearing noise, 4 per crossing type); the engine runs
them 32 times over (its parallel loop needs that much work to hide its
thread start-up). Each method is run once to warm up (compile, imports),
then timed. Two figures per method, in
microseconds per robot-step:

* ``closed loop``: the whole step (sensing, follower, method, limits, motion,
  metrics; not the packing of the scenarios into arrays) divided by
  robot-steps: the compiled engine for the LOS methods; for the baselines the
  compiled harness (none, apf, vo, cbf) or the numpy harness with a Python
  callback (orca, the camera-fed ones; vectorised over the batch, so its
  per-robot cost falls with batch size);
* ``method only``: for the baselines, the time inside the method's own step
  (the whole loop for a compiled one; one pyrvo call per seen robot for orca).

The same for ``BASELINE`` (the commit before this work, ``git archive``), in a
process of its own: the "before" columns (``-`` for a method it lacks).

`none` in the harness is the harness's own cost. Each figure is the fastest of
three runs; they are wall-clock on a possibly shared machine: compare methods
within one run, not across runs.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from losavoid.experiments.baselines.harness import simulate_scenarios
from losavoid.experiments.overrides import build_scenario
from losavoid.experiments.suite import base_scenario, crossing_headings
from losavoid.methods import get_method, method_names

BASELINE = "e6e132d"  # before the method units, the one world step and the compiled harness
TRIALS = 16
REPEATS = 3
ENGINE_TILES = 32  # the engine runs each encounter this many times (same per-step work)


def scenarios(method: str) -> list:
    base = base_scenario(method)
    rng = np.random.default_rng(1)
    out = []
    for h in crossing_headings():
        for c in rng.uniform(-1.0, 1.0, TRIALS // 4):
            out.append(
                build_scenario(
                    base,
                    {
                        "obstacles.0.heading": h,
                        "obstacles.0.speed_ratio": 0.75,
                        "obstacles.0.collision_time": 12.0,
                        "obstacles.0.closest_approach": float(c),
                        "sensor.bearing_noise": math.radians(2.0),
                    },
                )
            )
    return out


def child() -> dict:
    """{method: [closed loop, method only (None in the engine)]} us per robot-step, here."""
    out = {}
    for m in method_names():
        scs = scenarios(m)
        entry = get_method(m)
        if entry.runs_in == "engine":  # enough work to hide the thread start-up
            scs = scs * ENGINE_TILES
        simulate_scenarios(scs[:2], record=False)  # warm-up: compile / import
        runs = []
        for _ in range(REPEATS):  # the fastest of a few: the least disturbed by other load
            timing: dict = {}
            simulate_scenarios(scs, seeds=3, record=False, timing=timing)
            runs.append(timing)
        timing = min(runs, key=lambda r: r["loop_seconds"])
        steps = timing["robot_steps"]
        only = 1e6 * timing["method_seconds"] / steps if entry.runs_in == "harness" else None
        out[m] = [1e6 * timing["loop_seconds"] / steps, only]
    return out


def _run_child(src) -> dict:
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(src)
    cmd = [sys.executable, __file__, "--child"]
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    if res.returncode:
        raise RuntimeError(f"child failed:\n{res.stderr}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    if sys.argv[1:] == ["--child"]:
        print(json.dumps(child()))
        return
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_sweep import baseline_src

    with tempfile.TemporaryDirectory() as tmp:
        base = baseline_src(Path(tmp), BASELINE)
        now = _run_child(None)
        before = _run_child(base) if base else {}

    def cell(x) -> str:
        return f"{x:10.3f}" if x is not None else f"{'-':>10s}"

    print("us per robot-step, fastest of 3; baseline " + BASELINE + " in its own process")
    print(
        f"{'method':10s} {'runs in':8s} {'closed loop':>10s} {'method':>10s}   "
        f"{'before: loop':>12s} {'method':>10s}"
    )
    for m, (loop, only) in now.items():
        b = before.get(m, [None, None])
        print(
            f"{m:10s} {get_method(m).runs_in:8s} {cell(loop)} {cell(only)}   "
            f"  {cell(b[0])} {cell(b[1])}",
            flush=True,
        )


if __name__ == "__main__":
    main()
