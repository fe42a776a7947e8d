"""The trajectory file of a run: Parquet with the unit of every column in its schema.

Each field carries ``{"unit": ..., "description": ...}`` metadata, and the schema
carries ``losavoid.units`` (JSON: column -> unit), so a reader (pyarrow, polars,
pandas via pyarrow) finds the units without the docs. Units are SI; angles are
radians, counter-clockwise positive.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from losavoid.io.atomic import atomic_open

TRAJECTORY_COLUMNS: dict[str, tuple[str, str]] = {
    "t": ("s", "time of the step, k dt"),
    "x": ("m", "robot x"),
    "y": ("m", "robot y"),
    "heading": ("rad", "robot heading psi_r, CCW from +x, wrapped to [-pi, pi)"),
    "speed": ("m/s", "commanded speed"),
    "turn_rate": ("rad/s", "commanded turn rate, CCW positive"),
    "d": ("m", "true separation, robot centre to the nearest obstacle's surface"),
    "lambda": ("rad", "true line-of-sight angle to the nearest obstacle"),
    "eta": ("rad", "true eta = wrap(psi_r - (lambda - pi/2)) for the nearest obstacle"),
    "active": ("1", "avoidance active (bool)"),
    "path_deviation": ("m", "distance from the reference path"),
    "nearest": ("1", "index (from 0) of the obstacle the sensor reports"),
}
# the columns a run with the camera in the loop adds (losavoid run --camera)
CAMERA_COLUMNS: dict[str, tuple[str, str]] = {
    "camera_seen": ("1", "a camera detection reached the estimator this step (bool)"),
    "camera_bearing": ("rad", "body-frame bearing the supervisor read (nan: nothing seen)"),
    "camera_size": ("rad", "apparent angular size the supervisor read (nan: nothing seen)"),
    "pan": ("rad", "pan servo angle, CCW (left) positive"),
}
_OBSTACLE = re.compile(r"obstacle(\d+)_([xy])")


def column_unit(name: str) -> tuple[str, str]:
    """``(unit, description)`` of a trajectory column."""
    if name in TRAJECTORY_COLUMNS:
        return TRAJECTORY_COLUMNS[name]
    if name in CAMERA_COLUMNS:
        return CAMERA_COLUMNS[name]
    m = _OBSTACLE.fullmatch(name)
    if m:
        return "m", f"obstacle {m.group(1)} centre {m.group(2)}"
    raise KeyError(f"no unit known for trajectory column {name!r}")


def trajectory_table(df: pd.DataFrame) -> pa.Table:
    """The trajectory as an Arrow table whose fields and schema carry the units."""
    table = pa.Table.from_pandas(df, preserve_index=False)
    fields = []
    units = {}
    for f in table.schema:
        unit, text = column_unit(f.name)
        units[f.name] = unit
        fields.append(f.with_metadata({"unit": unit, "description": text}))
    meta = dict(table.schema.metadata or {})
    meta[b"losavoid.units"] = json.dumps(units).encode()
    return table.cast(pa.schema(fields, metadata=meta))


def write_trajectory(df: pd.DataFrame, path: str | Path) -> Path:
    """Write the trajectory Parquet file atomically (temporary name, then rename)."""
    path = Path(path)
    with atomic_open(path, "wb") as fh:
        pq.write_table(trajectory_table(df), fh)
    return path


def read_units(path: str | Path) -> dict[str, str]:
    """Column -> unit, from a trajectory file's schema metadata."""
    meta = pq.read_schema(path).metadata or {}
    return json.loads(meta[b"losavoid.units"])
