"""Running sweeps: backends agree, chunks are atomic, --resume, Ctrl-C, a killed Dask worker."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

from losavoid.experiments.sweep import ChunkStore, load_plan, read_sweep_metadata, run_sweep
from test_sweep_common import read_sorted, write_spec


@pytest.fixture(scope="module")
def spec(tmp_path_factory) -> Path:
    return write_spec(tmp_path_factory.mktemp("spec"))


@pytest.fixture(scope="module")
def serial(spec, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("serial") / "serial.parquet"
    res = run_sweep(spec, out, processes=1)
    assert res.computed_chunks == res.n_chunks == 5
    return out


def test_serial_result_has_one_row_per_trial_and_metadata(serial):
    df = pd.read_parquet(serial)
    plan_trials = 24
    assert list(df["trial"]) == list(range(plan_trials))
    for col in ("point", "replicate", "seed", "avoidance.gain", "obstacles.0.speed_ratio"):
        assert col in df.columns
    metrics = ("min_distance", "safety_violation", "contact", "avoidance_time", "time_to_rejoin")
    for metric in metrics:
        assert metric in df.columns
    assert df["safety_violation"].dtype == bool and df["contact"].dtype == bool
    assert df["seed"].dtype == "uint64"
    meta = read_sweep_metadata(serial)
    assert meta["n_trials"] == plan_trials and meta["spec"]["seed"] == 11
    units = meta["units"]  # units travel with the results
    assert units["avoidance.gain"] == "1/s" and units["obstacles.0.speed_ratio"] == "-"
    assert units["min_distance"] == "m" and units["avoidance_time"] == "s"
    assert set(units) == set(df.columns)  # the file's columns, no more, no less
    import pyarrow.parquet as pq

    schema = pq.read_schema(serial)  # and on each column, as in trajectory.parquet
    for name in df.columns:
        assert schema.field(name).metadata[b"unit"].decode() == units[name], name


def test_chunk_folder_is_removed_after_assembly(spec, serial):
    assert not ChunkStore(serial, load_plan(spec)).dir.exists()


def test_serial_processes_and_dask_localcluster_give_identical_files(spec, serial, tmp_path):
    two = tmp_path / "two.parquet"
    run_sweep(spec, two, processes=2)
    dask = tmp_path / "dask.parquet"
    run_sweep(spec, dask, workers=2)
    want = read_sorted(serial)
    pd.testing.assert_frame_equal(read_sorted(two), want, check_exact=True)
    pd.testing.assert_frame_equal(read_sorted(dask), want, check_exact=True)
    # rows are assembled in trial order, so the files are byte-identical too
    assert two.read_bytes() == serial.read_bytes() == dask.read_bytes()


def test_interrupted_sweep_leaves_complete_chunks_and_resume_gives_same_file(
    spec, serial, tmp_path
):
    out = tmp_path / "r.parquet"
    calls = []

    def stop_after_two(c, done, total):
        calls.append(c)
        if len(calls) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, processes=1, on_chunk=stop_after_two)
    store = ChunkStore(out, load_plan(spec))
    assert not out.exists()
    assert store.done() == set(calls)
    files = sorted(p.name for p in store.dir.iterdir())
    assert files == ["chunk-000000.parquet", "chunk-000001.parquet", "manifest.json"]
    res = run_sweep(spec, out, processes=1, resume=True)
    assert res.computed_chunks == 3
    assert out.read_bytes() == serial.read_bytes()
    # resuming a finished sweep does nothing
    assert run_sweep(spec, out, processes=1, resume=True).computed_chunks == 0


def test_resume_refuses_chunks_of_another_sweep(spec, tmp_path):
    out = tmp_path / "r.parquet"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, processes=1, on_chunk=_interrupt)
    other = write_spec(tmp_path, name="other.yaml", seed=12)
    from losavoid.experiments.sweep_spec import SweepSpecError

    with pytest.raises(SweepSpecError, match="different sweep"):
        run_sweep(other, out, processes=1, resume=True)


def test_chunks_made_by_other_code_are_not_reused(spec, tmp_path, monkeypatch):
    """The digest covers the code: after a law changes, a resume must not reuse old chunks."""
    from losavoid.experiments.sweep_spec import SweepSpecError
    from losavoid.sim import jitcache

    out = tmp_path / "r.parquet"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, processes=1, on_chunk=_interrupt)
    before = load_plan(spec).digest
    monkeypatch.setattr(jitcache, "package_source_stamp", lambda: "another-version-of-the-code")
    assert load_plan(spec).digest != before
    with pytest.raises(SweepSpecError, match="different sweep"):
        run_sweep(spec, out, processes=1, resume=True)


def _interrupt(*_):
    raise KeyboardInterrupt


def test_ctrl_c_on_the_command_leaves_only_complete_chunks(tmp_path, serial):
    # many small chunks, each a few engine steps: slow enough to interrupt mid-way
    spec = write_spec(tmp_path, trials=200, chunk_size=4)
    out = tmp_path / "big.parquet"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cli = "from losavoid.cli.app import app; app()"
    cmd = [sys.executable, "-c", cli, "sweep", str(spec), "--out", str(out)]
    proc = subprocess.Popen(
        [*cmd, "--processes", "1", "--no-progress"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a shell's background job inherits SIGINT ignored: give the child the default back
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    chunks = out.with_name(out.name + ".chunks")
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(chunks.glob("chunk-*.parquet"))) < 3:
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "--resume" in err
    assert not out.exists()
    names = sorted(p.name for p in chunks.iterdir())
    assert names[-1] == "manifest.json" and all(n.startswith("chunk-") for n in names[:-1])
    assert 3 <= len(names) - 1 < 200
    for p in chunks.glob("chunk-*.parquet"):
        assert pq.read_table(p).num_rows == 4  # complete, readable chunks only
    # and the command resumes where it stopped, to the same rows as a straight run
    done = subprocess.run(
        [*cmd, "--processes", "2", "--no-progress", "--resume"],
        env=env,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    straight = tmp_path / "straight.parquet"
    run_sweep(spec, straight, processes=1)
    assert out.read_bytes() == straight.read_bytes()


def test_recorded_trials_keep_their_trajectories(tmp_path):
    from losavoid.experiments.sweep import build_scenario, trial_parameters, trial_seed
    from losavoid.sim.engine import simulate

    spec = write_spec(tmp_path, record=[3, 17])
    out = tmp_path / "r.parquet"
    run_sweep(spec, out, processes=1)
    traj = pd.read_parquet(tmp_path / "r.trajectories.parquet")
    assert sorted(traj["trial"].unique()) == [3, 17]
    plan = load_plan(spec)
    _, (over,) = trial_parameters(plan, [17])
    single = simulate(build_scenario(plan.base, over), seeds=[trial_seed(11, 17)], record=True)
    want = single.trajectory(0)
    got = traj[traj["trial"] == 17].drop(columns="trial").reset_index(drop=True)
    pd.testing.assert_frame_equal(got, want, check_exact=False, rtol=0, atol=1e-12)
    with pytest.raises(Exception, match="record: trial 99 does not exist"):
        load_plan(write_spec(tmp_path, name="bad.yaml", record=[99]))


def test_command_shows_progress_with_rate_and_eta(spec, serial, tmp_path):
    from typer.testing import CliRunner

    from losavoid.cli.app import app

    out = tmp_path / "cli.parquet"
    res = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(out), "--processes", "1"])
    assert res.exit_code == 0, res.output
    assert "24/24" in res.output and "trials/s" in res.output and "ETA" in res.output
    assert out.read_bytes() == serial.read_bytes()
    bad = CliRunner().invoke(
        app, ["sweep", str(spec), "--out", str(out), "--workers", "2", "--processes", "2"]
    )
    assert bad.exit_code == 2 and "--processes" in bad.output
