"""Sweep chunks say what they are; --resume never assembles a wrong one; no orphans, no mixes."""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from losavoid.experiments.chunks import CHUNK_KEY, ChunkStore
from losavoid.experiments.sweep import load_plan, run_sweep
from losavoid.experiments.sweep_spec import SweepSpecError
from losavoid.io.outputs import OutputError
from test_sweep_common import write_spec

BENCH = Path(__file__).resolve().parent.parent / "bench"


@pytest.fixture(scope="module")
def spec(tmp_path_factory) -> Path:
    return write_spec(tmp_path_factory.mktemp("spec"))


@pytest.fixture(scope="module")
def serial(spec, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("serial") / "serial.parquet"
    run_sweep(spec, out, processes=1)
    return out


def _half_done(spec: Path, out: Path, chunks: int = 2) -> ChunkStore:
    done = []

    def stop(c, n, total):
        done.append(c)
        if len(done) == chunks:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, processes=1, on_chunk=stop)
    return ChunkStore(out, load_plan(spec))


def test_chunks_carry_digest_index_and_trial_range(spec, tmp_path):
    store = _half_done(spec, tmp_path / "r.parquet")
    header = json.loads(pq.read_schema(store.chunk_path(1)).metadata[CHUNK_KEY])
    assert header == {
        "digest": store.plan.digest,
        "chunk": 1,
        "first_trial": 5,
        "stop_trial": 10,
    }


def _plant(store: ChunkStore, tmp_path: Path, spec: Path) -> None:
    shutil.copy(store.chunk_path(0), store.chunk_path(1))


def _tear(store: ChunkStore, tmp_path: Path, spec: Path) -> None:
    p = store.chunk_path(1)
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


def _foreign(store: ChunkStore, tmp_path: Path, spec: Path) -> None:
    other_spec = write_spec(tmp_path, name="other.yaml", seed=99)
    other = _half_done(other_spec, tmp_path / "other.parquet")
    shutil.copy(other.chunk_path(1), store.chunk_path(1))


def _rename(store: ChunkStore, tmp_path: Path, spec: Path) -> None:
    os.replace(store.chunk_path(1), store.chunk_path(3))


def _strip_header(store: ChunkStore, tmp_path: Path, spec: Path) -> None:
    t = pq.read_table(store.chunk_path(1))
    pq.write_table(t.replace_schema_metadata(None), store.chunk_path(1))


@pytest.mark.parametrize(
    ("damage", "said"),
    [
        (_plant, "is chunk 0"),
        (_tear, "unreadable"),
        (_foreign, "another sweep"),
        (_rename, "is chunk 1"),
        (_strip_header, "no chunk header"),
    ],
)
def test_resume_recomputes_a_bad_chunk_and_says_so(spec, serial, tmp_path, damage, said):
    out = tmp_path / "r.parquet"
    store = _half_done(spec, out)
    damage(store, tmp_path, spec)
    notes = []
    res = run_sweep(spec, out, processes=1, resume=True, note=notes.append)
    assert out.read_bytes() == serial.read_bytes()  # the same file as an uninterrupted run
    assert len(notes) == 1 and said in notes[0] and "recomputed" in notes[0]
    assert res.computed_chunks == 4


def test_assembly_refuses_a_chunk_changed_after_the_check(spec, tmp_path):
    out = tmp_path / "r.parquet"
    store = _half_done(spec, out, chunks=5)  # every chunk written, not assembled
    store.note = lambda line: None
    shutil.copy(store.chunk_path(0), store.chunk_path(4))
    with pytest.raises(SweepSpecError, match="changed after it was checked"):
        store.assemble()
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir() if ".tmp" in p.name] == []


def test_a_failed_assembly_leaves_no_temporary_files(spec, tmp_path, monkeypatch):
    out = tmp_path / "r.parquet"
    store = _half_done(spec, out, chunks=5)

    def full(self, table, *a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(pq.ParquetWriter, "write_table", full)
    with pytest.raises(OutputError, match="disk is full"):
        store.assemble()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.parquet.chunks"]
    assert len(store.done()) == 5  # the chunks are kept: --resume assembles them


def test_a_rerun_without_resume_says_what_it_discards(spec, serial, tmp_path):
    out = tmp_path / "r.parquet"
    _half_done(spec, out)
    notes = []
    run_sweep(spec, out, processes=1, note=notes.append)
    assert len(notes) == 1 and "discarding 2 complete chunk(s)" in notes[0]
    assert out.read_bytes() == serial.read_bytes()


def test_a_second_sweep_on_one_out_is_refused_while_the_first_runs(spec, tmp_path):
    from losavoid.io.outputs import output_lock

    out = tmp_path / "r.parquet"
    with output_lock(out), pytest.raises(OutputError, match="another losavoid process"):
        run_sweep(spec, out, processes=1)
    assert not out.exists() and not out.with_name("r.parquet.chunks").exists()


def _group(pgid: int) -> list[int]:
    alive = []
    for st in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = st.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            alive.append(int(st.parent.name))
    return alive


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_a_killed_sweep_leaves_no_worker_processes(tmp_path):
    fixed = {"duration": 10.0, "obstacles.0.collision_time": 5.0}
    spec = write_spec(tmp_path, trials=400, chunk_size=40, fixed=fixed)
    out = tmp_path / "r.parquet"
    cmd = [sys.executable, "-m", "losavoid.cli.app", "sweep", str(spec), "--out", str(out)]
    proc = subprocess.Popen(
        [*cmd, "--processes", "2", "--no-progress"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    chunks = out.with_name(out.name + ".chunks")
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(chunks.glob("chunk-*.parquet")):
        time.sleep(0.1)
    assert proc.poll() is None, "the sweep ended before it could be killed"
    assert len(_group(proc.pid)) >= 3  # the command and its two workers
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and _group(proc.pid):
        time.sleep(0.2)
    left = _group(proc.pid)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert left == []


def test_two_sweeps_on_one_out_never_mix(tmp_path):
    """Two rounds of bench/bench_concurrent_sweeps.py (the bench runs 20)."""
    sys.path.insert(0, str(BENCH))
    try:
        from bench_concurrent_sweeps import one_round, references
    finally:
        sys.path.remove(str(BENCH))
    refs = references(tmp_path)
    for rep in range(2):
        assert one_round(tmp_path, refs, rep) is None
