"""Two sweeps with different seeds started 1.5 s apart on one --out, repeated.

Every round must end with the result file equal to one complete, uninterrupted run
(of seed 1 or of seed 2), and a process that exits 0 must have written a file that is
its own: either nothing ran over it afterwards and the file is its result, or the other
process exited 0 after it (a whole result replacing a whole result). The reference
results are computed first, one sweep at a time.

    .venv/bin/python bench/bench_concurrent_sweeps.py [ROUNDS]     # default 20
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

SCENARIO = """name: tiny
duration: 3.0
dt: 0.01
robot: {start: {x: 0.0, y: 0.0, heading: 0.0}, speed: 0.5}
path: {kind: line, start: {x: 0.0, y: 0.0}, heading: 0.0}
avoidance: {gain: 1.5, detection_radius: 1.0}
obstacles:
  - {start: {x: 1.0, y: 0.05}}
"""

SWEEP = """name: race
base: tiny.yaml
fixed: {duration: 20.0}
axes:
  avoidance.gain: {values: [1.0, 2.0]}
  obstacles.0.heading: {uniform: {low: -3.14, high: 3.14}}
trials: 400
seed: SEED
chunk_size: 40
"""

OFFSET = 1.5  # s between the two starts
EXIT_CODES: list[tuple[int, int]] = []  # per round: (seed 1's, seed 2's)


def _cmd(spec: Path, out: Path) -> list[str]:
    return [
        sys.executable,
        "-m",
        "losavoid.cli.app",
        "sweep",
        str(spec),
        "--out",
        str(out),
        "--processes",
        "1",
        "--no-progress",
    ]


def _specs(d: Path) -> dict[int, Path]:
    (d / "tiny.yaml").write_text(SCENARIO)
    specs = {}
    for seed in (1, 2):
        specs[seed] = d / f"race{seed}.yaml"
        specs[seed].write_text(SWEEP.replace("SEED", str(seed)))
    return specs


def references(d: Path) -> dict[int, pd.DataFrame]:
    """Each seed's result, from one sweep running alone."""
    from losavoid.experiments.sweep import run_sweep

    refs = {}
    for seed, spec in _specs(d).items():
        out = d / f"ref{seed}.parquet"
        run_sweep(spec, out, processes=1)
        refs[seed] = pd.read_parquet(out)
    return refs


def one_round(d: Path, refs: dict[int, pd.DataFrame], rep: int) -> str | None:
    """None when the round ended safely, else what went wrong."""
    specs = _specs(d)
    out = d / f"race-{rep}.parquet"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    procs, ended = {}, {}
    for i, seed in enumerate((1, 2)):
        if i:
            time.sleep(OFFSET)
        procs[seed] = subprocess.Popen(
            _cmd(specs[seed], out),
            cwd=d,
            env=env,
            text=True,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
    while len(ended) < 2:
        for seed, p in procs.items():
            if seed not in ended and p.poll() is not None:
                ended[seed] = time.perf_counter()
        time.sleep(0.05)
    results = {seed: (p.returncode, *p.communicate()) for seed, p in procs.items()}
    EXIT_CODES.append(tuple(results[s][0] for s in (1, 2)))
    for seed, (rc, _o, err) in results.items():
        if "Traceback" in err:
            return f"seed {seed}: traceback: {err.strip().splitlines()[-1][:120]}"
        if rc not in (0, 2):
            return f"seed {seed}: exit {rc}"
    if not out.is_file():
        return f"no result file (exit codes {[r[0] for r in results.values()]})"
    got = pd.read_parquet(out)
    owner = next((s for s, ref in refs.items() if got.equals(ref)), None)
    if owner is None:
        mixed = {
            s: int((got.reset_index(drop=True) == ref).all(axis=1).sum())
            for s, ref in refs.items()
            if len(ref) == len(got)
        }
        return f"the file is no complete run (rows matching each seed: {mixed})"
    for seed, (rc, _o, _e) in results.items():
        if rc != 0 or seed == owner:
            continue
        other = 3 - seed
        if not (results[other][0] == 0 and ended[other] > ended[seed]):
            return f"seed {seed} exited 0 but the file is seed {owner}'s"
    if all(r[0] != 0 for r in results.values()):
        return "both refused"
    return None


def main(rounds: int) -> int:
    with tempfile.TemporaryDirectory(prefix="race-") as tmp:
        d = Path(tmp)
        refs = references(d)
        bad = 0
        t0 = time.perf_counter()
        for rep in range(rounds):
            why = one_round(d, refs, rep)
            bad += why is not None
            codes = EXIT_CODES[-1] if len(EXIT_CODES) > rep else None
            status = "ok" if why is None else "FAIL: " + why
            print(f"round {rep + 1}: {status} (exit codes {codes})", flush=True)
        refused = sum(2 in codes for codes in EXIT_CODES)
        print(
            f"{rounds - bad} of {rounds} rounds safe ({time.perf_counter() - t0:.0f} s); "
            f"in {refused} the second sweep was refused while the first ran, in "
            f"{sum(codes == (0, 0) for codes in EXIT_CODES)} both wrote a whole file in turn"
        )
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]) if len(sys.argv) > 1 else 20))
