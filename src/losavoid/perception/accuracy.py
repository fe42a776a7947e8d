"""Accuracy of a detector on rendered images against the true bearing and size.

:func:`accuracy_sweep` renders the target over a grid of distances, bearings, motion blurs
and noise levels (a robot at the origin facing +x, the camera at its centre), runs the
detector on each image and returns one row per image: the truth, the error of the
bearing (rad) and of the size (rad), or NaN where the detector found nothing.
:func:`rms_table` summarises rows per (blur, noise) cell. The figures are errors in
*pixels* too (``* fx``): a detector that locates edges to a fraction of a pixel gives
errors of that fraction of ``1 / fx`` rad, whatever the camera.
"""

from __future__ import annotations

import math
from itertools import product

import numpy as np

from losavoid.perception.camera import CameraMount, PinholeCamera
from losavoid.perception.render import Faults, Renderer, Target


def true_size(target: Target, distance: float) -> float:
    """The size (rad) a detector should report for ``target`` with its centre ``distance`` m off."""
    if target.kind == "disc":
        return 2.0 * math.asin(min(target.radius / distance, 1.0))
    return 2.0 * math.atan(0.5 * target.marker_side / distance)


def accuracy_sweep(
    camera: PinholeCamera,
    target: Target,
    detector,
    distances,
    bearings,
    blurs=(0.0,),
    noises=(0.0,),
    seed: int = 0,
) -> list[dict]:
    """One row per rendered image: the cell, the truth and the detector's errors (rad)."""
    renderer = Renderer(camera, target, seed=seed)
    mount = CameraMount()
    rows = []
    for d, b, blur, noise in product(distances, bearings, blurs, noises):
        img = renderer.render(
            (d * math.cos(b), d * math.sin(b)), (0.0, 0.0, 0.0), mount, 0.0,
            Faults(blur=blur, noise=noise),
        )  # fmt: skip
        det = detector.detect(img)
        size = true_size(target, d)
        rows.append(
            {
                "distance": d,
                "bearing": b,
                "blur": blur,
                "noise": noise,
                "size": size,
                "detected": det is not None,
                "bearing_error": math.nan if det is None else det.bearing - b,
                "size_error": math.nan if det is None else det.size - size,
            }
        )
    return rows


def rms_table(rows: list[dict], fx: float) -> list[dict]:
    """Per (blur, noise) cell: n, detection rate, RMS bearing and size errors (deg and pixels)."""
    cells = sorted({(r["blur"], r["noise"]) for r in rows})
    out = []
    for blur, noise in cells:
        sel = [r for r in rows if r["blur"] == blur and r["noise"] == noise]
        found = [r for r in sel if r["detected"]]
        be = np.array([r["bearing_error"] for r in found])
        se = np.array([r["size_error"] for r in found])
        rel = np.array([r["size_error"] / r["size"] for r in found])
        rms = lambda a: float(np.sqrt(np.mean(a * a))) if len(a) else math.nan  # noqa: E731
        out.append(
            {
                "blur": blur,
                "noise": noise,
                "n": len(sel),
                "detected": len(found) / max(len(sel), 1),
                "bearing_rms_deg": math.degrees(rms(be)),
                "bearing_rms_px": rms(be) * fx,
                "size_rms_deg": math.degrees(rms(se)),
                "size_rms_px": rms(se) * fx,
                "size_rms_rel": rms(rel),
            }
        )
    return out


__all__ = ["accuracy_sweep", "rms_table", "true_size"]
