"""Figures of a run, drawn from saved data only (trajectory DataFrame + scenario).

``plot_run`` draws the thesis-style figure: four snapshot panels (path dashed,
robot track blue with a triangle at the robot pointing along its heading, obstacle
track red with a star,
detection and safety circles about the obstacle), d(t) with the safety
distance and detection radius marked, and eta(t) (rad) with the intervals where
avoidance is active shaded and the times the nearest obstacle changes marked
(eta jumps there: it then belongs to another obstacle). Headless (Agg) unless the
caller chose a backend.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib

if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "cairo"):
    matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.markers import MarkerStyle
from matplotlib.patches import Patch
from matplotlib.transforms import Affine2D

from losavoid.paths import path_polyline
from losavoid.scenario import Scenario
from losavoid.scenario_records import path_params

ROBOT_COLOR = "tab:blue"
OBSTACLE_COLOR = "tab:red"


def snapshot_times(traj: pd.DataFrame, scenario: Scenario) -> list[float]:
    """The four panel times (s): the scenario's, else detection, closest approach, return, end."""
    if scenario.snapshots:
        return list(scenario.snapshots)[:4]
    t = traj["t"].to_numpy()
    spans = _intervals(t, traj["active"].to_numpy())
    if not spans:
        return list(np.linspace(t[0], t[-1], 5)[1:])
    on, off = spans[0]
    window = (t >= on) & (t <= off + (off - on) + 5.0)
    t_min = float(t[window][np.argmin(traj["d"].to_numpy()[window])])
    after = max(off, t_min)
    times = [on, t_min, after + (float(t[-1]) - after) / 3.0, float(t[-1])]
    return sorted(times)


def path_points(scenario: Scenario, traj: pd.DataFrame) -> np.ndarray:
    """The reference path as a polyline (m), long enough to cover the run."""
    params = path_params(scenario)
    pts = (
        np.asarray(scenario.path.points, float)
        if scenario.path.kind == "waypoints"
        else (np.zeros((0, 2)))
    )
    extent = float(np.hypot(traj["x"] - traj["x"].iloc[0], traj["y"] - traj["y"].iloc[0]).max())
    extent = max(extent, 1.0) * 1.1 + params.s0 if scenario.path.kind == "line" else extent
    return path_polyline(
        params, pts[:, 0] if len(pts) else pts, pts[:, 1] if len(pts) else pts, extent=extent
    )


def obstacle_columns(traj: pd.DataFrame) -> list[tuple[str, str]]:
    """The trajectory's obstacle position columns, ``obstacle0_x, obstacle0_y``, ... in order."""
    cols = []
    j = 0
    while f"obstacle{j}_x" in traj:
        cols.append((f"obstacle{j}_x", f"obstacle{j}_y"))
        j += 1
    return cols


def heading_marker(heading: float) -> MarkerStyle:
    """A triangle marker pointing along ``heading`` (rad, CCW from +x): the robot and its nose."""
    return MarkerStyle(">", transform=Affine2D().rotate(heading))


def nearest_switches(traj: pd.DataFrame) -> np.ndarray:
    """Times (s) at which the nearest obstacle changes (the sensor then reports another one).

    eta(t) and d(t) jump there: they belong to a different obstacle after the switch.
    """
    if "nearest" not in traj:
        return np.zeros(0)
    nearest = traj["nearest"].to_numpy()
    return traj["t"].to_numpy()[1:][np.diff(nearest) != 0]


def plot_snapshot(
    ax,
    traj: pd.DataFrame,
    scenario: Scenario,
    t: float,
    limits: tuple[float, float, float, float] | None = None,
) -> None:
    """One panel: everything up to time t (s)."""
    upto = traj[traj["t"] <= t + 1e-9]
    path = path_points(scenario, traj)
    if len(path):
        ax.plot(path[:, 0], path[:, 1], "k--", lw=0.8, alpha=0.6, label="path")
    ax.plot(upto["x"], upto["y"], color=ROBOT_COLOR, lw=1.5, label="robot")
    ax.plot(
        upto["x"].iloc[-1],
        upto["y"].iloc[-1],
        ls="none",
        marker=heading_marker(float(upto["heading"].iloc[-1])),
        color=ROBOT_COLOR,
        ms=12,
    )
    for j, (cx, cy) in enumerate(obstacle_columns(traj)):
        ob = scenario.obstacles[j]
        ax.plot(
            upto[cx],
            upto[cy],
            color=OBSTACLE_COLOR,
            lw=1.0,
            alpha=0.7,
            label="obstacle" if j == 0 else None,
        )
        px, py = upto[cx].iloc[-1], upto[cy].iloc[-1]
        ax.plot(px, py, "*", color=OBSTACLE_COLOR, ms=12)
        r = ob.radius
        ax.add_patch(
            plt.Circle(
                (px, py),
                drawable_radius(r + scenario.avoidance.detection_radius, limits),
                fill=False,
                ls=":",
                color="gray",
                lw=0.8,
            )
        )
        ax.add_patch(  # filled, with an edge that stays visible however large the view
            plt.Circle(
                (px, py),
                drawable_radius(r + scenario.safety_distance, limits),
                facecolor=(*matplotlib.colors.to_rgb(OBSTACLE_COLOR), 0.15),
                edgecolor=OBSTACLE_COLOR,
                lw=0.8,
            )
        )
        if r > 0:
            ax.add_patch(
                plt.Circle((px, py), drawable_radius(r, limits), color=OBSTACLE_COLOR, alpha=0.5)
            )
    active = bool(upto["active"].iloc[-1])
    ax.set_title(f"t = {t:.1f} s" + ("  (avoiding)" if active else ""), fontsize=10)
    ax.set_aspect("equal")
    if limits:
        ax.set_xlim(limits[0], limits[1])
        ax.set_ylim(limits[2], limits[3])
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def drawable_radius(r: float, limits: tuple[float, float, float, float] | None) -> float:
    """A circle's radius (m) capped at 10 view spans: it looks the same, and a radius of
    1e300 m would stall the renderer."""
    if limits is None:
        return r
    span = max(limits[1] - limits[0], limits[3] - limits[2], 1e-9)
    return min(r, 10.0 * span)


def _intervals(t: np.ndarray, on: np.ndarray) -> list[tuple[float, float]]:
    edges = np.diff(np.concatenate([[0], on.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True)]


def scene_limits(traj: pd.DataFrame, scenario: Scenario) -> tuple[float, float, float, float]:
    """The snapshots' view (m): the robot's track, and each obstacle where it is near the robot.

    An obstacle is in the view while its centre is within ``2 (R + radius)`` plus the robot's
    own span of the robot (a fast obstacle far away would otherwise squash the encounter into
    a corner); its track beyond that is drawn, clipped at the view's edge.
    """
    rx, ry = traj["x"].to_numpy(), traj["y"].to_numpy()
    xs, ys = [rx], [ry]
    robot_span = max(float(np.ptp(rx)), float(np.ptp(ry)), 1.0)
    for j, (cx, cy) in enumerate(obstacle_columns(traj)):
        ox, oy = traj[cx].to_numpy(), traj[cy].to_numpy()
        near_r = 2.0 * (scenario.avoidance.detection_radius + scenario.obstacles[j].radius)
        near = np.hypot(ox - rx, oy - ry) <= max(near_r, 0.5 * robot_span)
        xs.append(ox[near])
        ys.append(oy[near])
    x, y = np.concatenate(xs), np.concatenate(ys)
    data_span = max(float(np.ptp(x)), float(np.ptp(y)), 1.0)
    pad = min(scenario.avoidance.detection_radius * 0.6, data_span)  # huge radii: not the view
    return x.min() - pad, x.max() + pad, y.min() - pad, y.max() + pad


def snapshot_legend(ax, scenario: Scenario) -> None:
    """The snapshots' legend, one entry per kind of mark as it is drawn."""
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], color="k", ls="--", lw=0.8, alpha=0.6, label="path"),
        Line2D([], [], color=ROBOT_COLOR, lw=1.5, marker=">", ms=8, label="robot (nose)"),
        Line2D([], [], color=OBSTACLE_COLOR, lw=1.0, marker="*", ms=10, label="obstacle"),
        Patch(
            facecolor=(*matplotlib.colors.to_rgb(OBSTACLE_COLOR), 0.15),
            edgecolor=OBSTACLE_COLOR,
            label=f"safety distance {scenario.safety_distance:g} m",
        ),
        Line2D(
            [], [], color="gray", ls=":", lw=0.8,
            label=f"detection radius {scenario.avoidance.detection_radius:g} m",
        ),
    ]  # fmt: skip
    ax.legend(handles=handles, loc="best", fontsize=9, framealpha=0.85)


def _outcome(summary: dict) -> str:
    faults = summary.get("faults") or []
    if faults:  # a run that stopped on a fault: its separation says nothing about the law
        f = faults[0]
        return f"STOPPED: {f['kind']} at t = {f['t']:.1f} s ({f['detail']})"
    if summary["contact"]:
        return "CONTACT (separation <= 0)"
    if summary["safety_violation"]:
        return f"SAFETY VIOLATION (< {summary['safety_distance']:g} m)"
    return "safety distance kept"


ETA_TICKS = (-np.pi, -0.5 * np.pi, 0.0, 0.5 * np.pi, np.pi)
ETA_LABELS = ("-pi", "-pi/2", "0", "pi/2", "pi")


def plot_distance(ax, traj: pd.DataFrame, scenario: Scenario) -> None:
    """d(t) (m) with the safety distance and detection radius, avoidance shaded; never clipped."""
    t = traj["t"].to_numpy()
    d = traj["d"].to_numpy()
    ax.plot(t, d, color="k", lw=1.2, label="d(t)")
    ax.axhline(
        scenario.safety_distance,
        color=OBSTACLE_COLOR,
        ls="--",
        label=f"safety distance {scenario.safety_distance:g} m",
    )
    ax.axhline(
        scenario.avoidance.detection_radius,
        color="gray",
        ls=":",
        label=f"detection radius {scenario.avoidance.detection_radius:g} m",
    )
    ax.set_ylabel("separation d (m)")
    ax.set_xlabel("t (s)")
    _shade(ax, t, traj["active"].to_numpy())
    finite = d[np.isfinite(d)]
    top = max(float(finite.max()) if len(finite) else 1.0, scenario.safety_distance) * 1.05
    bottom = min(float(finite.min()) * 1.05, 0.0) if len(finite) else 0.0
    ax.set_ylim(bottom, top)
    handles, _ = ax.get_legend_handles_labels()
    shade = Patch(color="orange", alpha=0.2, label="avoidance active")  # legend entry only
    ax.legend(handles=[*handles, shade], fontsize=9, loc="best")


def plot_eta(ax, traj: pd.DataFrame) -> None:
    """eta(t) in radians (as in every file), ticks at multiples of pi/2, avoidance shaded."""
    t = traj["t"].to_numpy()
    eta = traj["eta"].to_numpy().copy()
    eta[1:][np.abs(np.diff(eta)) > np.pi] = np.nan  # break the line at the +-pi wrap
    ax.plot(t, eta, color=ROBOT_COLOR, lw=1.2, label="eta(t)")
    ax.axhline(0.0, color="k", lw=0.6)
    switches = nearest_switches(traj)
    for n, ts in enumerate(switches):
        ax.axvline(
            ts,
            color="purple",
            ls="-.",
            lw=0.9,
            label="nearest obstacle changes" if n == 0 else None,
        )
    if len(switches):
        ax.legend(fontsize=9, loc="upper right")
    ax.set_yticks(ETA_TICKS, ETA_LABELS)
    ax.set_ylim(-np.pi * 1.05, np.pi * 1.05)
    ax.set_ylabel("eta (rad)")
    ax.set_xlabel("t (s)")
    _shade(ax, t, traj["active"].to_numpy())


def _shade(ax, t: np.ndarray, active: np.ndarray) -> None:
    for a, b in _intervals(t, active):
        ax.axvspan(a, b, color="orange", alpha=0.2, lw=0)
    ax.grid(alpha=0.3)


def mark_faults(ax, summary: dict | None) -> None:
    """Red dashed lines at the e-stops and firmware faults of a robot run, each named."""
    for f in (summary or {}).get("faults") or []:
        ax.axvline(f["t"], color="red", lw=1.2, ls="--")
        ax.annotate(
            f["kind"], (f["t"], 1.0), xycoords=("data", "axes fraction"),
            color="red", fontsize=8, ha="left", va="top", rotation=90,
        )  # fmt: skip


def _title(scenario: Scenario, summary: dict | None) -> str:
    title = scenario.name
    if summary:
        title += (
            f": min separation {summary['min_distance']:.2f} m"
            f" at t = {summary['time_of_min_distance']:.1f} s,"
            f" {_outcome(summary)}"
        )
    return title


def plot_run(
    traj: pd.DataFrame,
    scenario: Scenario,
    summary: dict | None = None,
    times: Sequence[float] | None = None,
) -> Figure:
    """The run figure: 4 snapshots, d(t), eta(t). Returns the Figure (not shown, not saved)."""
    times = list(times) if times is not None else snapshot_times(traj, scenario)
    # Fixed margins, not constrained layout: its pass over every tick label was half the
    # figure's cost (docs/simulation.md, "What a run costs").
    fig = plt.figure(figsize=(15, 8.5))
    grid = fig.add_gridspec(
        2, 3, width_ratios=[1, 1, 1.25], left=0.04, right=0.985, bottom=0.065, top=0.92,
        wspace=0.22, hspace=0.22,
    )  # fmt: skip
    lim = scene_limits(traj, scenario)
    for n, t in enumerate(times[:4]):
        ax = fig.add_subplot(grid[n // 2, n % 2])
        plot_snapshot(ax, traj, scenario, t, lim)
        if n == 0:
            snapshot_legend(ax, scenario)
    ax_d = fig.add_subplot(grid[0, 2])
    plot_distance(ax_d, traj, scenario)
    ax_d.set_xlabel("")
    ax_e = fig.add_subplot(grid[1, 2], sharex=ax_d)
    plot_eta(ax_e, traj)
    for ax in (ax_d, ax_e):
        mark_faults(ax, summary)
    fig.suptitle(_title(scenario, summary), fontsize=12)
    return fig


PANEL_NAMES = ("snapshot-1", "snapshot-2", "snapshot-3", "snapshot-4", "distance", "eta")
"""The separate panels of :func:`plot_panels`, in the composite's order."""


def plot_panels(
    traj: pd.DataFrame,
    scenario: Scenario,
    summary: dict | None = None,
    times: Sequence[float] | None = None,
) -> dict[str, Figure]:
    """The run figure's panels as separate figures (a paper's column width), by name.

    The same drawing as :func:`plot_run`: every snapshot has the legend and the same view.
    """
    times = list(times) if times is not None else snapshot_times(traj, scenario)
    lim = scene_limits(traj, scenario)
    out: dict[str, Figure] = {}
    for n, t in enumerate(times[:4]):
        fig, ax = plt.subplots(figsize=(5, 4.2), constrained_layout=True)
        plot_snapshot(ax, traj, scenario, t, lim)
        snapshot_legend(ax, scenario)
        out[PANEL_NAMES[n]] = fig
    fig, ax = plt.subplots(figsize=(6, 3.5), constrained_layout=True)
    plot_distance(ax, traj, scenario)
    mark_faults(ax, summary)
    ax.set_title(_title(scenario, summary), fontsize=10)
    out["distance"] = fig
    fig, ax = plt.subplots(figsize=(6, 3.5), constrained_layout=True)
    plot_eta(ax, traj)
    mark_faults(ax, summary)
    out["eta"] = fig
    return out
