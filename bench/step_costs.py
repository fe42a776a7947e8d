"""Nanoseconds per scenario-step, engine vs roof kernel, by how much of the run avoidance is on.

    python bench/step_costs.py [B]

The standard encounter (bench_engine.STANDARD) with the detection radius set
so that avoidance is never on, on for about half of the run (the standard
case), or always on, with and without bearing noise: where the engine's time
goes, next to the roof kernel's, in one process. Not run by ``make bench``.
"""

from __future__ import annotations

import copy
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_engine import STANDARD, STEPS
from losavoid.scenario import Scenario
from losavoid.sim.engine import Batch, simulate_batch
from roof_kernel import roof_inputs, roof_kernel

CASES = (
    ("never on", 0.01, 0.02),
    ("standard", 2.0, 0.02),
    ("always on", 100.0, 0.02),
    ("always on, no noise", 100.0, 0.0),
)


def _best(run, reps: int = 3) -> float:
    best = float("inf")
    for _ in range(reps):
        t = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - t)
    return best


def main(b: int = 50_000) -> None:
    print(f"B = {b:,}, {STEPS} steps; ns per scenario-step (wall time / (B * steps))")
    print(f"{'case':22s} {'engine':>8s} {'roof':>8s}  engine/roof speed")
    for label, radius, sigma in CASES:
        s = copy.deepcopy(STANDARD)
        s["avoidance"]["detection_radius"] = radius
        s["sensor"]["bearing_noise"] = sigma
        batch = Batch.tile(Scenario.model_validate(s), b)
        keys = np.arange(b, dtype=np.uint64)
        args = roof_inputs(s, b)
        simulate_batch(batch.subset(np.arange(10)), keys[:10])
        roof_kernel(*roof_inputs(s, 10))
        te = _best(lambda: simulate_batch(batch, keys))  # noqa: B023
        tr = _best(lambda: roof_kernel(*args))  # noqa: B023
        per = 1e9 / (b * STEPS)
        print(f"{label:22s} {te * per:8.1f} {tr * per:8.1f}  {tr / te:8.0%}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 50_000)
