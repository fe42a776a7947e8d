"""Hostile-tester cases for the reliability classes, run through the CLI.

Classes: 1 hostile input files, 2 sizes, 3 non-finite physics, 4 outputs, 5 sweep resume and
signals; 6 the command link (reflection, two robots, reboot), 7 the counter's wrap, 8 stale
poses, 9 certify from scenarios, 10 non-finite options, 11 the rig under signals and sharing,
12 bad paths and values (6-12 in bench/hostile_robot.py).

Each case is run in a subprocess (memory capped with RLIMIT_AS, wall time capped) and
passes when the tool fails safe: a bad input gives exit code 2 with one error line and
no traceback, quickly; an output is never a mix of two runs; a resumed sweep never
assembles a wrong chunk. Prints one line per case and a table per class.

    .venv/bin/python bench/hostile.py            # all classes
    .venv/bin/python bench/hostile.py 1 4        # some classes
    .venv/bin/python bench/hostile.py 4 read-only  # cases of class 4 named "...read-only..."
    PYTHONPATH=/path/to/other/src .venv/bin/python bench/hostile.py   # another tree

The repeated concurrency check (two sweeps on one --out) is bench/bench_concurrent_sweeps.py.
"""

from __future__ import annotations

import contextlib
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

TIMEOUT = 40.0  # s: longer counts as a hang
QUICK = 15.0  # s: a refusal should come well before this
MEMORY = 6 * 1024**3  # bytes of address space per case

CASES: dict[int, list[tuple[str, Callable[[Path], str | None]]]] = {n: [] for n in range(1, 13)}


def case(cls: int, name: str):
    def deco(fn):
        CASES[cls].append((name, fn))
        return fn

    return deco


# ----------------------------------------------------------------------------- running


def _limits(fsize: int | None = None, user: int | None = None):
    def pre():
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
        if user is not None:
            os.setgid(user)
            os.setuid(user)

    return pre


def cli_args(*args: str) -> list[str]:
    return [sys.executable, "-m", "losavoid.cli.app", *map(str, args)]


def run(
    *args, cwd: Path, fsize: int | None = None, user: int | None = None, timeout=TIMEOUT
) -> tuple[int | None, str, str, float]:
    """(exit code or None on time-out, stdout, stderr, seconds)."""
    t0 = time.perf_counter()
    env = {**os.environ, "MPLBACKEND": "Agg", "COLUMNS": "250", "NO_COLOR": "1"}
    try:
        p = subprocess.run(
            cli_args(*args),
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=timeout,
            preexec_fn=_limits(fsize, user),
            env=env,
            errors="replace",
        )
    except subprocess.TimeoutExpired as err:
        return None, str(err.stdout or ""), str(err.stderr or ""), time.perf_counter() - t0
    return p.returncode, p.stdout, p.stderr, time.perf_counter() - t0


def clean_error(res, *, quick: float = QUICK, mentions: tuple[str, ...] = ()) -> str | None:
    """None when ``res`` is exit 2 with one error line, no traceback, within ``quick`` s."""
    rc, _out, err, secs = res
    if rc is None:
        return f"hung (> {TIMEOUT:.0f} s)"
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if "Traceback" in err:
        return f"traceback (exit {rc}): {lines[-1][:120] if lines else ''}"
    if rc != 2:
        return f"exit {rc}, not 2: {(lines or ['(no message)'])[-1][:120]}"
    if len(lines) != 1:
        return f"{len(lines)} stderr lines"
    if len(err) > 400:
        return f"error line of {len(err)} characters"
    if secs > quick:
        return f"took {secs:.1f} s"
    low = err.lower()
    for word in mentions:
        if word.lower() not in low:
            return f"message does not name {word!r}: {err.strip()[:120]}"
    return None


# ----------------------------------------------------------------------------- inputs

SCENARIO = """name: tiny
duration: 3.0
dt: 0.01
robot: {start: {x: 0.0, y: 0.0, heading: 0.0}, speed: 0.5}
path: {kind: line, start: {x: 0.0, y: 0.0}, heading: 0.0}
avoidance: {gain: 1.5, detection_radius: 1.0}
obstacles:
  - {start: {x: 1.0, y: 0.05}}
"""

SWEEP = """name: tiny-sweep
base: tiny.yaml
fixed: {duration: 2.0}
axes:
  avoidance.gain: {values: [1.0, 2.0]}
  obstacles.0.heading: {uniform: {low: -3.14, high: 3.14}}
trials: 20
seed: 1
chunk_size: 10
"""

SPEC = """robot: {speed_min: 0.2, speed_max: 0.5, turn_rate_limit: 2.0}
obstacle: {speed_max: 0.02}
safety_distance: 0.3
detection_radius: 2.0
law: {gain: 1.2, dd: 0.5, cd: 0.3, lambda_v: 0.1}
"""

LAUGHS = "".join(
    [
        'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n',
        *(
            f"{chr(98 + i)}: &{chr(98 + i)} [{','.join(['*' + chr(97 + i)] * 9)}]\n"
            for i in range(8)
        ),
    ]
)  # 9**9 = 387 million strings once expanded; the last anchor is &i


def bomb_as(field: str, valid: str) -> str:
    """A valid file whose ``field`` is the expanded bomb."""
    return LAUGHS + valid.replace(f"{field}:", f"{field}: *i\n_x_:", 1).replace("_x_:", "#", 1)


def _write(d: Path, name: str, data: str | bytes) -> Path:
    p = d / name
    if isinstance(data, str):
        p.write_text(data)
    else:
        p.write_bytes(data)
    return p


HOSTILE = {
    "latin-1 text": lambda valid: ("# caf\xe9\n" + valid).encode("latin-1"),
    "UTF-16 text": lambda valid: valid.encode("utf-16"),
    "random bytes": lambda valid: np.random.default_rng(7).bytes(4096),
    "100,000 nested [": lambda valid: "[" * 100_000,
    "100,000 nested {a:": lambda valid: "{a: " * 100_000,
    "alias bomb (document)": lambda valid: LAUGHS,
    "alias bomb (value of a field)": None,  # per loader, below
    "duplicate key": None,
    "boolean for a number": None,
    "16 MB file": lambda valid: valid + "# " + "x" * (16 * 1024 * 1024) + "\n",
    "empty file": lambda valid: "",
}

LOADERS = {
    # loader: (file name, valid text, bomb field, duplicate line, boolean line, command)
    "scenario": ("s.yaml", SCENARIO, "name", "dt: 0.02\n", ("dt: 0.01", "dt: true"), "run"),
    "sweep": ("w.yaml", SWEEP, "name", "seed: 2\n", ("trials: 20", "trials: true"), "sweep"),
    "certify": (
        "c.yaml",
        SPEC,
        "safety_distance",
        "safety_distance: 0.2\n",
        ("safety_distance: 0.3", "safety_distance: true"),
        "certify",
    ),
}


def _hostile_text(kind: str, loader: str) -> str | bytes:
    _fname, valid, bomb_field, dup, (good, bad), _cmd = LOADERS[loader]
    if kind == "alias bomb (value of a field)":
        return bomb_as(bomb_field, valid)
    if kind == "duplicate key":
        return valid + dup
    if kind == "boolean for a number":
        return valid.replace(good, bad)
    return HOSTILE[kind](valid)


def _loader_command(loader: str, path: Path, d: Path) -> list:
    cmd = LOADERS[loader][5]
    if cmd == "run":
        return ["run", path, "--out", d / "out"]
    if cmd == "sweep":
        return ["sweep", path, "--out", d / "r.parquet", "--processes", "1", "--no-progress"]
    return ["certify", path]


def _make_input_case(kind: str, loader: str):
    def fn(d: Path) -> str | None:
        _write(d, "tiny.yaml", SCENARIO)
        path = _write(d, LOADERS[loader][0], _hostile_text(kind, loader))
        return clean_error(run(*_loader_command(loader, path, d), cwd=d))

    return fn


for _loader in LOADERS:
    for _kind in HOSTILE:
        case(1, f"{_loader}: {_kind}")(_make_input_case(_kind, _loader))


_API = """
import sys, time
from losavoid.scenario import ScenarioError, load_scenario
bad = []
for p in sys.argv[1:]:
    t0 = time.perf_counter()
    try:
        load_scenario(p)
        bad.append(p + ": loaded")
    except ScenarioError as e:
        if time.perf_counter() - t0 > 5 or len(str(e)) > 400:
            bad.append(p + ": slow or long message")
    except BaseException as e:
        bad.append(p + ": " + type(e).__name__)
print(len(sys.argv) - 1 - len(bad), "of", len(sys.argv) - 1)
print("; ".join(bad))
"""


@case(1, "load_scenario raises ScenarioError for every hostile file (API)")
def _api(d: Path) -> str | None:
    paths = []
    for i, kind in enumerate(HOSTILE):
        paths.append(str(_write(d, f"h{i}.yaml", _hostile_text(kind, "scenario"))))
    paths.append(str(d))  # a folder
    paths.append("x" * 5000)  # a name too long for the file system
    p = subprocess.run(
        [sys.executable, "-c", _API, *paths],
        capture_output=True,
        text=True,
        timeout=300,
        preexec_fn=_limits(),
        errors="replace",
    )
    lines = p.stdout.splitlines()
    if p.returncode != 0 or len(lines) < 2 or lines[1].strip():
        return (lines[1][:200] if len(lines) > 1 else p.stderr[-200:]) or "crashed"
    return None


# ----------------------------------------------------------------------------- sizes


def _scenario_with(d: Path, old: str, new: str) -> Path:
    assert old in SCENARIO
    return _write(d, "big.yaml", SCENARIO.replace(old, new))


@case(2, "run: duration 1e7 s at dt 0.01 s")
def _big_duration(d):
    p = _scenario_with(d, "duration: 3.0", "duration: 1.0e7")
    return clean_error(run("run", p, "--out", d / "o", cwd=d), mentions=("duration",))


@case(2, "run: dt 1e-9 s over 100 s")
def _tiny_dt(d):
    p = _scenario_with(d, "duration: 3.0\ndt: 0.01", "duration: 100.0\ndt: 1.0e-9")
    return clean_error(run("run", p, "--out", d / "o", cwd=d), mentions=("dt",))


@case(2, "run: sensor.delay 1e7 s")
def _big_delay(d):
    p = _scenario_with(d, "obstacles:", "sensor: {delay: 1.0e7}\nobstacles:")
    return clean_error(run("run", p, "--out", d / "o", cwd=d), mentions=("delay",))


@case(2, "sweep: trials 1e15")
def _big_trials(d):
    _write(d, "tiny.yaml", SCENARIO)
    p = _write(d, "w.yaml", SWEEP.replace("trials: 20", "trials: 1000000000000000"))
    res = run("sweep", p, "--out", d / "r.parquet", "--processes", "1", cwd=d)
    return clean_error(res, mentions=("trials",))


@case(2, "sweep: linspace of 1e12 points")
def _big_linspace(d):
    _write(d, "tiny.yaml", SCENARIO)
    p = _write(
        d, "w.yaml", SWEEP.replace("{values: [1.0, 2.0]}", "{linspace: [1.0, 2.0, 1000000000000]}")
    )
    res = run("sweep", p, "--out", d / "r.parquet", "--processes", "1", cwd=d)
    return clean_error(res, mentions=("linspace",))


@case(2, "sweep: 10 axes of 100 values (1e20 grid points)")
def _big_grid(d):
    _write(d, "tiny.yaml", SCENARIO)
    vals = "{linspace: [0.1, 1.0, 100]}"
    names = ["avoidance.gain", "robot.speed", "safety_distance", "sensor.bearing_noise"]
    names += ["follower.speed_p", "follower.heading_p", "follower.lookahead"]
    names += ["avoidance.detection_radius", "robot.turn_rate_limit", "rejoin_tolerance"]
    axes = "".join(f"  {n}: {vals}\n" for n in names)
    text = SWEEP.split("axes:")[0] + "axes:\n" + axes + "trials: 1\nseed: 1\n"
    p = _write(d, "w.yaml", text)
    res = run("sweep", p, "--out", d / "r.parquet", "--processes", "1", cwd=d)
    return clean_error(res, mentions=("trials",))


@case(2, "certify: reach grid 1e6 x 1e6")
def _big_reach(d):
    p = _write(d, "c.yaml", SPEC + "reach: {n_d: 1000000, n_eta: 1000000}\n")
    return clean_error(run("certify", p, "--reach", cwd=d), mentions=("n_d",))


# ----------------------------------------------------------------------------- non-finite


def _strict_json(path: Path) -> str | None:
    def bad(c):
        raise ValueError(c)

    try:
        json.loads(path.read_text(), parse_constant=bad)
    except ValueError as err:
        return f"{path.name} is not strict JSON ({err})"
    return None


def _physics_case(
    d: Path, old: str, new: str, *, blows_up: bool, path: Path | None = None
) -> str | None:
    p = path or _scenario_with(d, old, new)
    res = run("run", p, "--out", d / "o", cwd=d)
    rc, _out, err, _secs = res
    if rc is None:
        return f"hung (> {TIMEOUT:.0f} s)"
    if "Traceback" in err:
        return "traceback: " + err.strip().splitlines()[-1][:120]
    if blows_up:
        if rc == 0:
            return "exit 0: the non-finite state was not reported"
        return clean_error(res, quick=TIMEOUT, mentions=("finite",))
    if rc != 0:
        return f"exit {rc}: {err.strip()[:120]}"
    why = _strict_json(d / "o" / "summary.json")
    if why:
        return why
    s = json.loads((d / "o" / "summary.json").read_text())
    if s.get("min_distance") is None:
        return "min_distance is not a number"
    return None


@case(3, "pursuer at 1e300 m/s")
def _fast_pursuer(d):
    return _physics_case(
        d,
        "{start: {x: 1.0, y: 0.05}}",
        "{start: {x: 1.0, y: 0.05}, kind: pursuit, speed: 1e300}",
        blows_up=True,
    )


@case(3, "positions near 1e308 (robot at 1.7e308 m, obstacle at -1.7e308 m)")
def _near_max(d):
    return _physics_case_2(d)


def _physics_case_2(d: Path) -> str | None:
    text = SCENARIO.replace("robot: {start: {x: 0.0,", "robot: {start: {x: 1.7e308,")
    text = text.replace("{start: {x: 1.0, y: 0.05}}", "{start: {x: -1.7e308, y: 0.05}}")
    text = text.replace(
        "path: {kind: line, start: {x: 0.0,", "path: {kind: line, start: {x: 1.7e308,"
    )
    _write(d, "big.yaml", text)
    return _physics_case(d, "name: tiny", "name: tiny", blows_up=True, path=d / "big.yaml")


@case(3, "robot cruising at 1e300 m/s (large but finite)")
def _fast_robot(d):
    return _physics_case(
        d, "speed: 0.5}", "speed: 1.0e300, speed_limits: [0.0, 1.0e300]}", blows_up=False
    )


@case(3, "obstacle at 1e200 m (range overflows as dx*dx)")
def _far(d):
    return _physics_case(
        d, "{start: {x: 1.0, y: 0.05}}", "{start: {x: 1.0e200, y: 1.0e200}}", blows_up=False
    )


@case(3, "safety_distance 1e300 (figure)")
def _huge_safety(d):
    return _physics_case(d, "avoidance:", "safety_distance: 1.0e300\navoidance:", blows_up=False)


@case(3, "detection_radius 1e300 (figure)")
def _huge_radius(d):
    return _physics_case(d, "detection_radius: 1.0", "detection_radius: 1.0e300", blows_up=False)


@case(3, "obstacle radius 1e300 (figure)")
def _huge_obstacle(d):
    return _physics_case(
        d,
        "{start: {x: 1.0, y: 0.05}}",
        "{start: {x: 1.0, y: 0.05}, radius: 1.0e300}",
        blows_up=False,
    )


# ----------------------------------------------------------------------------- outputs


def _folder_consistent(out: Path) -> str | None:
    """The run folder holds one run: summary, scenario and trajectory agree."""
    import pandas as pd

    try:
        s = json.loads((out / "summary.json").read_text())
        sc = json.loads((out / "scenario.json").read_text())
        traj = pd.read_parquet(out / "trajectory.parquet")
    except Exception as err:
        return f"unreadable: {type(err).__name__}: {str(err)[:80]}"
    if s["name"] != sc["name"]:
        return f"summary of {s['name']} beside scenario of {sc['name']}"
    steps = round(sc["duration"] / sc["dt"])
    if len(traj) != steps + 1:
        return f"trajectory of {len(traj)} rows for {steps} steps"
    if not (out / "run.png").is_file():
        return "no run.png"
    return None


def _gif_of_a_run(d: Path) -> bytes:
    """A small GIF (as a previous ``--animate`` run leaves ``run.gif``)."""
    from PIL import Image

    p = d / "g.gif"
    Image.new("RGB", (8, 8), "red").save(p)
    return p.read_bytes()


@case(4, "rerun without --animate leaves the old run.gif")
def _stale_gif(d):
    a = _write(d, "a.yaml", SCENARIO)
    b = _write(d, "b.yaml", SCENARIO.replace("name: tiny", "name: other"))
    out = d / "o"
    if run("run", a, "--out", out, cwd=d)[0] != 0:
        return "setup failed"
    (out / "run.gif").write_bytes(_gif_of_a_run(d))  # as `run a --animate` leaves it
    if run("run", b, "--out", out, cwd=d)[0] != 0:
        return "second run failed"
    if (out / "run.gif").exists():
        return "run.gif of the first run beside the second run's data"
    return _folder_consistent(out)


@case(4, "a failing rerun leaves the first run whole")
def _failed_rerun(d):
    a = _write(d, "a.yaml", SCENARIO)
    b = _write(d, "b.yaml", SCENARIO.replace("name: tiny", "name: other"))
    out = d / "o"
    if run("run", a, "--out", out, cwd=d)[0] != 0:
        return "setup failed"
    (out / "run.gif").write_bytes(_gif_of_a_run(d))
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    res = run("run", b, "--out", out, "--mp4", cwd=d)  # fails without imageio-ffmpeg ...
    if res[0] == 0:
        return _folder_consistent(out)  # ... or succeeds: then it must be whole
    after = {p.name: p.read_bytes() for p in out.iterdir()} if out.is_dir() else {}
    if after != before:
        changed = sorted(n for n in set(after) | set(before) if after.get(n) != before.get(n))
        return f"the failed rerun changed {', '.join(changed)}"
    return clean_error(res, quick=TIMEOUT)


@case(4, "two runs at once on one --out (3 times)")
def _two_runs(d):
    for rep in range(3):
        a = _write(d, "a.yaml", SCENARIO)
        b = _write(
            d,
            "b.yaml",
            SCENARIO.replace("name: tiny", "name: other").replace("duration: 3.0", "duration: 4.0"),
        )
        out = d / f"o{rep}"
        env = {**os.environ, "MPLBACKEND": "Agg"}
        procs = [
            subprocess.Popen(
                cli_args("run", s, "--out", out),
                cwd=d,
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                preexec_fn=_limits(),
            )
            for s in (a, b)
        ]
        outs = [p.communicate(timeout=TIMEOUT) for p in procs]
        rcs = [p.returncode for p in procs]
        if any("Traceback" in e for _o, e in outs):
            return f"rep {rep}: traceback"
        if 0 not in rcs:
            return f"rep {rep}: neither run succeeded ({rcs})"
        why = _folder_consistent(out)
        if why:
            return f"rep {rep}: {why} (exit codes {rcs})"
        name = json.loads((out / "summary.json").read_text())["name"]
        winner = {"tiny": 0, "other": 1}[name]
        if rcs[winner] != 0:
            return f"rep {rep}: the folder is of the run that failed"
    return None


@case(4, "run --out onto a file")
def _run_out_file(d):
    p = _write(d, "s.yaml", SCENARIO)
    f = _write(d, "afile", "keep me")
    res = run("run", p, "--out", f, cwd=d)
    why = clean_error(res, quick=5.0)
    return why or (None if f.read_text() == "keep me" else "the file was changed")


@case(4, "sweep --out onto a folder")
def _sweep_out_dir(d):
    _write(d, "tiny.yaml", SCENARIO)
    w = _write(d, "w.yaml", SWEEP)
    (d / "adir").mkdir()
    res = run("sweep", w, "--out", d / "adir", "--processes", "1", cwd=d)
    return clean_error(res, quick=8.0)


@case(4, "certify --out onto a file")
def _certify_out_file(d):
    c = _write(d, "c.yaml", SPEC)
    f = _write(d, "afile", "keep me")
    return clean_error(run("certify", c, "--out", f, cwd=d), quick=10.0)


@contextlib.contextmanager
def read_only_folder(d: Path):
    """A folder nobody may write in, root included (``chattr +i``; else mode 555)."""
    ro = d / "ro"
    ro.mkdir()
    immutable = subprocess.run(["chattr", "+i", str(ro)], capture_output=True).returncode == 0
    if not immutable:
        os.chmod(ro, 0o555)
    try:
        yield ro
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(ro)], capture_output=True)
        os.chmod(ro, 0o755)


@case(4, "run --out in a read-only folder")
def _run_readonly(d):
    p = _write(d, "s.yaml", SCENARIO)
    with read_only_folder(d) as ro:
        return clean_error(run("run", p, "--out", ro / "o", cwd=d), quick=8.0)


@case(4, "sweep --out in a read-only folder")
def _sweep_readonly(d):
    _sweep_files(d)
    with read_only_folder(d) as ro:
        res = run("sweep", d / "w1.yaml", "--out", ro / "r.parquet", "--processes", "1", cwd=d)
    return clean_error(res, quick=8.0)


def _leftovers(d: Path) -> list[str]:
    return [str(p.relative_to(d)) for p in d.rglob("*") if ".tmp" in p.name or "staging" in p.name]


@case(4, "run onto a full disk (file size limit 20 kB)")
def _run_full(d):
    p = _write(d, "s.yaml", SCENARIO)
    res = run("run", p, "--out", d / "o", cwd=d, fsize=20_000)
    why = clean_error(res, quick=TIMEOUT)
    left = _leftovers(d)
    return why or (f"left {left}" if left else None)


@case(4, "sweep onto a full disk (file size limit 6 kB)")
def _sweep_full(d):
    _write(d, "tiny.yaml", SCENARIO)
    w = _write(d, "w.yaml", SWEEP)
    res = run("sweep", w, "--out", d / "r.parquet", "--processes", "1", cwd=d, fsize=6_000)
    why = clean_error(res, quick=TIMEOUT)
    left = _leftovers(d)
    return why or (f"left {left}" if left else None)


@case(4, "two sweeps, seeds 1 and 2, 1.5 s apart on one --out (3 times)")
def _two_sweeps(d):
    sys.path.insert(0, str(Path(__file__).parent))
    from bench_concurrent_sweeps import one_round, references

    refs = references(d)
    for rep in range(3):
        why = one_round(d, refs, rep)
        if why:
            return f"rep {rep}: {why}"
    return None


# ----------------------------------------------------------------------------- chunks


def _sweep_files(d: Path, seed: int = 1) -> Path:
    _write(d, "tiny.yaml", SCENARIO)
    return _write(d, f"w{seed}.yaml", SWEEP.replace("seed: 1", f"seed: {seed}"))


def _reference(d: Path, seed: int = 1):
    import pandas as pd

    w = _sweep_files(d, seed)
    ref = d / f"ref{seed}.parquet"
    if run("sweep", w, "--out", ref, "--processes", "1", cwd=d)[0] != 0:
        raise RuntimeError("reference sweep failed")
    return pd.read_parquet(ref)


def _interrupted(d: Path, seed: int, out: Path, keep: int) -> Path:
    """Run a sweep to the end, then put back its first ``keep`` chunks as a half-done sweep."""
    w = _sweep_files(d, seed)
    code = (
        "import sys\nfrom losavoid.experiments.sweep import run_sweep\n"
        "def stop(c, n, t):\n"
        f"    if n >= {keep * 10}: raise KeyboardInterrupt\n"
        "try:\n"
        f"    run_sweep(sys.argv[1], sys.argv[2], processes=1, on_chunk=stop)\n"
        "except KeyboardInterrupt:\n    pass\n"
    )
    subprocess.run(
        [sys.executable, "-c", code, str(w), str(out)],
        check=True,
        cwd=d,
        capture_output=True,
        timeout=120,
    )
    chunks = out.with_name(out.name + ".chunks")
    if not chunks.is_dir():
        raise RuntimeError("no chunk folder after an interrupted sweep")
    return chunks


def _resume_check(d: Path, out: Path, ref) -> str | None:
    import pandas as pd

    res = run("sweep", d / "w1.yaml", "--out", out, "--processes", "1", "--resume", cwd=d)
    rc, _o, _err, _s = res
    if rc == 0:
        got = pd.read_parquet(out)
        if not got.equals(ref):
            dup = int(got["trial"].duplicated().sum())
            return f"exit 0 with a wrong result ({dup} duplicated trials)"
        return None
    return clean_error(res, quick=TIMEOUT)


@case(5, "planted chunk (chunk 0 copied as chunk 1), --resume")
def _planted(d):
    ref = _reference(d)
    out = d / "r.parquet"
    chunks = _interrupted(d, 1, out, keep=2)
    shutil.copy(chunks / "chunk-000000.parquet", chunks / "chunk-000001.parquet")
    return _resume_check(d, out, ref)


@case(5, "torn chunk (cut in half), --resume")
def _torn(d):
    ref = _reference(d)
    out = d / "r.parquet"
    chunks = _interrupted(d, 1, out, keep=2)
    c = chunks / "chunk-000001.parquet"
    c.write_bytes(c.read_bytes()[: c.stat().st_size // 2])
    return _resume_check(d, out, ref)


@case(5, "foreign chunk (same place in a seed-2 sweep), --resume")
def _foreign(d):
    ref = _reference(d)
    other = d / "other.parquet"
    chunks2 = _interrupted(d, 2, other, keep=2)
    out = d / "r.parquet"
    chunks = _interrupted(d, 1, out, keep=2)
    shutil.copy(chunks2 / "chunk-000001.parquet", chunks / "chunk-000001.parquet")
    return _resume_check(d, out, ref)


@case(5, "chunk of the right sweep renamed to another index, --resume")
def _renamed(d):
    ref = _reference(d)
    out = d / "r.parquet"
    chunks = _interrupted(d, 1, out, keep=1)
    os.replace(chunks / "chunk-000000.parquet", chunks / "chunk-000002.parquet")
    return _resume_check(d, out, ref)


@case(5, "failed assembly (disk full while assembling) leaves no temporary files")
def _failed_assembly(d):
    out = d / "r.parquet"
    chunks = _interrupted(d, 1, out, keep=3)
    (chunks / "chunk-000002.parquet").unlink(missing_ok=True)
    # compute the last chunk(s), then fail while writing the (larger) assembled file
    biggest = max(p.stat().st_size for p in chunks.glob("chunk-*.parquet"))
    res = run(
        "sweep",
        d / "w1.yaml",
        "--out",
        out,
        "--processes",
        "1",
        "--resume",
        cwd=d,
        fsize=biggest + 3000,
    )
    left = _leftovers(d)
    if res[0] == 0:
        return f"left {left}" if left else None
    why = clean_error(res, quick=TIMEOUT)
    return why or (f"left {left}" if left else None)


def _orphans(pgid: int) -> list[int]:
    found = []
    for st in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = st.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            found.append(int(st.parent.name))
    return found


def _kill_case(d: Path, sig: int) -> str | None:
    _write(d, "tiny.yaml", SCENARIO)
    w = _write(
        d,
        "w.yaml",
        SWEEP.replace("trials: 20", "trials: 400").replace("duration: 2.0", "duration: 20.0"),
    )
    p = subprocess.Popen(
        cli_args("sweep", w, "--out", d / "r.parquet", "--processes", "2", "--no-progress"),
        cwd=d,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    chunks = d / "r.parquet.chunks"
    t0 = time.time()
    while time.time() - t0 < 60 and not list(chunks.glob("chunk-*.parquet")):
        time.sleep(0.2)
    time.sleep(0.5)
    os.kill(p.pid, sig)
    p.wait(timeout=30)
    time.sleep(3.0)
    left = _orphans(p.pid)
    for pid in left:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    return f"{len(left)} orphaned worker process(es)" if left else None


@case(5, "SIGKILL of a sweep with 2 worker processes leaves no orphans")
def _sigkill(d):
    return _kill_case(d, signal.SIGKILL)


@case(5, "SIGTERM of a sweep with 2 worker processes leaves no orphans")
def _sigterm(d):
    return _kill_case(d, signal.SIGTERM)


@case(5, "rerun without --resume over chunks says what it discards")
def _discard(d):
    out = d / "r.parquet"
    _interrupted(d, 1, out, keep=2)
    res = run("sweep", d / "w1.yaml", "--out", out, "--processes", "1", "--no-progress", cwd=d)
    if res[0] != 0:
        return f"exit {res[0]}"
    text = (res[1] + res[2]).lower()
    return None if "discard" in text else "nothing said about the 2 complete chunks it dropped"


# ----------------------------------------------------------------------------- 6-12

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hostile_robot import register  # noqa: E402

register(case, run, clean_error, _write, SCENARIO, SPEC)


# ----------------------------------------------------------------------------- main


def main(classes: list[int], only: list[str]) -> int:
    table = []
    for cls in classes:
        failed = 0
        chosen = [(n, f) for n, f in CASES[cls] if not only or any(o in n for o in only)]
        for name, fn in chosen:
            d = Path(tempfile.mkdtemp(prefix="hostile-"))
            t0 = time.perf_counter()
            try:
                why = fn(d)
            except Exception as err:
                why = f"harness: {type(err).__name__}: {err}"
            finally:
                shutil.rmtree(d, ignore_errors=True)
            failed += why is not None
            mark = "ok  " if why is None else "FAIL"
            print(
                f"[{cls}] {mark} {name} ({time.perf_counter() - t0:.1f} s)"
                + (f": {why}" if why else ""),
                flush=True,
            )
        table.append((cls, len(chosen), failed))
    print("\n| class | cases | failed |\n|---|---|---|")
    for cls, n, f in table:
        print(f"| {cls} | {n} | {f} |")
    return 0


if __name__ == "__main__":
    numbers = [int(a) for a in sys.argv[1:] if a.isdigit()]
    words = [a for a in sys.argv[1:] if not a.isdigit()]
    sys.exit(main(numbers or sorted(CASES), words))
