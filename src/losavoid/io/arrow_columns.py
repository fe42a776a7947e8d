"""numpy columns to Arrow arrays and back without importing pandas.

``pyarrow.array(ndarray)`` asks pandas whether the input is a Series, and so imports pandas
(about 0.2 s) in every process that writes a sweep's chunks, though no pandas object is
anywhere. A numeric column without nulls is one data buffer in Arrow, and a boolean one a
bitmap, so :func:`numpy_to_arrow` builds them with ``pyarrow.Array.from_buffers``: the same
array ``pyarrow.array`` returns (tested), zero-copy for numbers. ``Array.to_numpy`` imports
pandas too; :func:`arrow_to_numpy` reads a numeric column's data buffer instead.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa

_TYPES = {
    np.dtype(np.float64): pa.float64(),
    np.dtype(np.float32): pa.float32(),
    np.dtype(np.int64): pa.int64(),
    np.dtype(np.int32): pa.int32(),
    np.dtype(np.uint64): pa.uint64(),
    np.dtype(np.uint32): pa.uint32(),
}


def numpy_to_arrow(values: np.ndarray) -> pa.Array:
    """A 1-d numeric or boolean numpy array as an Arrow array (no nulls; NaN stays NaN).

    Other dtypes go through ``pyarrow.array``.
    """
    values = np.asarray(values)
    if values.ndim != 1:
        raise ValueError(f"values: need a 1-d array, got shape {values.shape}")
    n = len(values)
    if values.dtype == np.bool_:
        bits = np.packbits(values, bitorder="little")
        return pa.Array.from_buffers(pa.bool_(), n, [None, pa.py_buffer(bits)])
    arrow_type = _TYPES.get(values.dtype.newbyteorder("="))
    if arrow_type is None or not values.dtype.isnative:
        return pa.array(values)
    data = np.ascontiguousarray(values)
    return pa.Array.from_buffers(arrow_type, n, [None, pa.py_buffer(data)])


_DTYPES = {t: d for d, t in _TYPES.items()}


def arrow_to_numpy(column: pa.Array | pa.ChunkedArray) -> np.ndarray:
    """A numeric Arrow column without nulls as a numpy array (a copy); others via ``to_numpy``."""
    chunks = column.chunks if isinstance(column, pa.ChunkedArray) else [column]
    dtype = _DTYPES.get(column.type)
    if dtype is None or any(c.null_count for c in chunks):
        return (
            column.to_numpy(zero_copy_only=False)
            if isinstance(column, pa.Array)
            else column.to_numpy()
        )
    parts = [
        np.frombuffer(c.buffers()[1], dtype=dtype, count=len(c), offset=c.offset * dtype.itemsize)
        for c in chunks
    ]
    return np.concatenate(parts) if parts else np.zeros(0, dtype)


__all__ = ["arrow_to_numpy", "numpy_to_arrow"]
