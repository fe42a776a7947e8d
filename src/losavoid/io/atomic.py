"""Atomic file writes: every file the tools write goes through here.

A file is written under a temporary name in its own folder (``.NAME.tmp-PID-XXXX.SUFFIX``,
the suffix kept so writers that go by it still work), flushed to disk, then renamed
onto its name with ``os.replace``: a reader sees the old file or the new one, never a
part. A failure removes the temporary file.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

import numpy as np


def temp_name(path: Path) -> Path:
    """A fresh temporary name beside ``path``, with the same suffix."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}-{secrets.token_hex(3)}{path.suffix}")


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (no-op where folders cannot be opened)."""
    with contextlib.suppress(OSError):
        _fsync(folder)


def part_name(path: str | Path) -> Path:
    """The name beside ``path`` of a file written over a long time (a log, a recording).

    ``.NAME.PID.part``: a killed writer leaves it for :func:`part_files` to find; the
    finished file is moved onto ``path`` by :func:`commit`.
    """
    path = Path(path)
    return path.with_name(f".{path.name}.{os.getpid()}.part")


def part_files(path: str | Path) -> list[Path]:
    """The parts of ``path`` left by writers that did not finish, oldest first."""
    path = Path(path)
    return sorted(path.parent.glob(f".{path.name}.*.part"), key=lambda p: p.stat().st_mtime)


def commit(tmp: str | Path, path: str | Path) -> Path:
    """Make the finished temporary file ``tmp`` the file ``path``: fsync, rename, fsync folder."""
    tmp, path = Path(tmp), Path(path)
    _fsync(tmp)
    os.replace(tmp, path)
    fsync_dir(path.parent)
    return path


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path; when the block ends without error it becomes ``path``.

    Write to the yielded path by any means (a library's ``save(path)``); on an
    exception the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    tmp = temp_name(path)
    try:
        yield tmp
        commit(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


@contextlib.contextmanager
def atomic_open(path: str | Path, mode: str = "wb", **kwargs) -> Iterator:
    """``open(...)`` on a temporary name; renamed onto ``path`` when the block succeeds."""
    with atomic_path(path) as tmp, open(tmp, mode, **kwargs) as f:
        yield f
        f.flush()


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    with atomic_open(path, "w", encoding="utf-8") as f:
        f.write(text)
    return Path(path)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_open(path, "wb") as f:
        f.write(data)
    return Path(path)


def write_json(path: str | Path, value: object) -> Path:
    """Write ``value`` as strict JSON (:func:`dumps_strict`) to ``path`` atomically, making its
    folder if needed; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_text(path, dumps_strict(value))


def write_parquet(table, path: str | Path) -> Path:
    """Write a pyarrow Table or a pandas DataFrame to ``path`` (Parquet) atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    if not isinstance(table, pa.Table):
        table = pa.Table.from_pandas(table, preserve_index=False)
    with atomic_open(path, "wb") as f:
        pq.write_table(table, f)
    return Path(path)


def strict_json(value: object) -> object:
    """``value`` with every non-finite float replaced by None (JSON ``null``)."""
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [strict_json(v) for v in value]
    if isinstance(value, np.integer | np.bool_):
        return value.item()
    if isinstance(value, np.ndarray):
        return strict_json(value.tolist())
    return value


def dumps_strict(value: object) -> str:
    """Strict JSON text (no NaN or Infinity), indented, ending in a newline."""
    return json.dumps(strict_json(value), indent=2, allow_nan=False) + "\n"
