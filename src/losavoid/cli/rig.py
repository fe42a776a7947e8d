"""``losavoid sil``, ``losavoid replay`` and ``losavoid virtual-robot``: the rig's commands.

The rig itself (the virtual robot on a pseudo-terminal, the fault proxies, the
software-in-the-loop run, the controller replayed over a log) is in ``losavoid.rig`` and
``losavoid.robot.replay``; these functions parse the options, check the targets and print.
"""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path
from typing import Annotated

import typer

from losavoid.cli import option_types
from losavoid.io import atomic
from losavoid.rig.faults import FaultSpecError, parse_fault
from losavoid.rig.sil import RIG_MAX_POSE_AGE, SIL_FILES, run_sil
from losavoid.rig.virtual import PlantParams, VirtualRobot, Wiggle, parse_mocap_target, serve
from losavoid_fw import codec, core, hal_host


def sil_command(
    scenario: Annotated[str, typer.Option(help="scenario YAML file or built-in name")],
    out: Annotated[Path, typer.Option(help="output folder")] = Path("out/sil"),
    fault: Annotated[
        list[str] | None,
        typer.Option(
            help="KIND@T or KIND:P@T, T in s after ARM; kinds: link-cut, drop:P, corrupt:P, "
            "forge, replay, mocap-stop, mocap-freeze, kill-runtime (repeatable)"
        ),
    ] = None,
    rate: option_types.ControlRate = 50.0,
    start_delay: option_types.StartDelay = 5.0,
    ttl: option_types.CommandTtl = 0.2,
    duration: option_types.ControlDuration = None,
    seed: Annotated[
        int, typer.Option(help="seed of the drop/corrupt draws", callback=option_types.SEED)
    ] = 0,
    max_pose_age: Annotated[
        float,
        typer.Option(
            help="s after which the runtime takes a pose for stale", callback=option_types.POSE_AGE
        ),
    ] = RIG_MAX_POSE_AGE,
) -> None:
    """Run a scenario in the software-in-the-loop rig (virtual robot + runtime), with faults.

    Writes OUT/summary.json, OUT/log.mcap, OUT/run.png and OUT/speeds.png.
    """
    from rich.progress import Progress

    from losavoid.cli.errors import fail as _fail
    from losavoid.cli.errors import scenario_or_fail as _scenario
    from losavoid.cli.errors import warn
    from losavoid.io.outputs import OutputError, check_folder_target, output_lock, staged_folder

    sc = _scenario(scenario)
    try:
        faults = [parse_fault(f) for f in fault or []]
    except FaultSpecError as err:
        _fail(str(err))
    total = duration if duration is not None else sc.duration
    for f in faults:
        if f.t > total:
            warn(f"--fault {f.label}: after the run's end ({total:g} s of control): never fires")
    try:
        with output_lock(out):  # a second rig on the same --out is refused at once
            check_folder_target(out, SIL_FILES)
            with Progress(transient=True) as bar, staged_folder(out) as stage:
                task = bar.add_task(f"sil {sc.name}", total=total)
                try:
                    summary = run_sil(
                        scenario,
                        stage,
                        faults,
                        rate,
                        start_delay,
                        ttl,
                        duration,
                        seed,
                        progress=lambda ts: bar.update(task, completed=min(ts, total)),
                        max_pose_age=max_pose_age,
                    )
                except RuntimeError as err:
                    _fail(str(err), 1)
    except OutputError as err:
        _fail(str(err))
    md, sim = summary.get("min_distance"), summary["sim"]["min_distance"]
    typer.echo(
        f"{sc.name}: rig min separation {md if md is None else round(md, 3)} m, "
        f"simulator {sim:.3f} m; runtime {summary['runtime'].get('status', 'killed')}"
    )
    for f in summary["faults"]:
        lat = f.get("stop_latency")
        extra = f", stop latency {lat * 1e3:.0f} ms" if lat is not None else ""
        typer.echo(f"  {f['spec']} at {f['t']:.2f} s{extra}; rejected {f['rejected_at_robot']}")
    typer.echo(f"  wrote {out / 'summary.json'}, {out / 'log.mcap'}, {out / 'run.png'}")
    if summary["ended"] != "completed":
        _fail(f"rig run {summary['ended']}; every process it started was stopped", 1)


def replay_command(
    log: Annotated[Path, typer.Argument(help="MCAP log written by `losavoid robot --log`")],
    out: Annotated[
        Path | None, typer.Option(help="output folder (default: beside the log)")
    ] = None,
) -> None:
    """Re-run the controller over a log; draw run.png (as a simulated run) and speeds.png.

    Prints how many commands the replayed controller reproduces.
    """
    import stat

    from losavoid.cli.errors import fail as _fail
    from losavoid.io.outputs import OutputError, check_folder_target, output_lock
    from losavoid.robot.log import read_log
    from losavoid.robot.replay import log_summary, plot_log, replay_controller

    if not log.exists():
        _fail(f"{log}: no such file")
    if not stat.S_ISREG(log.stat().st_mode):  # a FIFO would hang, a folder is no log
        _fail(f"{log}: not a regular file (an MCAP log written by `losavoid robot --log`)")
    out = out if out is not None else log.parent
    try:
        check_folder_target(out)  # before reading the log
    except OutputError as err:
        _fail(str(err))
    try:
        data = read_log(log)
        sc = data.scenario()
    except Exception as err:  # a truncated or foreign file: the mcap reader raises anything
        _fail(f"{log}: not a readable MCAP log ({type(err).__name__}: {err})")
    if sc is None or not data.measurements:
        _fail(f"{log}: holds no scenario or no measurements (not a `losavoid robot` log?)")
    try:
        with output_lock(out / "replay.json"):  # one replay at a time writes these files
            check = replay_controller(data, sc)
            summary = log_summary(data, sc) | {"replay": check}
            paths = plot_log(data, sc, out, summary)
            atomic.write_json(out / "replay.json", summary)
    except OutputError as err:
        _fail(str(err))
    except OSError as err:
        from losavoid.io.outputs import os_problem

        _fail(str(os_problem(err, out)))
    typer.echo(
        f"{sc.name}: {check['matched']}/{check['commands']} commands reproduced "
        f"(max |dv| {check['max_speed_error']:.2e} m/s, |dw| {check['max_turn_error']:.2e} rad/s)"
    )
    for p in paths:
        typer.echo(f"  wrote {p}")


def virtual_robot_command(
    scenario: Annotated[str, typer.Option(help="scenario YAML file or built-in name")],
    mocap: Annotated[
        str, typer.Option(help="where to send motion capture: udp://HOST:PORT (LSMC datagrams)")
    ],
    key_file: Annotated[
        Path | None, typer.Option(help="shared key (hex text); frames must be signed with it")
    ] = None,
    pty_link: Annotated[
        Path | None, typer.Option(help="also write the pseudo-terminal's path to this file")
    ] = None,
    rate: Annotated[
        float, typer.Option(help="motion-capture frames per second, Hz", callback=option_types.RATE)
    ] = 100.0,
    wiggle: Annotated[
        float,
        typer.Option(
            help="m RMS of smooth lateral noise on the obstacles (hand-pushed)",
            callback=option_types.bounded(0.0, 10.0, unit="m"),
        ),
    ] = 0.0,
    seed: Annotated[int, typer.Option(help="seed of the wiggle", callback=option_types.SEED)] = 0,
    robot_id: Annotated[
        int, typer.Option(help="the robot's id on the link (0-255)", callback=option_types.ROBOT_ID)
    ] = 0,
    driver: Annotated[
        str, typer.Option(help="Sabertooth serial mode simulated: simplified or packetized")
    ] = "simplified",
    tau: Annotated[
        float,
        typer.Option(
            help="s, the motors' mechanical time constant",
            callback=option_types.bounded(0.0, 10.0, lo_open=True, unit="s"),
        ),
    ] = 0.08,
    robot_config: Annotated[
        Path | None, typer.Option(help="robot config file (JSON) the firmware reads")
    ] = None,
    lifted: Annotated[bool, typer.Option(help="wheels off the ground (bring-up)")] = False,
    miswire: Annotated[
        list[str] | None,
        typer.Option(help="wire a part backwards: left_motor, left_encoder, right_motor, ..."),
    ] = None,
) -> None:
    """Run the firmware core as a virtual robot on a pseudo-terminal; publish motion capture.

    Prints 'link: /dev/pts/N' first (the runtime's --link is serial://DEVICE).

    Stops on SIGTERM or Ctrl-C. Robot at the scenario's start; obstacles move from ARM on.
    """
    from losavoid.cli.errors import fail, key_or_fail
    from losavoid.scenario import ScenarioError, load_scenario

    try:
        sc = load_scenario(scenario)
    except ScenarioError as err:
        fail(str(err))
    try:
        target = parse_mocap_target(mocap)
    except ValueError as err:
        fail(str(err))
    key = key_or_fail(key_file)
    if pty_link is not None:
        from losavoid.io.outputs import OutputError, check_file_target

        try:
            check_file_target(pty_link)
        except OutputError as err:
            fail(f"--pty-link: {err}")
    if driver not in ("simplified", "packetized"):
        fail(f"--driver: {driver!r} (expected simplified or packetized)")
    from losavoid.robot import robot_config as rc

    try:
        fw_config = rc.load(robot_config)
    except rc.RobotConfigError as err:
        fail(str(err))
    wiring = None
    if miswire:
        parts = ("left_motor", "left_encoder", "right_motor", "right_encoder")
        bad = [m for m in miswire if m not in parts]
        if bad:
            fail(f"--miswire: {bad[0]!r} (expected one of {', '.join(parts)})")
        built = hal_host.configured_wiring(rc.section(fw_config, "ROBOT"))
        wiring = tuple((p, -built[p] if p in miswire else built[p]) for p in parts)
    link = hal_host.PtyLink()
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    try:
        robot = VirtualRobot(
            sc,
            link,
            key,
            PlantParams(tau=tau, driver_mode=driver, wiring=wiring),
            Wiggle(wiggle, seed),
            t0=time.monotonic(),
            robot_id=robot_id,
            fw_config=fw_config,
            lifted=lifted,
        )
        if pty_link is not None:  # before the link line: a reader of either finds both
            pty_link.parent.mkdir(parents=True, exist_ok=True)
            atomic.write_text(pty_link, link.slave_path + "\n")
        print(f"link: {link.slave_path}", flush=True)
        counts = serve(robot, link, target, rate, stop)
    finally:
        link.close()
    fw = robot.fw
    rejected = ", ".join(f"{r} {c}" for r, c in zip(codec.REASONS, fw.rx.counts, strict=True))
    print(
        f"stopped: {core.STATE_NAMES[fw.state]}, {fw.rx.accepted} frames accepted, "
        f"rejected: {rejected}; {counts['mocap_frames']} capture frames sent",
        flush=True,
    )
