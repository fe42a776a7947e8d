"""Per-step compute cost of every avoidance method, side by side in one run.

The same encounters for every method (the standard suite's crossings at
speed ratio 0.75, 2 deg bearing noise, 4 per crossing type); the engine runs
them 32 times over (its parallel loop needs that much work to hide its
thread start-up). Each method is run once to warm up (compile, imports),
then timed. Two figures per method, in
microseconds per robot-step:

* ``closed loop``: the whole step (sensing, follower, method, limits, motion,
  metrics; not the packing of the scenarios into arrays) divided by
  robot-steps: the compiled engine for the LOS methods, the numpy harness for
  the baselines (its loop is vectorised over the batch, so its per-robot cost
  falls with batch size);
* ``method only``: for the baselines, the time inside the method's own step
  (numpy for vo, cbf, apf; one pyrvo call per seen robot for orca).

`none` in the harness is the harness's own cost. Each figure is the fastest of
three runs; they are wall-clock on a possibly shared machine: compare methods
within one run, not across runs.
"""

from __future__ import annotations

import math

import numpy as np

from losavoid.experiments.baselines.harness import simulate_scenarios
from losavoid.experiments.overrides import build_scenario
from losavoid.experiments.suite import base_scenario, crossing_headings
from losavoid.methods import get_method, method_names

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


def main() -> None:
    print(
        f"{'method':10s} {'runs in':8s} {'closed loop us/step':>20s} {'method only us/step':>20s}"
    )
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
        wall = timing["loop_seconds"]
        steps = timing["robot_steps"]
        method_only = (
            f"{1e6 * timing['method_seconds'] / steps:20.3f}" if entry.runs_in == "harness" else
            f"{'-':>20s}"
        )  # fmt: skip
        print(f"{m:10s} {entry.runs_in:8s} {1e6 * wall / steps:20.3f} {method_only}", flush=True)


if __name__ == "__main__":
    main()
