"""Tiny sweep specs shared by the sweep tests (short durations, few trials); no tests here."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import yaml

TINY = {
    "name": "tiny",
    "base": "thesis-4",
    "fixed": {
        "duration": 2.0,
        "sensor.bearing_noise": 0.05,
        "obstacles.0.collision_time": 2.0,
    },
    "axes": {
        "obstacles.0.speed_ratio": {"values": [0.5, 1.0]},
        "avoidance.gain": {"values": [1.0, 2.0]},
        "obstacles.0.miss_distance": {"uniform": {"low": -0.4, "high": 0.4}},
    },
    "trials": 6,
    "seed": 11,
    "chunk_size": 5,
}


def write_spec(folder: Path, name: str = "sweep.yaml", **changes) -> Path:
    data = {**TINY, **changes}
    path = Path(folder) / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def read_sorted(path: Path) -> pd.DataFrame:
    return pd.read_parquet(path).sort_values("trial").reset_index(drop=True)
