"""``losavoid calibrate``: a camera's intrinsics from chessboard images or a video."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from losavoid.cli import option_types


def calibrate_command(
    images: Annotated[str, typer.Argument(help="folder of chessboard images, or a video file")],
    pattern: Annotated[str, typer.Option(help="inner corners, COLUMNSxROWS")] = "9x6",
    square: Annotated[
        float,
        typer.Option(
            help="side of a chessboard square, m",
            callback=option_types.bounded(0.0, 10.0, lo_open=True),
        ),
    ] = 0.025,
    out: Annotated[Path, typer.Option(help="calibration file to write")] = Path("camera.yaml"),
) -> None:
    """Calibrate a camera from chessboard views (OpenCV) and write its calibration file."""
    from losavoid.cli.errors import fail
    from losavoid.io.outputs import OutputError, check_file_target, output_lock
    from losavoid.perception.calibrate import CalibrateError, calibrate_to_file

    try:
        with output_lock(out):
            check_file_target(out)
            result = calibrate_to_file(images, pattern, square, out)
    except (CalibrateError, OutputError) as err:
        fail(str(err))
    except OSError as err:
        fail(f"{out}: cannot write: {err.strerror}")
    c = result.camera
    typer.echo(
        f"{result.used} of {result.seen} views used; RMS reprojection error {result.rms:.3f} px; "
        f"fx {c.fx:.1f}, fy {c.fy:.1f}, cx {c.cx:.1f}, cy {c.cy:.1f} px, "
        f"horizontal field of view {math.degrees(c.horizontal_fov()):.1f} deg"
    )
    typer.echo(f"  wrote {out}")


__all__ = ["calibrate_command", "register"]


def register(app: typer.Typer) -> None:
    """Add ``calibrate`` to the app."""
    app.command("calibrate")(calibrate_command)
