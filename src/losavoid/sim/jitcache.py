"""numba's on-disk cache, made to notice edits anywhere in losavoid.

numba keys a cached kernel on the source of the file that defines it, and on
nothing else: the engine kernel compiles the law, path, model and sensor
functions of other modules, and an edit to one of them would be served the
stale machine code. Importing this module puts two cache locators first in
the list numba consults (``numba.core.caching.CacheImpl._locator_classes``)
that stamp every function of this package with a hash of all of the package's
sources instead, so any edit recompiles, and an unchanged tree reuses the cache.
The cache stays where numba puts it (``NUMBA_CACHE_DIR``, else ``__pycache__``
beside the module, else the user's cache directory). ``NUMBA_CACHE_LOCATOR_CLASSES``, if
set, replaces numba's list and with it this stamping.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

from numba.core.caching import (
    CacheImpl,
    InTreeCacheLocator,
    UserProvidedCacheLocator,
    UserWideCacheLocator,
)

PACKAGE_DIR = Path(__file__).resolve().parent.parent


def source_stamp(root: Path) -> str:
    """SHA-256 over the relative path and content of every ``.py`` file under ``root``."""
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(b"\0")
        h.update(path.read_bytes())
    return h.hexdigest()


@lru_cache(maxsize=1)
def package_source_stamp() -> str:
    """The stamp of this package's sources (computed once per process)."""
    return source_stamp(PACKAGE_DIR)


def _in_package(py_file: str) -> bool:
    try:
        return Path(py_file).resolve().is_relative_to(PACKAGE_DIR)
    except OSError:
        return False


class _PackageStamp:
    def get_source_stamp(self) -> str:
        return package_source_stamp()

    @classmethod
    def from_function(cls, py_func, py_file):
        if not _in_package(py_file):
            return None
        return super().from_function(py_func, py_file)


class PackageUserDirLocator(_PackageStamp, UserProvidedCacheLocator):
    """``NUMBA_CACHE_DIR`` set: cache there, stamped with the package hash."""


class PackageInTreeLocator(_PackageStamp, InTreeCacheLocator):
    """Cache in ``__pycache__`` beside the module, stamped with the package hash."""


class PackageUserWideLocator(_PackageStamp, UserWideCacheLocator):
    """``__pycache__`` not writable (a read-only install): the user's cache, same stamp."""


# numba's order (its user directory, in tree, user-wide), ahead of numba's own locators, so
# that no fallback ends at a locator stamped with one file only
for _cls in reversed((PackageUserDirLocator, PackageInTreeLocator, PackageUserWideLocator)):
    if _cls not in CacheImpl._locator_classes:
        CacheImpl._locator_classes.insert(0, _cls)
