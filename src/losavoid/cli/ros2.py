"""CLI commands over ROS 2: ``sim-ros2`` (and the ROS 2 side of ``robot --ros2``).

Bad input (a scenario, a topic or namespace, a domain id, a rate) ends with one
line naming it and exit code 2.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from losavoid.cli import option_types
from losavoid.cli.errors import REPLACED_OPTIONS
from losavoid.cli.errors import fail as _fail
from losavoid.cli.errors import scenario_or_fail as _scenario

LocalhostFlag = Annotated[
    bool,
    typer.Option(
        "--localhost",
        help="DDS on the loopback interface only (default: ROS 2's discovery, the subnet)",
    ),
]


def _positive(name: str, value: float) -> None:
    if not (value > 0 and value < float("inf")):
        _fail(f"--{name}: must be a positive number (got {value})")


def sim_ros2_command(
    scenario: Annotated[str, typer.Option(help="scenario YAML file or built-in name")],
    out: Annotated[Path, typer.Option(help="folder for summary.json")] = Path("out/sim-ros2"),
    rate: Annotated[
        float, typer.Option(help="pose and odometry publish rate, Hz", callback=option_types.RATE)
    ] = 50.0,
    domain_id: Annotated[
        int | None,
        typer.Option(
            help="ROS 2 domain id (default: ROS_DOMAIN_ID or 0)", callback=option_types.DOMAIN_ID
        ),
    ] = None,
    namespace: Annotated[str, typer.Option(help="ROS 2 namespace for relative topics")] = "",
    cmd_topic: Annotated[str, typer.Option(help="geometry_msgs/Twist commands")] = "/cmd_vel",
    pose_topic: Annotated[str, typer.Option(help="robot PoseStamped")] = "/robot/pose",
    odom_topic: Annotated[str, typer.Option(help="robot nav_msgs/Odometry")] = "/odom",
    cmd_timeout: Annotated[
        float, typer.Option(help="s after which a command lapses", callback=option_types.TIMEOUT)
    ] = 0.5,
    wait_timeout: Annotated[
        float, typer.Option(help="s to wait for the first command", callback=option_types.TIMEOUT)
    ] = 60.0,
    seed: Annotated[
        int, typer.Option(help="seed of the tracking disturbance", callback=option_types.SEED)
    ] = 0,
    mcap: Annotated[Path | None, typer.Option(help="Foxglove channels of the world")] = None,
    live: Annotated[bool, typer.Option(help="serve them on a Foxglove WebSocket")] = False,
    port: Annotated[
        int, typer.Option(help="--live WebSocket port (127.0.0.1)", callback=option_types.PORT)
    ] = 8765,
    localhost: LocalhostFlag = False,
) -> None:
    """Be a ROS 2 robot: the scenario's robot and obstacles in real time over DDS.

    Publishes /robot/pose, /obstacle_j/pose (PoseStamped, frame world), /odom (frame
    odom) and /tf (world -> odom); drives the robot with /cmd_vel (Twist or
    TwistStamped). The scenario clock starts with the first non-zero command; at the
    end OUT/summary.json has the keys of `losavoid run`. Discovery is ROS 2's
    (ROS_AUTOMATIC_DISCOVERY_RANGE, ROS_STATIC_PEERS, ROS_DOMAIN_ID): by default the
    whole subnet sees /cmd_vel, unauthenticated; --localhost keeps it on loopback.
    """
    from rich.console import Console
    from rich.progress import Progress

    from losavoid.rig.sim_ros2 import SimRos2, write_summary
    from losavoid.robot.ros2 import Ros2Error, Ros2Node

    sc = _scenario(scenario)
    for name, value in (("rate", rate), ("cmd-timeout", cmd_timeout)):
        _positive(name, value)
    _positive("wait-timeout", wait_timeout)
    console = Console()
    scene = None
    if mcap is not None or live:
        from losavoid.foxglove.scene import SceneLog, SceneLogError

        try:
            scene = SceneLog(sc, mcap, port if live else None)
        except SceneLogError as err:
            _fail(str(err))
        if live:
            console.print(f"Foxglove live view on ws://127.0.0.1:{scene.port}")
    try:
        node = Ros2Node(domain_id, namespace, localhost)
        sim = SimRos2(
            sc,
            node,
            rate=rate,
            cmd_topic=cmd_topic,
            pose_topic=pose_topic,
            odom_topic=odom_topic,
            cmd_timeout=cmd_timeout,
            seed=seed,
        )
    except Ros2Error as err:
        if scene is not None:
            scene.close()
        _fail(str(err))
    console.print(
        f"sim-ros2 {sc.name}: domain {node.domain_id}, waiting for {node.dds_topic(cmd_topic)} "
        f"(publishing {len(sim.pose_writers)} poses at {rate:g} Hz)"
    )
    try:
        with Progress(console=console, transient=True) as bar:
            task = bar.add_task("scenario time", total=sc.duration)
            summary = sim.run(
                wait_timeout=wait_timeout,
                progress=lambda t: bar.update(task, completed=t),
                scene=scene,
            )
    except TimeoutError as err:
        _fail(str(err), 1)
    except KeyboardInterrupt:
        if sim.world.k > 0:  # keep what ran: the summary up to now, marked as interrupted
            partial = sim.partial_summary()
            _fail(f"interrupted at t = {sim.world.t:.2f} s; wrote {write_summary(partial, out)}", 1)
        _fail("interrupted", 1)
    finally:
        sim.close()
        node.close()
        if scene is not None:
            scene.close()
    path = write_summary(summary, out)
    console.print(
        f"{sc.name}: min separation {summary['min_distance']:.3f} m at "
        f"t = {summary['time_of_min_distance']:.2f} s, "
        f"{_verdict(summary)}; "
        f"{summary['commands_received']} commands; wrote {path}"
    )


# --- `losavoid robot --ros2`: its option (used in cli/robot.py) and its run ---------------------
REPLACED_OPTIONS.update(
    {
        "--cmd-topic": "--ros2 'ros2://?cmd=TOPIC'",
        "--pose-topic": "--ros2 'ros2://?pose=TOPIC'",
        "--obstacle-topic": "--ros2 'ros2://?obstacles=T0,T1'",
        "--pose-kind": "--ros2 'ros2://?kind=odom'",
        "--stamped": "--ros2 'ros2://?stamped=1'",
        "--domain-id": "--ros2 'ros2://?domain=N'",
        "--namespace": "--ros2 ros2:///NAMESPACE",
        "--frame": "--ros2 'ros2://?frame=ID'",
        "--localhost": "--ros2 ros2://localhost",
        "--ros2": "a ros2:// URL; ros2:// for every default, ros2://localhost for loopback",
    }
)
Ros2Url = Annotated[
    str | None,
    typer.Option(
        "--ros2",
        help="ROS 2 topics as pose source and command sink: ros2://localhost/NAMESPACE"
        "?domain=N&cmd=/cmd_vel&pose=/robot/pose&obstacles=T0,T1&kind=pose|odom&stamped=1"
        "&frame=ID, host and every part optional (ros2:// for every default; docs/ros2.md)",
    ),
]
Live = Annotated[bool, typer.Option(help="serve the log's Foxglove channels live as well")]
LivePort = Annotated[
    int, typer.Option(help="--live WebSocket port (127.0.0.1)", callback=option_types.PORT)
]


def open_log(path: Path | None, sc, live_port: int | None):
    """The runtime's log: MCAP at ``path`` and/or live on ``live_port`` (a bad one: exit 2)."""
    from losavoid.foxglove.scene import SceneLogError
    from losavoid.robot.log import LogWriter

    try:
        writer = LogWriter(path, sc, live_port=live_port)
    except SceneLogError as err:
        _fail(str(err))
    if live_port is not None:
        typer.echo(f"Foxglove live view on ws://127.0.0.1:{writer.scene.port}")
    return writer


def settings(url: str):
    """``Ros2Settings`` of ``robot --ros2 URL`` (``losavoid.robot.ros2_settings``); bad: exit 2."""
    from losavoid.io import urls

    try:
        return urls.open_url("ros2", url)
    except ValueError as err:
        _fail(f"--ros2: {str(err).removeprefix('ros2: ')}")


def run_ros2(
    sc,
    config,
    ros2_settings,
    log_path: Path | None,
    live_port: int | None = None,
    rules=None,
    before_run=None,
):
    """Run the robot runtime over ROS 2; returns (runtime, RunStats).

    ``before_run()`` is called once every setting was accepted, before the loop starts.
    """
    from losavoid.robot.ros2 import Ros2Error
    from losavoid.robot.ros2_robot import build_runtime

    writer = None
    try:
        if log_path is not None or live_port is not None:
            writer = open_log(log_path, sc, live_port)
        runtime, node, poses = build_runtime(sc, config, ros2_settings, log=writer)
        if rules is not None:  # the pose freshness thresholds (losavoid.robot.freshness)
            poses.rules = rules
    except Ros2Error as err:
        if writer is not None:
            writer.close()
        _fail(str(err))
    typer.echo(
        f"robot --ros2 {sc.name}: domain {node.domain_id}, poses from "
        + ", ".join(node.dds_topic(t) for t in poses.topics.values())
        + f", commands to {node.dds_topic(ros2_settings.cmd_topic)}"
    )
    try:
        if before_run is not None:
            before_run()
        result = runtime.run()
    finally:
        poses.close()
        node.close()
        if writer is not None:
            writer.close()
    return runtime, result


def _verdict(summary: dict) -> str:
    if summary["contact"]:
        return "CONTACT (separation <= 0)"
    if summary["safety_violation"]:
        return f"SAFETY VIOLATION (closer than {summary['safety_distance']:g} m)"
    return "safety distance kept"


def register(app: typer.Typer) -> None:
    """Add the ROS 2 commands to the ``losavoid`` app."""
    app.command("sim-ros2")(sim_ros2_command)
