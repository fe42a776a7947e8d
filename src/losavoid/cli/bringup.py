"""``losavoid bringup ...``: the bring-up steps of a new robot on its real link.

One command per step, in the order docs/robot.md's "Bring-up" chapter does them:
``direction``, ``teleop``, ``identify``, ``step``, ``odometry``. Each opens the link the
runtime uses, ends with ESTOP, prints what it found and (unless ``--no-write``) writes it
into the robot config file (``--config``, ``robot.json``), which the firmware reads at boot.
Bad input is one line and exit code 2; a step that finds the robot unfit exits 1.
"""

from __future__ import annotations

import contextlib
import math
import time
from pathlib import Path
from typing import Annotated

import typer

from losavoid.cli.errors import fail, key_or_fail

app = typer.Typer(
    name="bringup",
    help="Bring up a new robot: directions, teleop, motor identification, PID step, odometry.",
    no_args_is_help=True,
)

LinkOption = Annotated[
    str,
    typer.Option(help="robot link URL: serial:///dev/X?baud=N, xbee:///dev/X?dest=ADDR, udp://"),
]
KeyOption = Annotated[Path | None, typer.Option(help="shared key (hex text) to sign frames with")]
ConfigOption = Annotated[
    Path, typer.Option("--config", help="the robot config file (JSON) to read and write")
]
WriteOption = Annotated[bool, typer.Option(help="write the result into --config")]


@contextlib.contextmanager
def _session(link: str, key_file: Path | None):
    from losavoid.robot.bringup import Session
    from losavoid.robot.links import LinkError, open_link
    from losavoid.robot.runtime import CommandLink

    key = key_or_fail(key_file)
    try:
        raw = open_link(link)
    except LinkError as err:
        fail(f"--link: {err}")
    session = Session(CommandLink(raw, key), time.monotonic, time.sleep)
    try:
        yield session
    finally:
        with contextlib.suppress(Exception):
            session.link.estop()
        raw.close()


def _config(path: Path) -> dict:
    from losavoid.robot import robot_config

    try:
        return robot_config.load(path)
    except robot_config.RobotConfigError as err:
        fail(str(err))


def _write(path: Path, changes: dict, write: bool) -> None:
    from losavoid.robot import robot_config

    if not write:
        typer.echo(f"not written (--no-write): {changes}")
        return
    try:
        robot_config.update(path, changes)
    except robot_config.RobotConfigError as err:
        fail(str(err))
    typer.echo(f"written to {path}: {changes}")
    typer.echo(f"on the board: mpremote cp {path} :robot.json && mpremote reset")


def _run(step):
    from losavoid.robot.bringup import BringupError

    try:
        return step()
    except BringupError as err:
        typer.echo(f"bring-up stopped: {err}", err=True)
        raise typer.Exit(1) from None
    except KeyboardInterrupt:
        typer.echo("interrupted: ESTOP sent", err=True)
        raise typer.Exit(1) from None


class _TerminalOperator:
    def turn_wheel_forward(self, side: str) -> None:
        typer.prompt(
            f"Turn the {side.upper()} wheel FORWARD (the way it rolls when the robot drives "
            "forward) by about a quarter turn, then press Enter",
            default="",
            show_default=False,
        )

    def say(self, text: str) -> None:
        typer.echo(text)


@app.command("direction")
def direction_command(
    link: LinkOption,
    key_file: KeyOption = None,
    config: ConfigOption = Path("robot.json"),
    speed: Annotated[float, typer.Option(help="m/s of each wheel under power")] = 0.15,
    write: WriteOption = True,
) -> None:
    """Wheels OFF THE GROUND: check each encoder by hand, then each motor both ways."""
    from losavoid.robot import bringup
    from losavoid.robot.robot_config import section

    if not 0 < speed <= 0.3:
        fail(f"--speed: must be in (0, 0.3] m/s (got {speed})")
    robot = section(_config(config), "ROBOT")
    typer.confirm("Are the wheels off the ground and the kill switch in reach?", abort=True)
    with _session(link, key_file) as s:
        result = _run(lambda: bringup.direction(s, robot, _TerminalOperator(), speed=speed))
    for w in result.wheels:
        typer.echo(
            f"{w.side}: hand {w.hand_counts:+d} counts, motor {w.motor_counts[0]:+d}/"
            f"{w.motor_counts[1]:+d} (fault {w.faults[0]}/{w.faults[1]}): encoder "
            f"{'REVERSED' if w.encoder_wrong else 'ok'}, "
            f"motor {'REVERSED' if w.duty_wrong else 'ok'}"
        )
    if result.ok():
        typer.echo("directions: all right")
    else:
        _write(config, result.changes(), write)
        typer.echo("run `losavoid bringup direction` again after copying the file to the board")


def _keys():
    """Keys from the terminal without waiting (cbreak mode); None when none came."""
    import select
    import sys
    import termios
    import tty

    fd = sys.stdin.fileno()
    old = termios.tcgetattr(fd)
    tty.setcbreak(fd)

    def read() -> str | None:
        r, _, _ = select.select([sys.stdin], [], [], 0)
        return sys.stdin.read(1) if r else None

    return read, lambda: termios.tcsetattr(fd, termios.TCSADRAIN, old)


@app.command("teleop")
def teleop_command(
    link: LinkOption,
    key_file: KeyOption = None,
    max_speed: Annotated[float, typer.Option(help="m/s, at most 0.5")] = 0.2,
    max_turn: Annotated[float, typer.Option(help="rad/s, at most 2")] = 1.0,
    deadman: Annotated[float, typer.Option(help="s without a key before the robot stops")] = 0.25,
) -> None:
    """Drive by keyboard: hold w/s (forward/back), a/d (turn), q/e; space stops, x quits.

    A dead-man: motion only while a key is held (the terminal repeats it); let go and the
    robot stops within --deadman s plus the firmware's ramp.
    """
    from losavoid.robot import bringup

    if not (0 < max_speed <= 0.5 and 0 < max_turn <= 2.0):
        fail(f"--max-speed/--max-turn: at most 0.5 m/s and 2 rad/s (got {max_speed}, {max_turn})")
    if not 0.05 <= deadman <= 1.0:
        fail(f"--deadman: must be in [0.05, 1] s (got {deadman})")
    read, restore = _keys()
    try:
        with _session(link, key_file) as s:
            result = _run(lambda: bringup.teleop(s, read, max_speed, max_turn, deadman))
    finally:
        restore()
    typer.echo(f"teleop ended: {result.stopped_by}; {result.ticks} ticks")


@app.command("identify")
def identify_command(
    link: LinkOption,
    key_file: KeyOption = None,
    config: ConfigOption = Path("robot.json"),
    write: WriteOption = True,
) -> None:
    """Wheels off the ground: steps of speed; the motors' top speed and time constant."""
    from losavoid.robot import bringup
    from losavoid.robot.robot_config import section

    cfg = _config(config)
    robot, pid = section(cfg, "ROBOT"), section(cfg, "PID")
    with _session(link, key_file) as s:
        model, _ = _run(lambda: bringup.identify(s, robot, pid))
    for i, side in enumerate(bringup.SIDES):
        typer.echo(
            f"{side}: top speed {model.top_speed[i]:.3f} m/s, time constant "
            f"{model.tau[i] * 1000:.0f} ms"
        )
    _write(config, model.changes(), write)


@app.command("step")
def step_command(
    link: LinkOption,
    key_file: KeyOption = None,
    config: ConfigOption = Path("robot.json"),
    target: Annotated[float, typer.Option(help="m/s of the step")] = 0.3,
    plot: Annotated[Path, typer.Option(help="figure of the step (.png, .pdf, .svg)")] = Path(
        "step.png"
    ),
    write: WriteOption = False,
) -> None:
    """Wheels off the ground: identify, then a wheel-speed step; its plot and suggested gains."""
    from losavoid.robot import bringup
    from losavoid.robot.robot_config import section

    if not 0 < target <= 0.8:
        fail(f"--target: must be in (0, 0.8] m/s (got {target})")
    if plot.suffix.lower() not in (".png", ".pdf", ".svg"):
        fail(f"--plot: {plot}: unknown format (use .png, .pdf or .svg)")
    from losavoid.io.outputs import OutputError, check_file_target, output_lock

    cfg = _config(config)
    robot, pid = section(cfg, "ROBOT"), section(cfg, "PID")
    with contextlib.ExitStack() as held:
        try:  # the figure's target checked and locked before the robot moves
            check_file_target(plot)
            held.enter_context(output_lock(plot))
        except OutputError as err:
            fail(f"--plot: {err}")
        with _session(link, key_file) as s:
            model, _ = _run(lambda: bringup.identify(s, robot, pid))
            result = _run(lambda: bringup.step_test(s, model, target))
        bringup.plot_step(result, plot)
    typer.echo(
        f"step to {target:g} m/s: rise {result.rise_time[0]:.3f}/{result.rise_time[1]:.3f} s, "
        f"overshoot {100 * max(result.overshoot):.1f} %, steady error "
        f"{1000 * max(map(abs, result.steady_error)):.1f} mm/s; plot {plot}"
    )
    typer.echo(
        f"suggested gains: {result.suggested} (now: { {k: pid[k] for k in result.suggested} })"
    )
    _write(config, result.changes(), write)


@app.command("odometry")
def odometry_command(
    link: LinkOption,
    key_file: KeyOption = None,
    config: ConfigOption = Path("robot.json"),
    mocap: Annotated[
        str | None, typer.Option(help="pose source URL; without it you measure by hand")
    ] = None,
    body: Annotated[str, typer.Option(help="the robot's rigid body in --mocap")] = "robot",
    distance: Annotated[float, typer.Option(help="m of straight run")] = 1.0,
    turns: Annotated[float, typer.Option(help="turns in place")] = 1.0,
    write: WriteOption = True,
) -> None:
    """On the floor, 1.5 m clear ahead: a straight run and a turn; wheel radius and base."""
    from losavoid.robot import bringup
    from losavoid.robot.robot_config import section

    if not 0.3 <= distance <= 5.0:
        fail(f"--distance: must be in [0.3, 5] m (got {distance})")
    if not 0.5 <= turns <= 5.0:
        fail(f"--turns: must be in [0.5, 5] (got {turns})")
    robot = section(_config(config), "ROBOT")
    poses = None
    if mocap is not None:
        from losavoid.robot.mocap import PoseSourceError, open_pose_source

        try:
            poses = open_pose_source(mocap)
        except PoseSourceError as err:
            fail(f"--mocap: {err}")
    try:
        with _session(link, key_file) as s:
            if poses is not None:
                measure_d, measure_a = _mocap_measures(s, poses, body)
            else:
                measure_d, measure_a = _hand_measures()
            result = _run(lambda: bringup.odometry(s, robot, measure_d, measure_a, distance, turns))
    finally:
        if poses is not None:
            poses.close()
    r = result
    typer.echo(
        f"straight: encoders {r.odom_distance:.4f} m, measured {r.measured_distance:.4f} m"
        f" -> wheel_radius {r.wheel_radius:.5f} m; turn: encoders "
        f"{math.degrees(r.odom_angle):.1f} deg, measured {math.degrees(r.measured_angle):.1f}"
        f" deg -> wheel_base {r.wheel_base:.5f} m"
    )
    _write(config, result.changes(), write)


def _hand_measures():
    def d() -> float:
        return typer.prompt("Measured length of the straight run (m)", type=float)

    def a() -> float:
        return math.radians(typer.prompt("Measured turn, CCW positive (degrees)", type=float))

    return d, a


def _mocap_measures(session, poses, body: str):
    """Distance and unwrapped turn from the pose source, sampled every session tick."""
    state = {"start": None, "turn": 0.0, "last": None}

    def track() -> None:
        p = poses.latest(body)
        if p is None or not p.valid:
            return
        if state["start"] is None:
            state["start"] = (p.x, p.y)
        if state["last"] is not None:
            dy = p.yaw - state["last"]
            state["turn"] += math.atan2(math.sin(dy), math.cos(dy))
        state["last"] = p.yaw

    session.hooks.append(track)

    def d() -> float:
        p = poses.latest(body)
        if p is None or state["start"] is None:
            fail(f"--mocap: no pose of {body!r}")
        state["turn"] = 0.0
        return math.hypot(p.x - state["start"][0], p.y - state["start"][1])

    return d, lambda: state["turn"]
