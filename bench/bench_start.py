"""How fast ``losavoid run thesis-2`` starts: cold and warm, whole and by stage, against e6e132d.

    python bench/bench_start.py            (make bench runs it with the others)

1. ``losavoid run thesis-2 --out DIR`` as a user runs it (a fresh process,
   figure and files included), wall seconds, median of 3, interleaved:
   *warm* (numba's cache filled by an earlier run) and *cold* (an empty numba
   cache and kernel directory, ``NUMBA_CACHE_DIR`` and ``LOSAVOID_KERNEL_DIR``
   pointed at a new folder each time). Goals: warm <= 3 s, cold <= 2 x warm.
2. The same run's stages in one fresh, warm process (perf_counter, median of 3
   processes): Python start-up to the CLI's imports, loading the scenario, the
   kernel (numba's cache load), the simulation, the run's other imports
   (matplotlib, the trajectory writer), the figure (drawing and PNG), the files.
3. Both for this tree and for ``BASELINE`` (the commit before the method units
   and the one world step, exported with ``git archive``), interleaved, when git
   has it.

The machine may be shared: wall seconds under load move; compare within a run.
"""

from __future__ import annotations

import json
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
CASE = "thesis-2"
ROUNDS = 3


def child_stages(out: str) -> dict:
    """The stages of ``losavoid run CASE --out out`` in this process, seconds each."""
    t0 = time.perf_counter()
    import losavoid.cli.app
    from losavoid.scenario import load_scenario

    t1 = time.perf_counter()
    sc = load_scenario(CASE)
    t2 = time.perf_counter()
    from losavoid.runs import run_scenario, save_run

    run_scenario(sc.model_copy(update={"duration": 2 * sc.dt}))
    t3 = time.perf_counter()  # the kernel loaded (a run of one step)
    result = run_scenario(sc)
    t4 = time.perf_counter()
    import matplotlib.pyplot

    import losavoid.io.trajectory
    import losavoid.viz.plots  # noqa: F401

    t5 = time.perf_counter()
    from losavoid.viz.plots import plot_run

    fig = plot_run(result.trajectory, result.scenario, result.summary)
    import io

    fig.savefig(io.BytesIO(), format="png", dpi=150)
    matplotlib.pyplot.close(fig)
    t6 = time.perf_counter()
    save_run(result, Path(out))
    t7 = time.perf_counter()
    return {
        "imports (CLI)": t1 - t0,
        "scenario": t2 - t1,
        "kernel (cache load)": t3 - t2,
        "simulation": t4 - t3,
        "imports (figure, files)": t5 - t4,
        "figure (draw + PNG)": t6 - t5,
        "files (all, figure again)": t7 - t6,
    }


def _env(src: Path | None, cache: Path | None) -> dict:
    env = dict(os.environ, MPLBACKEND="Agg")
    if src is not None:
        env["PYTHONPATH"] = str(src)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
        env["LOSAVOID_KERNEL_DIR"] = str(cache / "kernels")
    return env


def run_command(out: Path, src: Path | None, cache: Path | None) -> float:
    """Wall seconds of ``python -m losavoid run CASE --out out`` in a fresh process."""
    cmd = [sys.executable, "-m", "losavoid", "run", CASE, "--out", str(out)]
    t = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, env=_env(src, cache), check=False)
    wall = time.perf_counter() - t
    if res.returncode:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr}{res.stdout}")
    return wall


def run_stages(out: Path, src: Path | None) -> dict:
    cmd = [sys.executable, __file__, "--child", str(out)]
    t = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, env=_env(src, None), check=False)
    wall = time.perf_counter() - t
    if res.returncode:
        raise RuntimeError(f"stages failed:\n{res.stderr}")
    got = json.loads(res.stdout.strip().splitlines()[-1])
    got["python start, exit (the rest)"] = wall - sum(got.values())
    return got


def main() -> None:
    if len(sys.argv) == 3 and sys.argv[1] == "--child":
        print(json.dumps(child_stages(sys.argv[2])))
        return
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        base = baseline_src(tmp, BASELINE)
        trees = {"this tree": None} | ({f"baseline {BASELINE}": base} if base else {})
        out = tmp / "run"
        for src in trees.values():  # fill each tree's warm cache first
            run_command(out, src, None)
        warm = {name: [] for name in trees}
        cold = {name: [] for name in trees}
        stages = {name: [] for name in trees}
        for r in range(ROUNDS):
            for name, src in trees.items():
                warm[name].append(run_command(out, src, None))
                cold[name].append(run_command(out, src, tmp / f"cache-{name[:4]}-{r}"))
                stages[name].append(run_stages(out, src))
                print(
                    f"   round {r + 1}, {name}: warm {warm[name][-1]:.2f} s, "
                    f"cold {cold[name][-1]:.2f} s",
                    flush=True,
                )
        print(
            f"\n1. losavoid run {CASE} (figure and files), wall s, median of {ROUNDS}, "
            "a fresh process each, interleaved"
        )
        print(f"   {'tree':22s} {'warm':>6s} {'cold':>6s} {'cold/warm':>9s}")
        for name in trees:
            w, c = statistics.median(warm[name]), statistics.median(cold[name])
            print(f"   {name:22s} {w:6.2f} {c:6.2f} {c / w:9.2f}")
        print("   goals: warm <= 3 s, cold <= 2 x warm")
        print(f"\n2. stages of a warm run, s (median of {ROUNDS} processes)")
        names = list(trees)
        print(f"   {'stage':32s}" + "".join(f" {n:>22s}" for n in names))
        for stage in stages[names[0]][0]:
            cells = "".join(
                f" {statistics.median(s[stage] for s in stages[n]):22.3f}" for n in names
            )
            print(f"   {stage:32s}{cells}")


if __name__ == "__main__":
    main()
