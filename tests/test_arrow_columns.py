"""numpy <-> Arrow columns without pandas: the same arrays as pyarrow's own conversion."""

import subprocess
import sys

import numpy as np
import pyarrow as pa
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from losavoid.io.arrow_columns import arrow_to_numpy, numpy_to_arrow

DTYPES = st.sampled_from([np.float64, np.float32, np.int64, np.int32, np.uint64, np.bool_])


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(DTYPES, st.integers(0, 300)), st.integers(0, 3))
def test_numpy_to_arrow_equals_pyarrow(values, step):
    values = values[:: step + 1]  # strided views too
    got, want = numpy_to_arrow(values), pa.array(values)
    assert got.type == want.type and len(got) == len(want) and got.null_count == 0
    assert got.equals(want) or np.array_equal(got.to_numpy(), want.to_numpy(), equal_nan=True)
    if values.dtype != np.bool_:
        np.testing.assert_array_equal(arrow_to_numpy(got), values)


@settings(max_examples=100, deadline=None)
@given(hnp.arrays(np.int64, st.integers(1, 100)), st.integers(0, 50), st.integers(1, 4))
def test_arrow_to_numpy_of_slices_and_chunks(values, start, parts):
    chunked = pa.chunked_array([pa.array(values)[start:]] * parts)
    want = np.concatenate([values[start:]] * parts)
    np.testing.assert_array_equal(arrow_to_numpy(chunked), want)


def test_a_column_with_nulls_goes_through_pyarrow():
    col = pa.array([1, None, 3], type=pa.int64())
    assert np.isnan(arrow_to_numpy(col)[1])


def test_a_sweep_chunk_never_imports_pandas(tmp_path):
    """Writing and assembling a sweep's chunks costs no pandas import (0.2 s per process)."""
    spec = tmp_path / "sweep.yaml"
    spec.write_text(
        "name: tiny\nbase: thesis-1\ntrials: 6\nseed: 1\nchunk_size: 3\n"
        "axes:\n  avoidance.gain: {values: [1.0, 2.0]}\n"
    )
    code = (
        "import sys\n"
        "from losavoid.experiments.sweep import load_plan, run_sweep\n"
        f"run_sweep(load_plan({str(spec)!r}), {str(tmp_path / 'out.parquet')!r}, progress=False)\n"
        "assert 'pandas' not in sys.modules, 'pandas was imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
    assert (tmp_path / "out.parquet").is_file()
