"""What a runtime log says, after the run: metrics, a trajectory, the controller re-run, figures.

Desktop side (pandas, matplotlib); the runtime never imports this module.

* ``log_trajectory``: one row per control tick, the columns of a simulated
  run's trajectory (t is scenario time, s after ARM; ``d`` is the measured
  range to the obstacle's surface, m);
* ``log_summary``: the keys ``losavoid run`` reports, computed from that
  trajectory with the simulator's own metric accumulators;
* ``replay_controller``: the same ``Supervisor`` stepped over the logged
  poses and measurements, command by command, against the logged commands;
* ``plot_log``: ``run.png`` (the simulated run's figure) and ``speeds.png``
  (commanded speed and turn rate against those achieved, from motion capture,
  and the firmware's setpoints from TELEM).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from losavoid.io import atomic
from losavoid.robot.log import RunLog


def _num(x) -> float:
    return math.inf if x is None else float(x)


def path_deviation(scenario, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Distance (m) from points (x, y) to the scenario's path (0 for ``path: none``)."""
    p = scenario.path
    if p.kind == "line":
        c, s = np.cos(p.heading), np.sin(p.heading)
        return np.abs(-(x - p.start.x) * s + (y - p.start.y) * c)
    if p.kind == "circle":
        return np.abs(np.hypot(x - p.center.x, y - p.center.y) - p.radius)
    if p.kind == "waypoints":
        pts = np.asarray(p.points, float)
        a, b = pts[:-1], pts[1:]
        ab = b - a
        q = np.stack([x, y], axis=-1)[:, None, :]
        u = np.clip(((q - a) * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
        return np.linalg.norm(q - (a + u[..., None] * ab), axis=-1).min(axis=1)
    return np.zeros_like(np.asarray(x, float))


def log_trajectory(log: RunLog, scenario=None) -> pd.DataFrame:
    """The control ticks as a trajectory (see the module docstring)."""
    rows = []
    for m, c in zip(log.measurements, log.commands, strict=False):
        rows.append(
            {
                "t": m["ts"],
                "x": m["x"],
                "y": m["y"],
                "heading": m["heading"],
                "speed": c["speed"],
                "turn_rate": c["turn_rate"],
                "d": _num(m["range"]),
                "lambda": m["lambda"],
                "eta": m.get("eta", 0.0),
                "active": bool(m.get("active", False)),
                "nearest": 0,
                "obstacle0_x": _num(m.get("ox")),
                "obstacle0_y": _num(m.get("oy")),
            }
        )
    traj = pd.DataFrame(rows)
    if scenario is not None and not traj.empty:
        traj["path_deviation"] = path_deviation(
            scenario, traj["x"].to_numpy(), traj["y"].to_numpy()
        )
    return traj


def log_faults(log: RunLog) -> list[dict]:
    """The run's e-stops and the firmware's first FAULT, in scenario time (s after ARM).

    Each is ``{"t", "kind", "detail"}``; figures mark them (``viz.plots.plot_run``).
    """
    from losavoid.robot.log import FAULT_EVENTS

    t_arm = next((e["t"] for e in log.events if e["kind"] == "armed"), 0.0)
    out = [
        {"t": e["t"] - t_arm, "kind": e["kind"], "detail": e.get("detail", "")}
        for e in log.events
        if e["kind"] in FAULT_EVENTS
    ]
    first = next((m for m in log.telem if m.get("state") == "FAULT"), None)
    if first is not None:
        out.append(
            {"t": first["t"] - t_arm, "kind": "firmware", "detail": f"FAULT {first['fault']}"}
        )
    return sorted(out, key=lambda f: f["t"])


def log_summary(log: RunLog, scenario) -> dict:
    """``losavoid run``'s summary keys for a logged run (None where nothing was logged)."""
    from losavoid.laws.records import record_array
    from losavoid.sim.metrics import Accumulators, finish_metrics, init_metrics, update_metrics

    traj = log_trajectory(log, scenario)
    out = {
        "name": scenario.name,
        "safety_distance": scenario.safety_distance,
        "detection_radius": scenario.avoidance.detection_radius,
        "control_ticks": len(traj),
        "log_truncated": log.truncated,
    }
    out["faults"] = log_faults(log)
    if traj.empty:
        return out | {"min_distance": None, "safety_violation": None, "contact": None}
    t = traj["t"].to_numpy()
    dt = float(np.median(np.diff(t))) if len(t) > 1 else scenario.dt
    acc = init_metrics()
    for row in traj.itertuples():
        acc = update_metrics(
            acc, row.t, row.d, row.active, row.path_deviation, scenario.rejoin_tolerance
        )
    metrics = finish_metrics(
        record_array(Accumulators, [acc]), scenario.safety_distance, dt, scenario.rejoin_tolerance
    )
    for k, v in metrics.items():
        x = v[0].item()
        out[k] = None if isinstance(x, float) and not math.isfinite(x) else x
    return out


def _size(value) -> float:
    """A logged apparent size (rad); None (nothing seen, or a log without sizes) is nan."""
    return math.nan if value is None else float(value)


def replay_controller(log: RunLog, scenario) -> dict:
    """Step the scenario's supervisor over the logged inputs; compare with the logged commands."""
    from losavoid.laws.supervisor import Measurement, Pose, SupervisorState
    from losavoid.robot.runtime import make_supervisor

    sv = make_supervisor(scenario)
    state = SupervisorState()
    dv, dw, matched = [], [], 0
    for m, c in zip(log.measurements, log.commands, strict=False):
        cmd, state = sv.step(
            Pose(m["x"], m["y"], m["heading"]),
            Measurement(m["bearing"], _num(m["range"]), _size(m.get("size"))),
            m["ts"],
            state,
        )
        dv.append(abs(cmd.speed - c["speed"]))
        dw.append(abs(cmd.turn_rate - c["turn_rate"]))
        matched += dv[-1] <= 1e-9 and dw[-1] <= 1e-9
    return {
        "commands": len(dv),
        "matched": int(matched),
        "max_speed_error": max(dv, default=0.0),
        "max_turn_error": max(dw, default=0.0),
    }


def achieved_speeds(log: RunLog, body: str = "robot", window: float = 0.1) -> pd.DataFrame:
    """Speed (m/s) and turn rate (rad/s) of ``body`` from its logged poses: central differences
    over ``window`` s of capture time; t is runtime time (s), the capture clock shifted by the
    median offset between the two."""
    pts = [
        (r["t"], b["capture_t"], b["x"], b["y"], b["yaw"])
        for r in log.poses
        for b in r["bodies"]
        if b["name"] == body and b["valid"]
    ]
    if len(pts) < 3:
        return pd.DataFrame(columns=["t", "speed", "turn_rate"])
    t_rx, tc, x, y, yaw = (np.asarray(c, float) for c in zip(*pts, strict=True))
    yaw = np.unwrap(yaw)
    step = max(1, int(round(window / max(np.median(np.diff(tc)), 1e-6) / 2)))
    i = np.arange(step, len(tc) - step)
    span = tc[i + step] - tc[i - step]
    ok = span > 0
    i, span = i[ok], span[ok]
    speed = np.hypot(x[i + step] - x[i - step], y[i + step] - y[i - step]) / span
    turn = (yaw[i + step] - yaw[i - step]) / span
    t = tc[i] + float(np.median(t_rx - tc))
    return pd.DataFrame({"t": t, "speed": speed, "turn_rate": turn})


def plot_speeds(log: RunLog, t_arm: float):
    """Commanded vs achieved speed and turn rate, against scenario time (s after ARM)."""
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "cairo"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_v, ax_w) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    cmd = pd.DataFrame(log.commands)
    ach = achieved_speeds(log)
    tel = pd.DataFrame(log.telem)
    if not cmd.empty:
        ax_v.step(cmd["ts"], cmd["speed"], where="post", color="tab:blue", label="commanded")
        ax_w.step(cmd["ts"], cmd["turn_rate"], where="post", color="tab:blue", label="commanded")
    if not tel.empty:
        ax_v.plot(
            tel["t"] - t_arm, tel["v_set"], color="tab:green", lw=0.8, label="firmware setpoint"
        )
        ax_w.plot(
            tel["t"] - t_arm, tel["omega_set"], color="tab:green", lw=0.8, label="firmware setpoint"
        )
    if not ach.empty:
        ax_v.plot(ach["t"] - t_arm, ach["speed"], color="tab:red", lw=1.0, label="achieved (mocap)")
        ax_w.plot(
            ach["t"] - t_arm, ach["turn_rate"], color="tab:red", lw=1.0, label="achieved (mocap)"
        )
    ax_v.set_ylabel("speed (m/s)")
    ax_w.set_ylabel("turn rate (rad/s)")
    ax_w.set_xlabel("t (s after ARM)")
    for ax in (ax_v, ax_w):
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
        ax.axvline(0.0, color="k", lw=0.6, ls=":")
    fig.suptitle("commanded vs achieved")
    fig.tight_layout()
    return fig


def plot_log(log: RunLog, scenario, out: Path, summary: dict) -> list[Path]:
    """Write ``run.png`` and ``speeds.png`` into ``out`` (atomically); the paths written."""
    import matplotlib.pyplot as plt

    from losavoid.viz.plots import plot_run

    out = Path(out)
    written = []
    traj = log_trajectory(log, scenario)
    t_arm = next((e["t"] for e in log.events if e["kind"] == "armed"), 0.0)
    figures = []
    if len(traj) > 10:
        figures.append(("run.png", plot_run(traj, scenario, summary)))
    figures.append(("speeds.png", plot_speeds(log, t_arm)))
    for name, fig in figures:
        with atomic.atomic_path(out / name) as tmp:
            fig.savefig(tmp, dpi=100, format="png")
        plt.close(fig)
        written.append(out / name)
    return written
