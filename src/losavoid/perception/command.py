"""``losavoid run SCENARIO --camera CONFIG``: the pieces the command line calls.

:func:`camera_run` loads the configuration, makes the scenario camera-ready (obstacles of
radius 0 get the target's radius; ``los`` becomes ``los-size``: each change a warning
line) and runs :func:`~losavoid.perception.loop.run_camera`. :func:`camera_files` writes
``camera.png`` (frames with their detections, and the detections, misses and bearings over
time) into the run's staged folder. :func:`calibrate_command` is ``losavoid calibrate``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from losavoid import cliopts
from losavoid.perception.config import load_camera_config
from losavoid.perception.loop import CameraLog, resize_obstacles, run_camera, size_law


class CameraRunError(ValueError):
    """The camera run cannot start; the message is one line."""


def camera_run(scenario, config_source: str, seed: int = 0):
    """``(Run, CameraLog, warnings)`` of ``scenario`` with the camera of ``config_source``."""
    from losavoid.perception.camera import CalibrationError
    from losavoid.perception.config import CameraConfigError

    try:
        config, base = load_camera_config(config_source)
        scenario, notes = resize_obstacles(scenario, config.target.radius)
        scenario, more = size_law(scenario)
        run, log = run_camera(scenario, config, seed=seed, base=base)
    except (CameraConfigError, CalibrationError, ValueError) as err:
        raise CameraRunError(f"--camera: {err}") from None
    return run, log, notes + more


def camera_files(log: CameraLog, run, fmt: str = "png", dpi: int = 100):
    """A ``save_run`` hook writing ``camera.{fmt}`` into the staged folder; returns its names."""

    def write(stage: Path) -> list[str]:
        import matplotlib.pyplot as plt

        from losavoid.viz.camera_plots import plot_camera
        from losavoid.viz.figures import save_figure

        fig = plot_camera(log, run)
        try:
            save_figure(fig, stage / f"camera.{fmt}", dpi=dpi)
        finally:
            plt.close(fig)
        return [f"camera.{fmt}"]

    return write


def calibrate_command(
    images: Annotated[str, typer.Argument(help="folder of chessboard images, or a video file")],
    pattern: Annotated[str, typer.Option(help="inner corners, COLUMNSxROWS")] = "9x6",
    square: Annotated[
        float,
        typer.Option(
            help="side of a chessboard square, m", callback=cliopts.bounded(0.0, 10.0, lo_open=True)
        ),
    ] = 0.025,
    out: Annotated[Path, typer.Option(help="calibration file to write")] = Path("camera.yaml"),
) -> None:
    """Calibrate a camera from chessboard views (OpenCV) and write its calibration file."""
    from losavoid.clierrors import fail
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


__all__ = ["CameraRunError", "calibrate_command", "camera_files", "camera_run"]
