"""Batched engine throughput and memory, against a roof kernel and pyrvo, in one run.

    python bench/bench_engine.py            (make bench runs it with the others)
    python bench/bench_engine.py --quick    (smaller sizes, for a smoke test)

The figure that counts: scenario-steps per second for the standard encounter
(one robot on ``path: none``, one obstacle at constant velocity, ``range``
trigger, bearing noise on, dt = 0.01 s, 2000 steps), at B = 1, 1e3, 1e5, 1e6
trials per batch. Each size runs in a fresh subprocess, so its peak memory
(``ru_maxrss``) is its own. The roof is ``bench/roof_kernel.py``: the same
closed loop as one minimal fused numba kernel, measured in the same run; the
engine is reported as a fraction of it. When pyrvo is installed (``pip
install -e .[bench]``), pyrvo's ORCA (RVO2, C++) agent-steps/s for 1000 agents
is printed as a reference. Last, the sweep machinery end to end
(``losavoid.experiments.sweep``, local processes) on the example sweep file.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
STEPS = 2000

STANDARD = {
    "name": "standard-encounter",
    "duration": STEPS * 0.01,
    "dt": 0.01,
    "robot": {
        "start": {"x": 0.0, "y": 0.0, "heading": 0.0},
        "speed": 0.5,
        "speed_limits": [0.0, 0.7],
        "turn_rate_limit": 2.0,
    },
    "path": {"kind": "none"},
    "avoidance": {"gain": 1.5, "trigger": "range", "detection_radius": 2.0},
    "safety_distance": 0.3,
    # crosses the robot's course from the left: both would reach (5, 0) at t = 10 s
    "obstacles": [{"start": {"x": 5.0, "y": 2.5}, "velocity": {"x": 0.0, "y": -0.25}}],
    "sensor": {"bearing_noise": 0.02},
}


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


# ----------------------------------------------------------------------------- children


def _engine_runner(n: int, scenario: dict | None = None):
    import numpy as np

    from losavoid.scenario import Scenario
    from losavoid.sim.engine import Batch, simulate_batch

    batch = Batch.tile(Scenario.model_validate(scenario or STANDARD), n)
    keys = np.arange(n, dtype=np.uint64)

    def run(steps: int):
        batch.run["steps"][:] = steps
        res = simulate_batch(batch, keys, record=False)
        return res.metrics["min_distance"]

    return run


def _path_runner(n: int):
    """The engine on thesis case 4 (line path, PI follower, range_ahead), noise on, 2000 steps."""
    from losavoid.scenario import load_scenario

    sc = load_scenario("thesis-4").model_dump(mode="json")
    sc["sensor"]["bearing_noise"] = STANDARD["sensor"]["bearing_noise"]
    sc["duration"] = STEPS * sc["dt"]
    return _engine_runner(n, sc)


def _roof_runner(n: int):
    sys.path.insert(0, str(HERE))
    from roof_kernel import roof_inputs, roof_kernel

    args = list(roof_inputs(STANDARD, n))

    def run(steps: int):
        args[13] = steps
        return roof_kernel(*args)

    return run


def child(which: str, n: int, budget: float) -> dict:
    """Measure one (kernel, B) pair in this fresh process; returns a JSON-able dict."""
    import numba

    make = {"engine": _engine_runner, "path": _path_runner, "roof": _roof_runner}[which]
    # compile (or load the cache) and estimate the speed on a small batch
    pilot_n = min(n, 20_000)
    pilot = make(pilot_n)
    pilot(10)
    t = time.perf_counter()
    pilot(200)
    pilot_rate = pilot_n * 200 / (time.perf_counter() - t)
    del pilot
    run = make(n)
    steps = STEPS
    if n * STEPS / pilot_rate > budget:  # too slow for the budget at full length: shorten
        steps = max(50, int(budget * pilot_rate / n))
    run(10)
    reps, elapsed, best = 0, 0.0, float("inf")
    while reps < 1 or (elapsed < 1.0 and reps < 200):
        t = time.perf_counter()
        dmin = run(steps)
        dt = time.perf_counter() - t
        best = min(best, dt)
        elapsed += dt
        reps += 1
    return {
        "which": which,
        "B": n,
        "steps": steps,
        "reps": reps,
        "seconds": best,
        "steps_per_s": n * steps / best,
        "peak_mb": _peak_mb(),
        "threads": numba.get_num_threads(),
        "layer": numba.threading_layer(),
        "dmin_mean": float(dmin.mean()),
    }


def run_child(which: str, n: int, budget: float) -> dict:
    out = subprocess.run(
        [sys.executable, __file__, "--child", which, str(n), "--budget", str(budget)],
        capture_output=True,
        text=True,
        check=False,
    )
    if out.returncode:
        raise RuntimeError(f"{which} B={n} failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


# ----------------------------------------------------------------------------- references


def pyrvo_orca(n_agents: int = 1000, steps: int = 200) -> dict | None:
    """RVO2's ORCA through pyrvo: n agents on a circle swapping to antipodes, agent-steps/s."""
    try:
        import pyrvo
    except ImportError:
        return None
    import math

    sim = pyrvo.RVOSimulator()
    sim.set_time_step(0.25)
    # neighbor_dist, max_neighbors, time_horizon, time_horizon_obst, radius, max_speed
    sim.set_agent_defaults(15.0, 10, 10.0, 10.0, 1.5, 2.0)
    radius = 200.0
    goals = []
    for i in range(n_agents):
        a = 2.0 * math.pi * i / n_agents
        p = (radius * math.cos(a), radius * math.sin(a))
        sim.add_agent(p)
        goals.append((-p[0], -p[1]))
    for i, (gx, gy) in enumerate(goals):
        p = sim.get_agent_position(i)
        dx, dy = gx - p.x, gy - p.y
        norm = math.hypot(dx, dy) or 1.0
        sim.set_agent_pref_velocity(i, (2.0 * dx / norm, 2.0 * dy / norm))
    sim.do_step()
    t = time.perf_counter()
    for _ in range(steps):
        sim.do_step()
    dt = time.perf_counter() - t
    return {"agents": n_agents, "steps": steps, "agent_steps_per_s": n_agents * steps / dt}


def sweep_throughput(processes: int) -> dict:
    """The example sweep end to end through run_sweep (local processes), trials/s."""
    import tempfile

    from losavoid.experiments.sweep import load_plan, run_sweep

    plan = load_plan(ROOT / "examples" / "sweep-speed-gain.yaml")
    steps = round(plan.spec.fixed.get("duration", 0) / 0.01)
    with tempfile.TemporaryDirectory() as tmp:
        res = run_sweep(plan, Path(tmp) / "r.parquet", processes=processes)
    return {
        "trials": res.n_trials,
        "seconds": res.seconds,
        "trials_per_s": res.trials_per_second,
        "steps_per_s": res.trials_per_second * steps,
        "processes": processes,
    }


# ----------------------------------------------------------------------------- main


def _fmt_rate(r: float) -> str:
    return f"{r / 1e6:9.2f} M/s"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", nargs=2, metavar=("KERNEL", "B"), help=argparse.SUPPRESS)
    ap.add_argument("--budget", type=float, default=90.0, help="max seconds for one timed run")
    ap.add_argument("--quick", action="store_true", help="sizes 1, 1e3, 1e4 only")
    ap.add_argument("--no-sweep", action="store_true", help="skip the sweep end-to-end line")
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.child[0], int(args.child[1]), args.budget)))
        return

    sizes = (1, 1_000, 10_000) if args.quick else (1, 1_000, 100_000, 1_000_000)
    s = STANDARD
    print(
        "standard encounter: 1 robot (path none), 1 obstacle at constant velocity, range trigger,"
        f" bearing noise {s['sensor']['bearing_noise']} rad, dt {s['dt']} s, {STEPS} steps"
    )
    rows = []
    for n in sizes:
        eng = run_child("engine", n, args.budget)
        roof = run_child("roof", n, args.budget)
        rows.append((n, eng, roof))
    e0 = rows[0][1]
    print(f"numba {e0['threads']} threads ({e0['layer']} layer), {os.cpu_count()} cores; each size")
    print("in a fresh process; peak = that process's max RSS (Python + numba + the batch)\n")
    print(f"{'B':>9} | {'engine':>13} {'peak MB':>8} | {'roof':>13} {'peak MB':>8} | engine/roof")
    for n, eng, roof in rows:
        note = "" if eng["steps"] == STEPS else f"  (engine timed on {eng['steps']} steps)"
        print(
            f"{n:>9,} | {_fmt_rate(eng['steps_per_s']):>13} {eng['peak_mb']:8.0f} | "
            f"{_fmt_rate(roof['steps_per_s']):>13} {roof['peak_mb']:8.0f} | "
            f"{eng['steps_per_s'] / roof['steps_per_s']:10.1%}{note}"
        )
    ref = next((r for r in rows if r[0] == 100_000), rows[-1])
    n, eng, roof = ref
    frac = eng["steps_per_s"] / roof["steps_per_s"]
    print(
        f"\nengine at B = {n:,}: {eng['steps_per_s'] / 1e6:.1f} M scenario-steps/s = {frac:.0%} "
        f"of the roof kernel ({roof['steps_per_s'] / 1e6:.1f} M/s); aim >= 50 M/s and >= 50 %"
    )
    path = run_child("path", n, args.budget)
    print(
        f"path following (thesis-4: line, PI follower, range_ahead, same noise and length) at "
        f"B = {n:,}: {path['steps_per_s'] / 1e6:.1f} M scenario-steps/s"
    )
    big = rows[-1]
    print(f"peak memory at B = {big[0]:,}: engine {big[1]['peak_mb']:.0f} MB (aim < 1024 MB)")
    # both kernels must compute the same loop: their mean minimum distance agrees roughly
    print(
        f"check: mean min distance at B = {n:,}: engine {eng['dmin_mean']:.3f} m, "
        f"roof {roof['dmin_mean']:.3f} m"
    )

    orca = pyrvo_orca()
    if orca is None:
        print("pyrvo not installed (pip install -e '.[bench]'): ORCA reference line skipped")
    else:
        print(
            f"reference: pyrvo ORCA (RVO2 C++), {orca['agents']} agents, {orca['steps']} steps: "
            f"{orca['agent_steps_per_s'] / 1e6:.2f} M agent-steps/s"
        )
    if not args.no_sweep:
        sw = sweep_throughput(os.cpu_count() or 1)
        print(
            f"sweep end to end (examples/sweep-speed-gain.yaml, {sw['trials']:,} trials, "
            f"{sw['processes']} processes): {sw['trials_per_s']:,.0f} trials/s = "
            f"{sw['steps_per_s'] / 1e6:.1f} M scenario-steps/s in {sw['seconds']:.1f} s"
        )


if __name__ == "__main__":
    main()
