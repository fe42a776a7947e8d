"""Parameter records: named parameters for the laws, one ``NamedTuple`` per concern.

Each record (``LosRecord``, ``Limits``, ``FollowerGains``,
``PathParams``, ...) is a ``typing.NamedTuple`` defined once, beside the
function that reads it; those functions read fields by name (``p.gain``),
never by index. The same record serves three places:

* one robot (``losavoid.laws.supervisor.Supervisor``): a NamedTuple of Python
  floats;
* the compiled engine: numba compiles a NamedTuple as a tuple held in
  registers, so a law reads ``p.gain`` as cheaply as a local variable;
* a batch of trials: a numpy structured (packed) array with one field per record field
  (:func:`record_dtype`), i.e. one named column per parameter, which a sweep
  fills column by column (``batch.method["gain"][:] = gains``). The engine turns
  row ``i`` back into the record once per trial with :func:`load`.

Field types are taken from the annotations: ``float`` (float64), ``int``
(int64) and ``bool``.
"""

from __future__ import annotations

from functools import cache
from typing import get_type_hints

import numpy as np
from numba.extending import overload

_DTYPES = {float: np.float64, int: np.int64, bool: np.bool_}


@cache
def record_dtype(cls: type) -> np.dtype:
    """The structured dtype of a NamedTuple record: one field per record field.

    Packed (no padding): a record with a ``bool`` field costs 1 byte for it, not 8, in a
    batch of a million trials; the kernel reads a row once per trial, so alignment does
    not matter for speed.
    """
    ann = get_type_hints(cls)
    return np.dtype([(name, _DTYPES[ann[name]]) for name in cls._fields], align=False)


def record_array(cls: type, rows) -> np.ndarray:
    """A (B,) structured array of ``cls`` from a sequence of records (or plain tuples)."""
    return np.array([tuple(r) for r in rows], dtype=record_dtype(cls))


def filled(cls: type, record, n: int) -> np.ndarray:
    """A (n,) structured array of ``cls`` with every row equal to ``record``."""
    out = np.empty(n, dtype=record_dtype(cls))
    out[:] = tuple(record)
    return out


def load(cls: type, rows: np.ndarray, i: int):
    """Row ``i`` of a structured array ``rows`` as a ``cls`` record (in Python and compiled)."""
    row = rows[i]
    return cls(*(row[name].item() for name in cls._fields))


@overload(load, inline="always")
def _load_compiled(cls, rows, i):
    """The compiled ``load``: one field read per record field, straight into the tuple."""
    names = cls.instance_class._fields
    src = "def impl(cls, rows, i):\n    r = rows[i]\n    return cls({})\n".format(
        ", ".join(f"r.{name}" for name in names)
    )
    scope: dict = {}
    exec(src, scope)  # numba needs the fields spelled out; they come from the record itself
    return scope["impl"]


def store(rows: np.ndarray, i: int, record) -> None:
    """Write a record into row ``i`` of a structured array of its dtype (Python and compiled)."""
    rows[i] = tuple(record)


@overload(store, inline="always")
def _store_compiled(rows, i, record):
    names = record.fields
    body = "".join(f"    r.{name} = record.{name}\n" for name in names)
    scope: dict = {}
    exec(f"def impl(rows, i, record):\n    r = rows[i]\n{body}", scope)
    return scope["impl"]


__all__ = ["filled", "load", "record_array", "record_dtype", "store"]
