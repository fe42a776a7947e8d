"""CLI commands of the robot: ``robot``; ``virtual-robot``, ``sil``, ``replay`` (``cli.rig``)
and ``bringup`` (``cli.bringup``) are registered with it.

Bad input (a URL, a device, a key file, a scenario) ends with one line naming
it and exit code 2; a run that ends in an e-stop exits 1.
"""

from __future__ import annotations

import contextlib
import dataclasses
from pathlib import Path
from typing import Annotated

import typer

from losavoid.cli import option_types
from losavoid.cli import ros2 as ros2_options
from losavoid.cli.errors import fail as _fail
from losavoid.cli.errors import key_or_fail
from losavoid.cli.errors import scenario_or_fail as _scenario


def robot_command(
    scenario: Annotated[str, typer.Option(help="scenario YAML file or built-in name")],
    mocap: Annotated[
        str | None,
        typer.Option(
            help="pose source URL: udp://HOST:PORT, natnet://HOST, vicon://HOST, ... "
            "(losavoid schemes lists them)"
        ),
    ] = None,
    link: Annotated[
        str | None,
        typer.Option(
            help="robot link URL: serial:///dev/X?baud=N, xbee:///dev/X?dest=ADDR, udp://HOST:PORT "
            "(losavoid schemes lists them)"
        ),
    ] = None,
    key_file: Annotated[
        Path | None, typer.Option(help="shared key (hex text) to sign frames with")
    ] = None,
    rate: option_types.ControlRate = 50.0,
    start_delay: option_types.StartDelay = 5.0,
    ttl: option_types.CommandTtl = 0.2,
    max_pose_age: Annotated[
        float, typer.Option(help="s after which a pose is stale", callback=option_types.POSE_AGE)
    ] = 0.2,
    max_pose_lag: Annotated[
        float,
        typer.Option(
            help="s a pose may arrive later than its stream's capture progress allows",
            callback=option_types.POSE_LAG,
        ),
    ] = 0.1,
    robot_id: Annotated[
        int, typer.Option(help="the robot's id on the link (0-255)", callback=option_types.ROBOT_ID)
    ] = 0,
    duration: option_types.ControlDuration = None,
    log: Annotated[Path | None, typer.Option(help="MCAP log to write")] = None,
    stats: Annotated[Path | None, typer.Option(help="JSON file for the run's figures")] = None,
    live: ros2_options.Live = False,
    port: ros2_options.LivePort = 8765,
    ros2: ros2_options.Ros2Url = None,
    start_tolerance: Annotated[
        str, typer.Option(help="M,DEG the robot may stand off the start before ARM, or off")
    ] = "0.3,20",
    arena: Annotated[
        str | None, typer.Option(help="XMIN,YMIN,XMAX,YMAX (m): leaving it e-stops the robot")
    ] = None,
    arena_margin: Annotated[
        float,
        typer.Option(
            help="m kept from the arena's edges", callback=option_types.bounded(0.0, 100.0)
        ),
    ] = 0.3,
    camera: Annotated[
        str | None,
        typer.Option(
            help="obstacle from a camera (usb://0, video:///file, images:///folder or a plain "
            "index/path; losavoid schemes), "
            "pose from odometry and gyro: no --mocap"
        ),
    ] = None,
    camera_config: Annotated[
        str, typer.Option(help="camera YAML (docs/camera.md) or 'default'")
    ] = "default",
    camera_timeout: Annotated[
        float,
        typer.Option(
            help="s without a new camera frame before the robot stops",
            callback=option_types.bounded(0.0, 60.0, lo_open=True),
        ),
    ] = 0.5,
) -> None:
    """Drive a robot through a scenario: motion capture in, signed velocity commands out.

    Stands still for --start-delay s, ARMs, then runs the scenario's controller
    at --rate Hz until its duration; e-stops on Ctrl-C, a stale pose, lost
    telemetry or any fault.
    """
    from losavoid.robot.freshness import FreshnessRules
    from losavoid.robot.runtime import RuntimeConfig

    sc = _scenario(scenario)
    key = key_or_fail(key_file)
    from losavoid.cli import preflight_options

    tolerance = preflight_options.start_tolerance(start_tolerance)
    fence = preflight_options.arena(arena, arena_margin)
    run = _RobotRun(
        config=RuntimeConfig(
            rate=rate,
            start_delay=start_delay,
            ttl=ttl,
            max_pose_age=max_pose_age,
            duration=duration,
            start_tolerance=tolerance,
            arena=fence,
        ),
        rules=FreshnessRules(max_lag=max_pose_lag),
        robot_id=robot_id,
        live_port=port if live else None,
    )
    with _locked_targets(log, stats):  # --log and --stats checked (and held) before any work
        if ros2 is not None:  # ROS 2 topics as pose source and command sink (ros2_robot)
            if mocap is not None or link is not None or camera is not None:
                _fail("--ros2: give no --mocap, --link or --camera (ROS 2 is both pose and link)")
            settings = ros2_options.settings(ros2)
            runtime, result = ros2_options.run_ros2(
                sc,
                run.config,
                settings,
                log,
                run.live_port,
                run.rules,
                before_run=lambda: preflight_options.warn_arena(fence, sc, duration),
            )
            return report_run(sc, runtime, result, rate, stats)
        if camera is not None:  # losavoid.robot.camera_runtime: no motion capture
            if mocap is not None or link is None:
                _fail("--camera: give --link and no --mocap (the pose comes from odometry)")
            camera_args = (camera, camera_config, camera_timeout)
            _drive(sc, key, run, None, link, log, stats, camera_args)
            return None
        if mocap is None or link is None:
            _fail("--mocap and --link: both needed (or --ros2, or --camera)")
        _drive(sc, key, run, mocap, link, log, stats)


@dataclasses.dataclass(frozen=True)
class _RobotRun:
    config: object
    rules: object
    robot_id: int
    live_port: int | None


@contextlib.contextmanager
def _locked_targets(*files: Path | None):
    """Each output file checked (not a folder, its folder a folder) and locked, or exit 2."""
    from losavoid.io.outputs import OutputError, check_file_target, output_lock

    with contextlib.ExitStack() as stack:
        try:
            for f in files:
                if f is not None:
                    check_file_target(f)
                    stack.enter_context(output_lock(f))
        except OutputError as err:
            _fail(str(err))
        yield


def _drive(sc, key, run: _RobotRun, mocap, link: str, log, stats, camera_args=None) -> None:
    """The runtime over a serial/XBee/UDP link with poses from ``mocap``, or with the
    obstacle from a camera and the pose from odometry (``camera_args``: source, camera
    configuration, timeout; ``losavoid.robot.camera_runtime``)."""
    from losavoid.robot.links import LinkError, open_link, parse_link_url
    from losavoid.robot.mocap import PoseSourceError, open_pose_source
    from losavoid.robot.runtime import CommandLink, Runtime

    config = run.config
    try:
        parse_link_url(link)  # a bad link URL fails before anything is opened
    except LinkError as err:
        _fail(f"--link: {err}")
    from losavoid.cli import preflight_options

    perception = None
    if camera_args is not None:
        from losavoid.robot.camera_runtime import open_perception

        try:
            perception = open_perception(sc, *camera_args)
        except ValueError as err:
            _fail(str(err))
        poses = perception.pose
    else:
        try:
            poses = open_pose_source(mocap)
        except PoseSourceError as err:
            _fail(f"--mocap: {err}")
        poses.rules = run.rules
    try:
        raw = open_link(link)
    except LinkError as err:
        poses.close()
        if perception is not None:
            perception.close()
        _fail(f"--link: {err}")
    writer = None
    try:
        if log is not None or run.live_port is not None:
            writer = ros2_options.open_log(log, sc, run.live_port)
        preflight_options.warn_link_budget(link, config.rate, key)  # all accepted: warnings
        preflight_options.warn_arena(config.arena, sc, config.duration)
        runtime = Runtime(
            sc, poses, CommandLink(raw, key, robot=run.robot_id), config, log=writer,
            perception=perception,
        )  # fmt: skip
        result = runtime.run()
    finally:
        raw.close()
        poses.close()
        if perception is not None:
            perception.close()
        if writer is not None:
            writer.close()
    report_run(sc, runtime, result, config.rate, stats)


def report_run(sc, runtime, result, rate: float, stats: Path | None) -> None:
    """Print the run's figures (and write them to ``stats``); exit 1 unless it completed."""
    raw = runtime.link.link  # the serial/XBee/UDP link, or the ROS 2 link's state
    figures = {
        "status": result.status,
        "reason": result.reason,
        **result.figures(rate),
        "t0_monotonic": runtime.t0,
        "t_end": result.t_end,
        "t_arm": result.t_arm,
        "ttl": runtime.config.ttl,
        "max_pose_age": runtime.config.max_pose_age,
        "pose_refused": getattr(runtime.poses, "refused_counts", lambda: {})(),
        "min_range": result.min_range if result.min_range != float("inf") else None,
        "pc_rejected": dict(runtime.link.receiver.counts),
        "link_stats": dict(getattr(raw, "stats", {})),  # XBee: tx_status_* per radio status
        "link_last_error": getattr(raw, "last_error", ""),
        "sent": dict(runtime.link.sent),
    }
    if stats is not None:
        from losavoid.io.atomic import write_json

        write_json(stats, figures)
    typer.echo(
        f"{sc.name}: {result.status}{' (' + result.reason + ')' if result.reason else ''}; "
        f"{result.ticks} ticks, {result.overruns} overruns"
        + (
            f", jitter p99 {figures['jitter_p99'] * 1e3:.2f} ms, "
            f"latency p99 {figures['latency_p99'] * 1e3:.2f} ms"
            if "latency_p99" in figures
            else ""
        )
    )
    if result.status != "completed":
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    """Add ``virtual-robot``, ``robot``, ``sil``, ``replay`` and ``bringup`` to the app."""
    from losavoid.cli.rig import replay_command, sil_command, virtual_robot_command

    app.command("virtual-robot")(virtual_robot_command)
    app.command("robot")(robot_command)

    app.command("sil")(sil_command)
    app.command("replay")(replay_command)
    from losavoid.cli.bringup import app as bringup_app

    app.add_typer(bringup_app, name="bringup")


__all__ = ["register", "robot_command"]
