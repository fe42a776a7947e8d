"""Output targets: checked before the work starts, locked while written, swapped in whole.

* :func:`output_lock` takes an exclusive lock on an ``--out`` target for the whole
  command, so a second run or sweep onto the same target is refused at once (one line,
  naming the process that holds it) instead of mixing files with it. The lock is an
  ``flock`` on ``.NAME.lock`` beside the target: the operating system releases it when
  the process ends, however it ends, and the file is removed on release.
* :func:`check_folder_target` / :func:`check_file_target`: ``--out`` onto a file
  where a folder is wanted (or the reverse), or in a folder that cannot be written,
  is an :class:`OutputError` before anything is computed.
* :func:`staged_folder` writes a run's folder under a temporary name and swaps it in
  whole, so a folder is one run's files, never a mix of two (no stale ``run.gif``
  beside new data), and a failed write leaves the previous folder as it was.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from losavoid.io.atomic import fsync_dir


class OutputError(ValueError):
    """An output that cannot be written; the message is one line naming the path."""


def os_problem(err: OSError, path: Path | str) -> OutputError:
    """An OSError as one line: ``PATH: cannot write: REASON``."""
    reason = err.strerror or str(err)
    if err.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT):
        reason += " (the disk is full or a file size limit was hit)"
    return OutputError(f"{path}: cannot write: {reason}")


def lock_path(target: Path) -> Path:
    return target.parent / f".{target.name}.lock"


@contextlib.contextmanager
def output_lock(target: str | Path) -> Iterator[Path]:
    """Hold an exclusive lock on ``target`` (created parent folders included).

    Raises :class:`OutputError` if another process holds it or the folder cannot be
    written. Re-checks after locking that the lock file is still the one on disk,
    so removing it on release cannot let two processes in.
    """
    target = Path(target)
    lock = lock_path(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise os_problem(err, target.parent) from None
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as err:
            raise os_problem(err, target) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise OutputError(
                f"{target}: another losavoid process (pid {holder}) is writing it; "
                "wait for it to finish or choose another --out"
            ) from None
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # the holder removed it just before we locked: take the new one
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield target
    finally:
        with contextlib.suppress(FileNotFoundError):
            lock.unlink()
        os.close(fd)


def check_file_target(target: Path) -> None:
    """``target`` must not be a folder, and its folder must be a folder."""
    if target.is_dir():
        raise OutputError(f"{target}: is a folder; --out names a file here")
    for parent in target.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"{target}: {parent} is a file, not a folder")
            break


def check_folder_target(target: Path, ours: frozenset[str] | set[str] | None = None) -> None:
    """``target`` must be a folder or not exist; with ``ours``, hold only those names.

    A folder that is replaced whole must not hold anything else: it would be lost.
    """
    if target.exists() and not target.is_dir():
        raise OutputError(f"{target}: is a file; --out names a folder here")
    for parent in target.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"{target}: {parent} is a file, not a folder")
            break
    if ours is not None and target.is_dir():
        foreign = sorted(p.name for p in target.iterdir() if p.name not in ours)
        if foreign:
            shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
            raise OutputError(
                f"{target}: holds files that are not a run's ({shown}); "
                "choose a new or empty folder for --out"
            )


@contextlib.contextmanager
def staged_folder(target: str | Path) -> Iterator[Path]:
    """Yield an empty staging folder; on success it replaces ``target`` whole.

    On an exception the staging folder is removed and ``target`` is untouched. OSErrors
    (a full disk, a read-only folder) become one-line :class:`OutputError` s. Hold
    :func:`output_lock` on ``target`` around this: the swap is two renames.
    """
    target = Path(target)
    stage = target.with_name(f".{target.name}.staging-{os.getpid()}")
    old = target.with_name(f".{target.name}.old-{os.getpid()}")
    try:
        shutil.rmtree(stage, ignore_errors=True)
        stage.mkdir(parents=True)
        yield stage
        for f in stage.iterdir():
            _fsync_file(f)
        if target.exists():
            os.rename(target, old)
            try:
                os.rename(stage, target)
            except OSError:
                os.rename(old, target)
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(stage, target)
        fsync_dir(target.parent)
    except OSError as err:
        raise os_problem(err, target) from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _fsync_file(path: Path) -> None:
    if path.is_file():
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
