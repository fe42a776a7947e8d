"""A measured error model of the camera pipeline, cheap enough for sweeps.

Rendering and detecting costs milliseconds a frame; a sweep of thousands of trials wants
microseconds. :func:`fit_error_model` bins the rows of
:func:`~losavoid.perception.accuracy.accuracy_sweep` (rendered images through the real
detector) by the target's apparent size in pixels and the motion blur in pixels - the two
things the errors depend on, whatever the camera - and keeps per cell: images ``n``, the
detection rate, the bearing error's mean and standard deviation and the size error's
(pixels: ``* fx`` of the rad). :meth:`ErrorModel.measure` then draws a detection (or a
dropout) for a true bearing and size, the cell's way. ``to_dict``/``from_dict`` keep it as
JSON. The fitted figures are in docs/camera.md (``bench/bench_perception.py``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

SIZE_EDGES_PX = (0.0, 8.0, 16.0, 32.0, 64.0, 128.0, math.inf)


@dataclass(frozen=True)
class ErrorCell:
    """One cell: images, detection rate, bearing and size error mean and std (pixels)."""

    n: int
    detect: float
    bearing_mean: float
    bearing_std: float
    size_mean: float
    size_std: float


@dataclass(frozen=True)
class ErrorModel:
    """Cells by (apparent-size bin, blur); ``blurs`` the fitted blur values (pixels)."""

    detector: str
    size_edges: tuple[float, ...]
    blurs: tuple[float, ...]
    cells: tuple[tuple[ErrorCell, ...], ...]  # [size bin][blur]

    def cell(self, size_px: float, blur_px: float) -> ErrorCell:
        """The cell of a target ``size_px`` wide at ``blur_px`` blur (nearest fitted blur)."""
        i = int(np.clip(np.searchsorted(self.size_edges, size_px, side="right") - 1, 0,
                        len(self.cells) - 1))  # fmt: skip
        j = int(np.argmin(np.abs(np.asarray(self.blurs) - blur_px)))
        return self.cells[i][j]

    def measure(self, bearing: float, size: float, blur_px: float, fx: float, rng):
        """``(bearing, size)`` (rad) as the pipeline would report them, or None (dropout)."""
        c = self.cell(size * fx, blur_px)
        if c.n == 0 or rng.random() >= c.detect:
            return None
        b = bearing + (c.bearing_mean + c.bearing_std * rng.standard_normal()) / fx
        s = size + (c.size_mean + c.size_std * rng.standard_normal()) / fx
        return b, max(s, 0.0)

    def to_dict(self) -> dict:
        """The model as JSON-ready data."""
        return {
            "detector": self.detector,
            "size_edges_px": [e if math.isfinite(e) else None for e in self.size_edges],
            "blurs_px": list(self.blurs),
            "cells": [[c.__dict__ for c in row] for row in self.cells],
        }

    @classmethod
    def from_dict(cls, data: dict) -> ErrorModel:
        """The model ``to_dict`` wrote."""
        edges = tuple(math.inf if e is None else float(e) for e in data["size_edges_px"])
        cells = tuple(tuple(ErrorCell(**c) for c in row) for row in data["cells"])
        return cls(str(data["detector"]), edges, tuple(float(b) for b in data["blurs_px"]), cells)


def fit_error_model(rows: list[dict], fx: float, detector: str,
                    size_edges=SIZE_EDGES_PX) -> ErrorModel:  # fmt: skip
    """Fit the cells from accuracy-sweep rows (every noise level pooled within a cell)."""
    blurs = tuple(sorted({float(r["blur"]) for r in rows}))
    cells = []
    for lo, hi in itertools.pairwise(size_edges):
        row = []
        for blur in blurs:
            sel = [r for r in rows if r["blur"] == blur and lo <= r["size"] * fx < hi]
            found = [r for r in sel if r["detected"]]
            be = np.array([r["bearing_error"] * fx for r in found])
            se = np.array([r["size_error"] * fx for r in found])
            row.append(ErrorCell(
                len(sel), len(found) / len(sel) if sel else 0.0,
                float(be.mean()) if len(be) else 0.0, float(be.std()) if len(be) else 0.0,
                float(se.mean()) if len(se) else 0.0, float(se.std()) if len(se) else 0.0,
            ))  # fmt: skip
        cells.append(tuple(row))
    return ErrorModel(detector, tuple(size_edges), blurs, tuple(cells))


__all__ = ["ErrorCell", "ErrorModel", "fit_error_model"]
