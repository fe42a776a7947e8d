"""The chunk store of a sweep: atomic chunk files, resume, final assembly, result metadata.

Chunks are written atomically (temporary file, fsync, ``os.replace``) into
``OUT.chunks/`` beside ``OUT`` as they finish, so an interrupted sweep leaves
only complete chunks behind, and a resumed one computes only the missing
ones. When every chunk is present they are concatenated in trial order into
``OUT`` (also atomically) and the chunk folder is removed.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from losavoid.experiments.sweep_spec import SweepSpecError
from losavoid.experiments.trials import SweepPlan

METADATA_KEY = b"losavoid.sweep"


# ----------------------------------------------------------------------------- chunk store


def _atomic_write_table(table: pa.Table, path: Path, metadata: dict | None = None) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    if metadata:
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), **metadata})
    try:
        with open(tmp, "wb") as f:
            pq.write_table(table, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


class ChunkStore:
    """Complete chunks of one sweep, in ``OUT.chunks/chunk-NNNNNN.parquet``."""

    def __init__(self, out: str | Path, plan: SweepPlan):
        self.out = Path(out)
        self.plan = plan
        self.dir = self.out.with_name(self.out.name + ".chunks")

    def chunk_path(self, c: int) -> Path:
        return self.dir / f"chunk-{c:06d}.parquet"

    @property
    def manifest(self) -> dict:
        p = self.plan
        return {
            "digest": p.digest,
            "n_trials": p.n_trials,
            "chunk_size": p.chunk_size,
            "n_chunks": p.n_chunks,
        }

    def done(self) -> set[int]:
        if not self.dir.is_dir():
            return set()
        out = set()
        for f in self.dir.glob("chunk-*.parquet"):
            with contextlib.suppress(ValueError):
                out.add(int(f.stem.split("-")[1]))
        return {c for c in out if 0 <= c < self.plan.n_chunks}

    def prepare(self, resume: bool) -> set[int]:
        """Set up the folder; returns the chunks already complete (only when resuming)."""
        mpath = self.dir / "manifest.json"
        if resume and self.dir.is_dir() and mpath.is_file():
            found = json.loads(mpath.read_text())
            if found.get("digest") != self.plan.digest:
                raise SweepSpecError(
                    f"--resume: {self.dir} holds chunks of a different sweep "
                    "(the spec or its base scenario changed); drop --resume to start over"
                )
            for tmp in self.dir.glob(".*.tmp-*"):
                tmp.unlink()
            return self.done()
        if self.dir.exists():
            shutil.rmtree(self.dir)
        self.dir.mkdir(parents=True)
        tmp = mpath.with_name(".manifest.json.tmp")
        tmp.write_text(json.dumps(self.manifest, indent=1))
        os.replace(tmp, mpath)
        return set()

    def traj_path(self, c: int) -> Path:
        return self.dir / f"traj-{c:06d}.parquet"

    @property
    def trajectories_path(self) -> Path:
        """Where the recorded trials' trajectories go: ``results.trajectories.parquet``."""
        return self.out.with_name(self.out.stem + ".trajectories.parquet")

    def write(self, c: int, table: pa.Table, traj: pa.Table | None = None) -> None:
        """Write chunk c (its trajectories first: a chunk file means all of it is there)."""
        if traj is not None:
            _atomic_write_table(traj, self.traj_path(c))
        _atomic_write_table(table, self.chunk_path(c))

    def assemble(self) -> None:
        """Concatenate every chunk in order into OUT (atomically), then remove the folder."""
        meta = {METADATA_KEY: json.dumps(sweep_metadata(self.plan), sort_keys=True).encode()}
        tmp = self.out.with_name(f".{self.out.name}.tmp-{os.getpid()}")
        writer = None
        try:
            with open(tmp, "wb") as f:
                for c in range(self.plan.n_chunks):
                    table = pq.read_table(self.chunk_path(c))
                    table = table.replace_schema_metadata(meta)
                    if writer is None:
                        writer = pq.ParquetWriter(f, table.schema)
                    writer.write_table(table)
                writer.close()
                writer = None
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.out)
        finally:
            if writer is not None:
                writer.close()
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        trajs = sorted(self.dir.glob("traj-*.parquet"))
        if trajs:
            table = pa.concat_tables(pq.read_table(p) for p in trajs)
            _atomic_write_table(table, self.trajectories_path, meta)
        shutil.rmtree(self.dir)


def sweep_metadata(plan: SweepPlan) -> dict:
    """What is stored in the result file's schema metadata under ``losavoid.sweep``."""
    from losavoid import __version__
    from losavoid.units import SUMMARY_UNITS, result_units

    return {
        "digest": plan.digest,
        "spec": plan.spec.model_dump(mode="json"),
        "base_scenario": plan.base,
        "n_trials": plan.n_trials,
        "n_points": plan.n_points,
        "parameters": [a.name for a in plan.axes],
        "units": result_units([a.name for a in plan.axes] + list(SUMMARY_UNITS)),
        "losavoid_version": __version__,
        "seed_rule": "trial i: SeedSequence(seed, spawn_key=(i,)); draws from default_rng of it",
    }


def read_sweep_metadata(path: str | Path) -> dict | None:
    """The ``losavoid.sweep`` metadata of a result file (None if absent)."""
    meta = pq.read_schema(path).metadata or {}
    raw = meta.get(METADATA_KEY)
    return json.loads(raw) if raw else None


__all__ = ["METADATA_KEY", "ChunkStore", "read_sweep_metadata", "sweep_metadata"]
