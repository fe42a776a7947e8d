"""The one atomic-write helper: what it writes, what a failure leaves; the only one there is."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from losavoid.io import atomic

SRC = Path(atomic.__file__).parent


def test_write_json_is_strict_and_makes_its_folder(tmp_path):
    target = tmp_path / "a" / "b" / "summary.json"
    atomic.write_json(
        target, {"x": math.nan, "y": np.float64(2.5), "z": np.arange(3), "w": math.inf}
    )
    assert json.loads(target.read_text()) == {"x": None, "y": 2.5, "z": [0, 1, 2], "w": None}
    assert "NaN" not in target.read_text() and "Infinity" not in target.read_text()
    assert [p.name for p in target.parent.iterdir()] == ["summary.json"]  # no temporary left


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "f.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic.atomic_open(target, "w") as f:
        f.write("half")
        raise RuntimeError("killed mid-write")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.txt"]


def test_a_killed_writer_leaves_a_part_that_commit_recovers(tmp_path):
    final = tmp_path / "run.mcap"
    part = atomic.part_name(final)
    part.write_bytes(b"prefix")
    assert atomic.part_files(final) == [part]
    atomic.commit(part, final)
    assert final.read_bytes() == b"prefix" and atomic.part_files(final) == []


@given(
    st.recursive(
        st.floats() | st.integers() | st.text(max_size=5), lambda c: st.lists(c, max_size=4)
    )
)
def test_strict_json_always_dumps_without_nan(value):
    text = atomic.dumps_strict({"v": value})
    json.loads(text)  # strict JSON parses anywhere
    assert "NaN" not in text and "Infinity" not in text


# a temporary name renamed onto a target: only atomic.py does that (outputs.py swaps whole
# staged folders into place, the output rules' own step)
HAND_ROLLED = re.compile(
    r"os\.replace\(|\.replace\(\s*(out|path|target|final)\b|os\.rename\(|mkstemp\("
)


def test_no_hand_rolled_temporary_file_and_rename_outside_the_helper():
    offenders = []
    for path in sorted(SRC.rglob("*.py")):
        if path.name in {"atomic.py", "outputs.py"}:
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if HAND_ROLLED.search(line):
                offenders.append(f"{path.relative_to(SRC)}:{n}: {line.strip()}")
    assert offenders == [], "use losavoid.io.atomic instead:\n" + "\n".join(offenders)
