"""Outputs: atomic files, run folders written whole, locks, unwritable targets in one line."""

import json
import os
import resource
import subprocess
import sys

import pytest
import yaml
from typer.testing import CliRunner

from losavoid.cli.app import app
from losavoid.io import atomic
from losavoid.io.outputs import OutputError, output_lock, staged_folder
from losavoid.runs import RUN_FILES

runner = CliRunner()


def _scenario(tmp_path, hold_course, name="a", duration=1.0):
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump({**hold_course, "name": name, "duration": duration}))
    return p


def _one_line(res) -> str:
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2, res.output
    assert len(lines) == 1, res.output
    return lines[0]


# ----------------------------------------------------------------------------- atomic files


def test_atomic_write_replaces_whole_or_not_at_all(tmp_path):
    p = tmp_path / "f.txt"
    atomic.write_text(p, "old")
    with pytest.raises(RuntimeError), atomic.atomic_open(p, "w") as f:
        f.write("half")
        raise RuntimeError("killed mid-write")
    assert p.read_text() == "old"
    assert [q.name for q in tmp_path.iterdir()] == ["f.txt"]  # no temporary left
    atomic.write_text(p, "new")
    assert p.read_text() == "new"


def test_temporary_names_keep_the_suffix(tmp_path):
    t = atomic.temp_name(tmp_path / "run.gif")
    assert t.suffix == ".gif" and t.name.startswith(".run.gif.tmp-")


# ----------------------------------------------------------------------------- run folders


def test_a_rerun_replaces_the_folder_whole(tmp_path, hold_course):
    out = tmp_path / "o"
    assert runner.invoke(app, ["run", str(_scenario(tmp_path, hold_course)), "--out", str(out)])
    (out / "run.gif").write_bytes(b"GIF89a of an earlier --animate run")
    b = _scenario(tmp_path, hold_course, "b", 1.5)
    res = runner.invoke(app, ["run", str(b), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in out.iterdir()) == [
        "run.png",
        "scenario.json",
        "summary.json",
        "trajectory.parquet",
    ]
    assert json.loads((out / "summary.json").read_text())["name"] == "b"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_failed_rerun_leaves_the_previous_folder(tmp_path, hold_course):
    out = tmp_path / "o"
    runner.invoke(app, ["run", str(_scenario(tmp_path, hold_course)), "--out", str(out)])
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    b = _scenario(tmp_path, hold_course, "b")
    res = runner.invoke(app, ["run", str(b), "--out", str(out), "--mp4"])  # no imageio-ffmpeg
    if res.exit_code == 0:
        pytest.skip("imageio-ffmpeg is installed: the MP4 rerun succeeds")
    assert "imageio-ffmpeg" in _one_line(res)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_folder_with_other_files_is_not_replaced(tmp_path, hold_course):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    res = runner.invoke(app, ["run", str(_scenario(tmp_path, hold_course)), "--out", str(out)])
    assert "not a run's (notes.txt)" in _one_line(res)
    assert (out / "notes.txt").read_text() == "mine"
    assert "notes.txt" not in RUN_FILES


def test_a_held_lock_refuses_a_second_run_before_it_simulates(tmp_path, hold_course):
    out = tmp_path / "o"
    with output_lock(out):
        res = runner.invoke(app, ["run", str(_scenario(tmp_path, hold_course)), "--out", str(out)])
        line = _one_line(res)
    assert f"pid {os.getpid()}" in line and "another losavoid process" in line
    assert not out.exists()
    assert not (tmp_path / ".o.lock").exists()  # removed on release


def test_locks_exclude_each_other_and_are_released(tmp_path):
    target = tmp_path / "x"
    with (
        output_lock(target),
        pytest.raises(OutputError, match="another losavoid process"),
        output_lock(target),
    ):
        pass
    with output_lock(target):  # free again
        pass


def test_staged_folder_failure_keeps_the_old_folder(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    with pytest.raises(RuntimeError), staged_folder(out) as stage:
        (stage / "summary.json").write_text('{"new": 1}')
        raise RuntimeError
    assert (out / "summary.json").read_text() == "{}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


@pytest.mark.parametrize("command", ["run", "certify"])
def test_out_onto_a_file_is_refused_first(tmp_path, hold_course, command):
    f = tmp_path / "afile"
    f.write_text("keep")
    arg = (
        str(_scenario(tmp_path, hold_course))
        if command == "run"
        else "examples/certify-small-robot.yaml"
    )
    res = runner.invoke(app, [command, arg, "--out", str(f)])
    assert "is a file" in _one_line(res)
    assert f.read_text() == "keep"


def test_sweep_out_onto_a_folder_is_refused(tmp_path):
    (tmp_path / "adir").mkdir()
    res = runner.invoke(
        app, ["sweep", "examples/sweep-speed-gain.yaml", "--out", str(tmp_path / "adir")]
    )
    assert "is a folder" in _one_line(res)


def _immutable(path) -> bool:
    return subprocess.run(["chattr", "+i", str(path)], capture_output=True).returncode == 0


def test_out_in_a_read_only_folder(tmp_path, hold_course):
    ro = tmp_path / "ro"
    ro.mkdir()
    if os.geteuid() == 0:
        if not _immutable(ro):
            pytest.skip("root, and chattr +i is not available")
    else:
        ro.chmod(0o555)
    try:
        res = runner.invoke(
            app, ["run", str(_scenario(tmp_path, hold_course)), "--out", str(ro / "o")]
        )
        line = _one_line(res)
    finally:
        subprocess.run(["chattr", "-i", str(ro)], capture_output=True)
        ro.chmod(0o755)
    assert "cannot write" in line


_FULL = """
import resource, sys
from losavoid.scenario import load_scenario
from losavoid.sim.engine import simulate
simulate(load_scenario(sys.argv[2]), record=True)  # the compiled kernel cached before the limit
resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))  # a "disk" of 20 kB per file
from losavoid.cli.app import app
app(sys.argv[1:])
"""


def test_a_full_disk_gives_one_line_and_leaves_nothing(tmp_path, hold_course):
    assert resource.RLIMIT_FSIZE
    out = tmp_path / "o"
    res = subprocess.run(
        [
            sys.executable,
            "-c",
            _FULL,
            "run",
            str(_scenario(tmp_path, hold_course)),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        env={**os.environ, "MPLBACKEND": "Agg", "COLUMNS": "200"},
        timeout=300,
    )
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "disk is full" in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.yaml"]
