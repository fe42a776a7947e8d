"""``losavoid run SCENARIO --camera CONFIG``: the camera run the command line calls.

:func:`camera_run` loads the configuration, makes the scenario camera-ready (obstacles of
radius 0 get the target's radius; ``los`` becomes ``los-size``: each change a warning
line) and runs :func:`~losavoid.perception.loop.run_camera`. :func:`camera_files` writes
``camera.png`` (frames with their detections, and the detections, misses and bearings over
time) into the run's staged folder.
"""

from __future__ import annotations

from pathlib import Path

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
