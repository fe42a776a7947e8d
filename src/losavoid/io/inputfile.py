"""Reading a small input file (scenario, spec, key) safely: a regular file, read with a bound.

``open()`` on a FIFO waits for a writer forever, and ``read()`` on ``/dev/zero`` never ends: an
input path is opened without blocking, must be a regular file, and at most ``limit + 1`` bytes
are read (more means too large). Every problem is one line.
"""

from __future__ import annotations

import os
import stat


class InputFileError(ValueError):
    """An input file that cannot be used; the message is one line without the path."""


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def read_bounded(path: str | os.PathLike, limit: int) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit + 1`` of them.

    Raises :class:`InputFileError` (one line: "does not exist", "is a FIFO ...", "cannot read:
    ...") for anything else; the caller says "too large" when more than ``limit`` came back.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
    except OSError as err:
        raise InputFileError(f"cannot read: {err.strerror or err}") from None
    except ValueError as err:  # a NUL byte in the path
        raise InputFileError(f"cannot read: {err}") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            why = "Is a directory" if stat.S_ISDIR(mode) else f"it is {_kind(mode)}, not a file"
            raise InputFileError(f"cannot read: {why}")
        chunks, got = [], 0
        while got <= limit:
            chunk = os.read(fd, min(1 << 16, limit + 1 - got))
            if not chunk:
                break
            chunks.append(chunk)
            got += len(chunk)
        return b"".join(chunks)
    except OSError as err:
        raise InputFileError(f"cannot read: {err.strerror or err}") from None
    finally:
        os.close(fd)
