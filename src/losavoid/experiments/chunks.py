"""The chunk store of a sweep: atomic chunk files, resume, final assembly, result metadata.

Chunks are written atomically (:mod:`losavoid.io.atomic`) into ``OUT.chunks/``
beside ``OUT`` as they finish, so an interrupted sweep leaves only complete
chunks behind, and a resumed one computes only the missing ones. When every
chunk is present they are concatenated in trial order into ``OUT`` (also
atomically) and the chunk folder is removed.

Each chunk file says what it is: its Parquet schema metadata under
``losavoid.chunk`` holds the sweep digest, the chunk index and its trial range
``[first, stop)``. On resume every chunk is checked against that header, its row
count and its ``trial`` column; one that is torn, planted (a copy of another
chunk), renamed or from another sweep is dropped and recomputed, and each such
drop is reported through the store's ``note`` callback. Assembly checks every
chunk again as it reads it, so a chunk changed after the check is refused, never
assembled.
"""

from __future__ import annotations

import contextlib
import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from losavoid.experiments.sweep_spec import SweepSpecError
from losavoid.experiments.trials import SweepPlan
from losavoid.io.arrow_columns import arrow_to_numpy
from losavoid.io.atomic import atomic_open, write_text
from losavoid.io.outputs import os_problem

METADATA_KEY = b"losavoid.sweep"
CHUNK_KEY = b"losavoid.chunk"


# ----------------------------------------------------------------------------- chunk store


def _parquet_options(schema: pa.Schema) -> dict:
    """Dictionary-encode only text columns: drawn floats are all distinct, and encoding them
    costs time and bytes (the standard encounter's result file: 9.1 -> 8.6 MB, written in
    0.034 s instead of 0.083 s)."""
    is_text = (pa.types.is_string, pa.types.is_large_string)
    text = [f.name for f in schema if any(t(f.type) for t in is_text)]
    return {"use_dictionary": text}


def _atomic_write_table(table: pa.Table, path: Path, metadata: dict | None = None) -> None:
    if metadata:
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), **metadata})
    try:
        with atomic_open(path, "wb") as f:
            pq.write_table(table, f, **_parquet_options(table.schema))
    except OSError as err:
        raise os_problem(err, path) from None


class ChunkStore:
    """Complete chunks of one sweep, in ``OUT.chunks/chunk-NNNNNN.parquet``.

    ``note`` receives one line for every chunk dropped (on resume) or discarded
    (a run without resume over an earlier sweep's chunks).
    """

    def __init__(self, out: str | Path, plan: SweepPlan, note: Callable[[str], None] | None = None):
        self.out = Path(out)
        self.plan = plan
        self.dir = self.out.with_name(self.out.name + ".chunks")
        self.note = note or (lambda message: None)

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

    def header(self, c: int) -> dict:
        """What chunk c's files carry under ``losavoid.chunk``."""
        first, stop = self.plan.chunk_bounds(c)
        return {"digest": self.plan.digest, "chunk": c, "first_trial": first, "stop_trial": stop}

    def _header_meta(self, c: int) -> dict:
        return {CHUNK_KEY: json.dumps(self.header(c), sort_keys=True).encode()}

    def _records(self, c: int) -> bool:
        first, stop = self.plan.chunk_bounds(c)
        return any(first <= t < stop for t in self.plan.spec.record)

    def check_chunk(self, c: int) -> str | None:
        """Why chunk c's file is not chunk c of this sweep (None when it is)."""
        path = self.chunk_path(c)
        try:
            meta = pq.read_schema(path).metadata or {}
            trial = pq.read_table(path, columns=["trial"])["trial"].to_numpy()
        except (OSError, pa.ArrowException, KeyError) as err:
            return f"unreadable ({str(err).splitlines()[0][:80]})"
        raw = meta.get(CHUNK_KEY)
        if raw is None:
            return "has no chunk header"
        try:
            found = json.loads(raw)
        except ValueError:
            return "has a damaged chunk header"
        want = self.header(c)
        if found.get("digest") != want["digest"]:
            return f"belongs to another sweep (digest {str(found.get('digest'))[:16]})"
        if found != want:
            return (
                f"is chunk {found.get('chunk')} (trials {found.get('first_trial')}-"
                f"{found.get('stop_trial')}), not chunk {c}"
            )
        if not np.array_equal(trial, np.arange(want["first_trial"], want["stop_trial"])):
            return f"does not hold trials {want['first_trial']}-{want['stop_trial'] - 1} in order"
        if self._records(c):
            try:
                tmeta = pq.read_schema(self.traj_path(c)).metadata or {}
            except (OSError, pa.ArrowException):
                return "lacks its recorded trajectories"
            if tmeta.get(CHUNK_KEY) != self._header_meta(c)[CHUNK_KEY]:
                return "has trajectories of another chunk"
        return None

    def _chunk_files(self) -> dict[int, Path]:
        found = {}
        if self.dir.is_dir():
            for f in self.dir.glob("chunk-*.parquet"):
                with contextlib.suppress(ValueError, IndexError):
                    found[int(f.stem.split("-")[1])] = f
        return found

    def done(self) -> set[int]:
        """Indices of chunk files present (unchecked; :meth:`prepare` checks them)."""
        return {c for c in self._chunk_files() if 0 <= c < self.plan.n_chunks}

    def prepare(self, resume: bool) -> set[int]:
        """Set up the folder; returns the chunks already complete (only when resuming).

        Resuming keeps the chunks that pass :meth:`check_chunk` and drops the rest
        (each reported through ``note``); a folder of a different sweep is refused.
        Without resume, complete chunks found are discarded, and reported.
        """
        mpath = self.dir / "manifest.json"
        if resume and self.dir.is_dir():
            found = None
            with contextlib.suppress(OSError, ValueError):  # unreadable: the chunks decide
                found = json.loads(mpath.read_text())
            if isinstance(found, dict) and found.get("digest") != self.plan.digest:
                raise SweepSpecError(
                    f"--resume: {self.dir} holds chunks of a different sweep "
                    "(the spec or its base scenario changed); drop --resume to start over"
                )
            for tmp in self.dir.glob(".*.tmp-*"):
                tmp.unlink()
            kept = set()
            for c, path in sorted(self._chunk_files().items()):
                why = self.check_chunk(c) if 0 <= c < self.plan.n_chunks else "is out of range"
                if why is None:
                    kept.add(c)
                    continue
                self.note(f"{path.name} {why}: dropped; it will be recomputed")
                path.unlink()
                with contextlib.suppress(FileNotFoundError):
                    self.traj_path(c).unlink()
            self._write_manifest(mpath)
            return kept
        if self.dir.exists():
            n = len(self._chunk_files())
            if n:
                self.note(
                    f"discarding {n} complete chunk(s) in {self.dir} left by an earlier sweep "
                    "(run with --resume to keep and finish them)"
                )
            shutil.rmtree(self.dir)
        try:
            self.dir.mkdir(parents=True)
        except OSError as err:
            raise os_problem(err, self.dir) from None
        self._write_manifest(mpath)
        return set()

    def _write_manifest(self, mpath: Path) -> None:
        try:
            write_text(mpath, json.dumps(self.manifest, indent=1))
        except OSError as err:
            raise os_problem(err, mpath) from None

    def traj_path(self, c: int) -> Path:
        return self.dir / f"traj-{c:06d}.parquet"

    @property
    def trajectories_path(self) -> Path:
        """Where the recorded trials' trajectories go: ``results.trajectories.parquet``."""
        return self.out.with_name(self.out.stem + ".trajectories.parquet")

    def write(self, c: int, table: pa.Table, traj: pa.Table | None = None) -> None:
        """Write chunk c (its trajectories first: a chunk file means all of it is there)."""
        meta = self._header_meta(c)
        if traj is not None:
            _atomic_write_table(traj, self.traj_path(c), meta)
        _atomic_write_table(table, self.chunk_path(c), meta)

    def _read_checked(self, c: int) -> pa.Table:
        path = self.chunk_path(c)
        try:
            with pq.ParquetFile(path) as file:  # read_table would import pyarrow.dataset, pandas
                table = file.read()
        except (OSError, pa.ArrowException) as err:
            raise SweepSpecError(f"{path}: unreadable while assembling: {err}") from None
        first, stop = self.plan.chunk_bounds(c)
        header = (table.schema.metadata or {}).get(CHUNK_KEY)
        trial = arrow_to_numpy(table["trial"]) if "trial" in table.column_names else None
        if header != self._header_meta(c)[CHUNK_KEY] or not np.array_equal(
            trial, np.arange(first, stop)
        ):
            raise SweepSpecError(
                f"{path}: changed after it was checked (not trials {first}-{stop - 1} of this "
                "sweep); nothing was assembled: run again with --resume"
            )
        return table

    def assemble(self) -> None:
        """Concatenate every chunk in order into OUT (atomically), then remove the folder."""
        from losavoid.units import result_units, schema_with_units

        info = sweep_metadata(self.plan)
        if self.plan.n_chunks:  # the units of the columns the file really has
            info["units"] = result_units(pq.read_schema(self.chunk_path(0)).names)
        meta = {METADATA_KEY: json.dumps(info, sort_keys=True).encode()}
        try:
            with atomic_open(self.out, "wb") as f:
                writer = None
                try:
                    for c in range(self.plan.n_chunks):
                        table = self._read_checked(c).replace_schema_metadata(meta)
                        table = table.cast(schema_with_units(table.schema))  # units per column
                        if writer is None:
                            writer = pq.ParquetWriter(
                                f, table.schema, **_parquet_options(table.schema)
                            )
                        writer.write_table(table)
                finally:
                    if writer is not None:
                        writer.close()
            trajs = sorted(self.dir.glob("traj-*.parquet"))
            if trajs:
                table = pa.concat_tables(
                    pq.read_table(p).replace_schema_metadata(None) for p in trajs
                )
                _atomic_write_table(table, self.trajectories_path, meta)
        except OSError as err:
            raise os_problem(err, self.out) from None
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


__all__ = ["CHUNK_KEY", "METADATA_KEY", "ChunkStore", "read_sweep_metadata", "sweep_metadata"]
