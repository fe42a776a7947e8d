"""The ``robot`` command's preflight options: ``--start-tolerance``, ``--arena``, the link's
budget warning (``losavoid.robot.preflight`` holds the checks themselves)."""

from __future__ import annotations

import math

from losavoid.cli.errors import fail, warn
from losavoid.robot import preflight


def start_tolerance(text: str) -> tuple[float, float] | None:
    """``M,DEG`` -> (m, rad), or None for ``off``; exit 2 with one line otherwise."""
    if text.strip().lower() == "off":
        return None
    try:
        m, deg = (float(v) for v in text.split(","))
    except ValueError:
        fail(f"--start-tolerance: {text!r}: expected M,DEG (e.g. 0.3,20) or off")
    if not (math.isfinite(m) and math.isfinite(deg) and m > 0 and 0 < deg <= 180):
        fail(f"--start-tolerance: {text!r}: needs M > 0 and 0 < DEG <= 180")
    return m, math.radians(deg)


def arena(text: str | None, margin: float):
    """The geofence of ``--arena`` (None without it); exit 2 with one line on a bad one."""
    if not (math.isfinite(margin) and margin >= 0):
        fail(f"--arena-margin: must be >= 0 (got {margin})")
    if text is None:
        return None
    try:
        return preflight.Geofence.parse(text, margin)
    except ValueError as err:
        fail(str(err))


def warn_arena(fence, scenario, duration: float | None) -> None:
    """Warn without a fence, or when the scenario's simulated path leaves it."""
    if fence is None:
        warn("no --arena: the robot is not fenced in (leaving the arena will not stop it)")
        return
    from losavoid.runs import run_scenario

    sc = scenario if duration is None else scenario.model_copy(update={"duration": duration})
    traj = run_scenario(sc).trajectory
    if not fence.contains_path(traj["x"], traj["y"]):
        warn(
            f"{scenario.name}: the simulated run reaches x {traj['x'].min():.1f} .. "
            f"{traj['x'].max():.1f}, y {traj['y'].min():.1f} .. {traj['y'].max():.1f} m, "
            f"beyond the --arena (less its {fence.margin:g} m margin): the robot will be "
            "stopped at the fence"
        )


def warn_link_budget(url: str, rate: float, key: bytes | None) -> None:
    """Warn when the link's baud cannot carry CMD_VEL at ``rate`` and the firmware's TELEM."""
    from losavoid_fw import config as fw_config

    budget = preflight.link_budget(url, rate, fw_config.LOOP["telem_period_ms"], key)
    if msg := budget.warning():
        warn(f"--link: {msg}")
