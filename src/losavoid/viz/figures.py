"""Saving figures: the formats a lab publishes in, resolution, atomic files.

``--format png|pdf|svg`` and ``--dpi`` on the commands that draw figures map onto
:func:`save_figure`. PDF and SVG are vector formats (``dpi`` then only affects
rasterised parts such as heatmaps).
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING

from losavoid.io.atomic import atomic_open

if TYPE_CHECKING:  # the CLI imports FigureFormat; matplotlib loads only when a figure is saved
    from matplotlib.figure import Figure


class FigureFormat(StrEnum):
    """File formats for figures."""

    png = "png"
    pdf = "pdf"
    svg = "svg"


DEFAULT_DPI = 150
"""Dots per inch of every PNG losavoid draws unless ``--dpi`` says otherwise (one default)."""


def save_figure(fig: Figure, path: str | Path, dpi: int = DEFAULT_DPI) -> Path:
    """Save ``fig`` to ``path`` (format from its suffix) via a temporary file and a rename."""
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in FigureFormat.__members__:
        raise ValueError(f"figure path: unknown format {path.suffix!r} (use .png, .pdf or .svg)")
    if dpi <= 0:
        raise ValueError(f"dpi: must be > 0 (got {dpi})")
    with atomic_open(path, "wb") as fh:  # temporary name, then rename
        fig.savefig(fh, format=fmt, dpi=dpi)
    return path
