"""A finished simulation's trajectory to Foxglove: an MCAP file, or a live view played in time.

``losavoid run SCENARIO --mcap FILE`` and ``losavoid run SCENARIO --live`` call
``export_run``; the channels are those of ``losavoid.foxglove.scene``. Steps
are logged at ``log_rate`` Hz of scenario time (every ``stride``-th step of
the simulation, the first and the last step always included).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import Progress

from losavoid.foxglove.scene import SceneLog
from losavoid.runs import Run

DEFAULT_LOG_RATE = 20.0  # Hz of scenario time
DEFAULT_PORT = 8765


def step_indices(n_steps: int, dt: float, log_rate: float) -> np.ndarray:
    """Indices of the trajectory rows logged at ``log_rate`` Hz (first and last always)."""
    if not (log_rate > 0 and math.isfinite(log_rate)):
        raise ValueError(f"log_rate: must be a positive number of Hz, got {log_rate}")
    stride = max(1, round(1.0 / (log_rate * dt)))
    idx = np.arange(0, n_steps, stride)
    if n_steps and idx[-1] != n_steps - 1:
        idx = np.append(idx, n_steps - 1)
    return idx


def play_run(
    run: Run,
    log: SceneLog,
    *,
    log_rate: float = DEFAULT_LOG_RATE,
    speed: float | None = None,
    console: Console | None = None,
) -> int:
    """Log ``run``'s trajectory into ``log``; returns the number of steps logged.

    ``speed``: None logs as fast as possible (an MCAP file); a number plays the
    scenario at that many times real time (1.0 = real time), sleeping between steps.
    """
    if speed is not None and not (speed > 0 and math.isfinite(speed)):
        raise ValueError(f"rate: must be a positive playback factor, got {speed}")
    traj = run.trajectory
    idx = step_indices(len(traj), run.scenario.dt, log_rate)
    n_obs = 0
    while f"obstacle{n_obs}_x" in traj:  # obstacle j's columns: obstacle{j}_x, obstacle{j}_y
        n_obs += 1
    t = traj["t"].to_numpy()
    x, y, h = traj["x"].to_numpy(), traj["y"].to_numpy(), traj["heading"].to_numpy()
    obs = np.stack(
        [traj[[f"obstacle{j}_x", f"obstacle{j}_y"]].to_numpy() for j in range(n_obs)],
        axis=1,
    )  # [steps, M, 2]
    d, eta, lam = traj["d"].to_numpy(), traj["eta"].to_numpy(), traj["lambda"].to_numpy()
    active, near = traj["active"].to_numpy(), traj["nearest"].to_numpy()
    v, w = traj["speed"].to_numpy(), traj["turn_rate"].to_numpy()
    start = time.monotonic()
    with Progress(console=console or Console(stderr=True), transient=True) as bar:
        task = bar.add_task("foxglove" if speed is None else "live", total=len(idx))
        for k in idx:
            if speed is not None:
                wait = start + t[k] / speed - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
            log.log_step(
                t[k],
                (x[k], y[k], h[k]),
                obs[k],
                d[k],
                eta[k],
                bool(active[k]),
                v[k],
                w[k],
                nearest=int(near[k]),
                los=lam[k],
            )
            bar.advance(task)
    return len(idx)


def export_run(
    run: Run,
    mcap: Path | None,
    live: bool,
    port: int = DEFAULT_PORT,
    speed: float = 1.0,
    log_rate: float = DEFAULT_LOG_RATE,
    console: Console | None = None,
    camera_log=None,
) -> Path | None:
    """Write ``mcap`` and/or serve a live view at ``speed`` times real time; returns the MCAP.

    ``camera_log`` (a run with the camera in the loop): its kept frames go to
    ``/camera/image`` and every frame's detection or miss to ``/camera/detection``.
    """
    console = console or Console()
    with SceneLog(run.scenario, mcap, port if live else None) as log:
        if camera_log is not None:
            from losavoid.foxglove.camera import log_camera

            log_camera(log, camera_log)
        if live:
            console.print(
                f"Foxglove live view on ws://127.0.0.1:{log.port} (open a Foxglove WebSocket "
                f"connection); playing {run.scenario.duration:g} s at {speed:g}x"
            )
        play_run(run, log, log_rate=log_rate, speed=speed if live else None, console=console)
    return log.mcap_path
