"""A user's sweep end to end against the roof kernel, trial set-up, step costs, peak memory.

    python bench/bench_sweep.py            (make bench runs it with the others)
    python bench/bench_sweep.py --quick    (or LOSAVOID_BENCH_QUICK=1: small sizes, ~2 min)

1. ``losavoid sweep bench/sweep-standard-encounter.yaml`` (the standard
   encounter: hold course at 1 m/s, one constant-velocity obstacle on a
   collision course from a random direction, range trigger R = 2 m, k = 1.5,
   bearing noise 0.035 rad, dt = 0.01 s, 2000 steps), N = 200,000 trials, end
   to end as a user runs it (a fresh process: start-up, planning, chunks,
   Parquet), against ``bench/roof_kernel.py`` on the same encounter and N, also
   a fresh process; interleaved, 3 rounds, medians. Beside them the engine's
   kernel alone (``simulate_batch`` on the same N trials, in one process).
2. Per-trial set-up of that sweep's chunks: one validated scenario per trial
   (the way before the columnar set-up, still the fallback) against the
   columnar set-up, in one process.
3. ns per scenario-step with avoidance never on / on for the standard share /
   always on, engine against roof, for this tree and for the baseline commit
   (``BASELINE``, exported with ``git archive``), interleaved.
4. Peak memory (max RSS) of a batch of B = 1e6 standard encounters, this tree
   and the baseline, each in a fresh process.

The machine may be shared: figures measured under load move; the ratios are
taken within one run, interleaved.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SWEEP = HERE / "sweep-standard-encounter.yaml"
BASELINE = "e6e132d"  # the engine before the method units and the one world step (issue 18)
RECORDED_SWEEP_ROOF = 0.61  # sweep / roof at BASELINE, as this bench printed it then
STEPS = 2000


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def _standard_scenario() -> dict:
    import yaml

    return yaml.safe_load((HERE / "standard-encounter.yaml").read_text())


# ----------------------------------------------------------------------------- children


def child_roof(n: int) -> dict:
    """The roof kernel on n standard encounters (headings drawn uniformly), this process."""
    import math

    import numpy as np

    sys.path.insert(0, str(HERE))
    from roof_kernel import roof_kernel

    s = _standard_scenario()
    t_meet, v_o, v = 10.0, 0.5, s["robot"]["speed"]
    heading = np.random.default_rng(1).uniform(-math.pi, math.pi, n)
    ovx, ovy = v_o * np.cos(heading), v_o * np.sin(heading)
    full = lambda x: np.full(n, float(x))  # noqa: E731
    args = (
        full(0.0),
        full(0.0),
        full(0.0),
        full(v),
        full(s["avoidance"]["gain"]),
        full(s["robot"]["turn_rate_limit"]),
        full(s["avoidance"]["detection_radius"]),
        v * t_meet - ovx * t_meet,
        -ovy * t_meet,
        ovx,
        ovy,
        full(s["sensor"]["bearing_noise"]),
        float(s["dt"]),
        STEPS,
        np.arange(n, dtype=np.uint64),
    )
    t = time.perf_counter()
    dmin = roof_kernel(*args)
    return {"kernel_s": time.perf_counter() - t, "dmin_mean": float(dmin.mean())}


def child_kernel(n: int) -> dict:
    """The engine's kernel alone on the sweep's first n trials (set up as the sweep does)."""
    import numpy as np

    from losavoid.experiments import compute
    from losavoid.experiments.trials import load_plan, trial_columns, trial_seeding
    from losavoid.sim.engine import simulate_batch

    plan = load_plan(SWEEP)
    trials = np.arange(n)
    keys, gens = trial_seeding(plan.spec.seed, trials)
    batch = compute._columnar(plan, trial_columns(plan, trials, gens), n, 0)
    simulate_batch(batch.subset(np.arange(2)), keys[:2])  # compile or load the cache
    t = time.perf_counter()
    res = simulate_batch(batch, keys)
    return {
        "kernel_s": time.perf_counter() - t,
        "dmin_mean": float(res.metrics["min_distance"].mean()),
    }


def child_setup(n: int) -> dict:
    """Per-trial set-up (us) of the sweep's chunk of n trials: per-trial scenarios vs columns."""
    import numpy as np

    from losavoid.experiments import compute
    from losavoid.experiments.trials import load_plan, trial_columns, trial_seeding

    plan = load_plan(SWEEP)
    trials = np.arange(n, 2 * n)
    out = {"per_trial": [], "columnar": []}
    for _ in range(3):
        t0 = time.perf_counter()
        _, gens = trial_seeding(plan.spec.seed, trials)
        cols = trial_columns(plan, trials, gens)
        t1 = time.perf_counter()
        compute._columnar(plan, cols, n, int(trials[0]))
        t2 = time.perf_counter()
        compute._per_trial_batch(plan, cols, trials)
        t3 = time.perf_counter()
        out["columnar"].append((t2 - t0) / n * 1e6)
        out["per_trial"].append(((t1 - t0) + (t3 - t2)) / n * 1e6)
    return {k: min(v) for k, v in out.items()}


def _tiled(n: int, radius: float, sigma: float):
    import numpy as np

    from losavoid.scenario import Scenario
    from losavoid.sim.engine import Batch

    s = _standard_scenario()
    s["avoidance"]["detection_radius"] = radius
    s["sensor"]["bearing_noise"] = sigma
    return s, Batch.tile(Scenario.model_validate(s), n), np.arange(n, dtype=np.uint64)


STEP_CASES = (("never on", 0.01, 0.035), ("standard", 2.0, 0.035), ("always on", 100.0, 0.035))


def child_steps(n: int) -> dict:
    """CPU-ns per scenario-step, engine and roof, for STEP_CASES (the standard encounter)."""
    from losavoid.sim.engine import simulate_batch

    sys.path.insert(0, str(HERE))
    from roof_kernel import roof_inputs, roof_kernel

    out = {}
    for label, radius, sigma in STEP_CASES:
        s, batch, keys = _tiled(n, radius, sigma)
        args = roof_inputs(s, n)
        simulate_batch(batch.subset([0, 1]), keys[:2])
        roof_kernel(*roof_inputs(s, 2))
        runs = {
            "engine": lambda b=batch, k=keys: simulate_batch(b, k),
            "roof": lambda a=args: roof_kernel(*a),
        }
        best = dict.fromkeys(runs, float("inf"))
        for _ in range(3):  # interleaved, best of 3; CPU time of all threads: steadier under load
            for name, run in runs.items():
                t = time.process_time()
                run()
                best[name] = min(best[name], time.process_time() - t)
        per = 1e9 / (n * STEPS)
        out[label] = {"engine_ns": best["engine"] * per, "roof_ns": best["roof"] * per}
    return out


def child_memory(n: int) -> dict:
    """Peak RSS (MB) of simulating a batch of n standard encounters (metrics only)."""
    from losavoid.sim.engine import simulate_batch

    _, batch, keys = _tiled(n, 2.0, 0.035)
    batch.steps[:] = 50  # memory does not depend on the number of steps
    simulate_batch(batch, keys)
    return {"peak_mb": _peak_mb()}


CHILDREN = {
    "roof": child_roof,
    "kernel": child_kernel,
    "setup": child_setup,
    "steps": child_steps,
    "memory": child_memory,
}

# ----------------------------------------------------------------------------- parent


def run_child(which: str, n: int, src: Path | None = None) -> tuple[dict, float]:
    """Run a child in a fresh process (``src``: another tree's ``src``); (result, wall s)."""
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(src)
    t = time.perf_counter()
    out = subprocess.run(
        [sys.executable, __file__, "--child", which, str(n)],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    wall = time.perf_counter() - t
    if out.returncode:
        raise RuntimeError(f"{which} n={n} failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1]), wall


def run_sweep_command(n: int, folder: Path) -> float:
    """``losavoid sweep`` of the standard encounter, n trials: wall seconds, process start in."""
    import yaml

    spec = yaml.safe_load(SWEEP.read_text())
    spec["base"] = str(HERE / spec["base"])
    spec["trials"] = n
    spec["chunk_size"] = min(spec["chunk_size"], max(1, n // 4))
    path = folder / "sweep.yaml"
    path.write_text(yaml.safe_dump(spec))
    out = folder / "standard.parquet"
    exe = Path(sys.executable).with_name("losavoid")
    t = time.perf_counter()
    res = subprocess.run(
        [str(exe), "sweep", str(path), "--out", str(out), "--no-progress"],
        capture_output=True,
        text=True,
        check=False,
    )
    wall = time.perf_counter() - t
    if res.returncode:
        raise RuntimeError(f"losavoid sweep failed:\n{res.stderr}{res.stdout}")
    for p in folder.glob("standard*"):
        if p.is_file():
            p.unlink()
    return wall


def baseline_src(folder: Path, commit: str = BASELINE) -> Path | None:
    """``commit``'s ``src`` tree, exported with git archive into ``folder`` (None without git).

    The other benchmarks' "before" figures use it too.
    """
    target = folder / "baseline"
    try:
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", commit, "src"], capture_output=True, check=True
        ).stdout
        target.mkdir()
        subprocess.run(["tar", "-x", "-C", str(target)], input=archive, check=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    return target / "src"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", nargs=2, metavar=("WHAT", "N"), help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="small sizes (or LOSAVOID_BENCH_QUICK=1)")
    args = ap.parse_args()
    if args.child:
        print(json.dumps(CHILDREN[args.child[0]](int(args.child[1]))))
        return
    quick = args.quick or os.environ.get("LOSAVOID_BENCH_QUICK") == "1"
    n_sweep = 20_000 if quick else 200_000
    n_steps = 5_000 if quick else 50_000
    n_setup = 2_000 if quick else 10_000
    n_mem = 100_000 if quick else 1_000_000
    if quick:
        print("quick sizes (LOSAVOID_BENCH_QUICK / --quick): figures are indicative only")

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        base = baseline_src(tmp)
        # 1. the sweep end to end vs the roof, interleaved
        print(
            f"\n1. losavoid sweep {SWEEP.relative_to(ROOT)}: {n_sweep:,} trials x {STEPS} steps, "
            "end to end (process start included), 3 rounds interleaved, medians"
        )
        run_child("roof", 100)  # compile or load both caches outside the timing
        run_child("kernel", 100)
        sweep_s, roof_s, roof_k, kernel_s = [], [], [], []
        for _ in range(3):
            sweep_s.append(run_sweep_command(n_sweep, tmp))
            roof, wall = run_child("roof", n_sweep)
            roof_s.append(wall)
            roof_k.append(roof["kernel_s"])
            kernel_s.append(run_child("kernel", n_sweep)[0]["kernel_s"])
        steps = n_sweep * STEPS

        def rate(seconds: list[float]) -> float:
            return steps / statistics.median(seconds)

        sw, rf = rate(sweep_s), rate(roof_s)
        print(f"   losavoid sweep, end to end : {sw / 1e6:7.1f} M scenario-steps/s")
        print(f"   roof process, end to end   : {rf / 1e6:7.1f} M scenario-steps/s")
        print(
            f"   sweep / roof = {sw / rf:.2f} (target >= 0.5; before, at {BASELINE}: "
            f"{RECORDED_SWEEP_ROOF:.2f}, recorded, not re-measured here)"
        )
        ek, rk = rate(kernel_s), rate(roof_k)
        print(
            f"   kernels alone: engine {ek / 1e6:.1f}, roof {rk / 1e6:.1f} M scenario-steps/s "
            f"(engine / roof = {ek / rk:.2f})"
        )

        # 2. per-trial set-up
        setup, _ = run_child("setup", n_setup)
        print(
            f"\n2. per-trial set-up of the sweep's chunks ({n_setup:,} trials, best of 3): "
            f"one scenario per trial {setup['per_trial']:.1f} us, "
            f"columnar {setup['columnar']:.1f} us"
        )

        # 3. step costs, this tree and the baseline
        print(
            f"\n3. CPU-ns per scenario-step (all threads' CPU time / (B steps); B = {n_steps:,}, "
            f"{STEPS} steps, best of 3, interleaved)"
        )
        now, _ = run_child("steps", n_steps)
        before = run_child("steps", n_steps, base)[0] if base else None
        head = f"   {'case':10s} {'engine':>8s} {'roof':>6s}"
        print(head + (f"   baseline {BASELINE}: {'engine':>6s} {'roof':>6s}" if before else ""))
        for label, *_ in STEP_CASES:
            e, r = now[label]["engine_ns"], now[label]["roof_ns"]
            line = f"   {label:10s} {e:8.1f} {r:6.1f}"
            if before:
                b = before[label]
                line += f"   {'':>{len(BASELINE) + 10}s} {b['engine_ns']:6.1f} {b['roof_ns']:6.1f}"
            print(line)
        if not before:
            print(f"   (baseline {BASELINE} not available: no git)")

        # 4. peak memory
        mem, _ = run_child("memory", n_mem)
        line = f"\n4. peak memory at B = {n_mem:,}: {mem['peak_mb']:.0f} MB"
        if base:
            old, _ = run_child("memory", n_mem, base)
            line += f" (baseline {BASELINE}: {old['peak_mb']:.0f} MB)"
        print(line)


if __name__ == "__main__":
    main()
