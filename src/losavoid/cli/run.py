"""``losavoid run`` (one scenario: figures, trajectory, optional animation, camera, live view)
and ``losavoid demo`` (the thesis's four cases and their summary)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from losavoid.cli import option_types
from losavoid.cli.errors import console, fail, warn
from losavoid.cli.options import DpiOption, FormatOption, SeedOption
from losavoid.scenario import ScenarioError, load_scenario
from losavoid.viz.figures import DEFAULT_DPI, FigureFormat

THESIS_CASES = ("thesis-1", "thesis-2", "thesis-3", "thesis-4")


def run(
    scenario: Annotated[str, typer.Argument(help="scenario YAML file or built-in name")],
    out: Annotated[Path, typer.Option(help="output folder")] = Path("out/run"),
    animate: Annotated[bool, typer.Option(help="also write run.gif")] = False,
    mp4: Annotated[
        bool, typer.Option(help="write the animation as MP4 (needs imageio-ffmpeg)")
    ] = False,
    seed: SeedOption = 0,
    fmt: FormatOption = FigureFormat.png,
    dpi: DpiOption = DEFAULT_DPI,
    mcap: Annotated[Path | None, typer.Option(help="also write Foxglove channels here")] = None,
    live: Annotated[bool, typer.Option(help="serve a Foxglove live view while playing")] = False,
    port: Annotated[
        int, typer.Option(help="--live WebSocket port", callback=option_types.PORT)
    ] = 8765,
    playback: Annotated[
        float,
        typer.Option(
            help="--live playback speed, a factor (1 = real time)",
            callback=option_types.bounded(0.0, 1000.0, lo_open=True),
        ),
    ] = 1.0,
    rate: Annotated[
        float | None,
        typer.Option(
            hidden=True,
            help="deprecated spelling of --playback",
            callback=option_types.bounded(0.0, 1000.0, lo_open=True),
        ),
    ] = None,
    panels: Annotated[
        bool,
        typer.Option(help="also write each panel alone: run-snapshot-1..4, run-distance, run-eta"),
    ] = False,
    camera: Annotated[
        str | None,
        typer.Option(help="camera in the loop: a camera YAML (docs/camera.md) or 'default'"),
    ] = None,
) -> None:
    """Simulate one scenario; write summary.json, scenario.json, trajectory.parquet and run.png
    to OUT."""
    from losavoid.io.outputs import (
        OutputError,
        check_file_target,
        check_folder_target,
        output_lock,
    )
    from losavoid.runs import RUN_FILES, NonFiniteError, run_scenario, save_run

    video = "mp4" if mp4 else "gif"
    try:
        if animate or mp4:
            from losavoid.viz.animate import check_animation_format  # only then (1 s of imports)

            check_animation_format(f"run.{video}")  # before any work
        sc = load_scenario(scenario)
    except (ScenarioError, RuntimeError) as err:
        fail(str(err))
    if rate is not None:  # --rate is Hz in sil, robot and sim-ros2; here it was a factor
        warn("--rate is deprecated in `losavoid run`: use --playback (a factor; --rate is Hz)")
        playback = rate
    if not (playback > 0 and playback < float("inf")):
        fail(f"--playback: must be a positive playback factor, got {playback}")
    try:
        with output_lock(out):  # held from before the simulation to the folder swap
            check_folder_target(out, RUN_FILES)
            if mcap is not None:
                check_file_target(mcap)  # a folder given for the file: one line, before the run
            camera_log, extra = None, None
            if camera is not None:  # vision in the loop (losavoid.perception)
                from losavoid.perception.camera_run import CameraRunError, camera_files, camera_run

                try:
                    result, camera_log, notes = camera_run(sc, camera, seed=seed)
                except CameraRunError as err:
                    fail(str(err))
                for line in notes:
                    warn(line)
                extra = camera_files(camera_log, result, fmt.value, dpi)
            else:
                result = run_scenario(sc, seed=seed)
            for line in result.summary["warnings"]:
                warn(line)
            if mcap is not None or live:
                from losavoid.foxglove.live_run import export_run
                from losavoid.foxglove.scene import SceneLogError

                try:
                    export_run(
                        result, mcap, live, port=port, speed=playback, console=console,
                        camera_log=camera_log,
                    )  # fmt: skip
                except SceneLogError as err:
                    fail(str(err))
            paths = save_run(
                result,
                out,
                animate=animate or mp4,
                video=video,
                fmt=fmt.value,
                dpi=dpi,
                progress=True,
                locked=True,
                extra=extra,
                panels=panels,
            )
    except (OutputError, NonFiniteError, RuntimeError) as err:
        fail(str(err))
    s = result.summary
    console.print(
        f"{escape(sc.name)}: min separation {s['min_distance']:.3f} m at "
        f"t = {s['time_of_min_distance']:.2f} s, "
        f"{_verdict(s)}",
        highlight=False,
    )
    for p in [*paths, *([mcap] if mcap else [])]:
        console.print(f"  wrote {escape(str(p))}", highlight=False, soft_wrap=True)


def _verdict(s: dict) -> str:
    """The run's outcome in words: contact, safety violation, or kept the safety distance."""
    if s["contact"]:
        return "[red]CONTACT[/] (separation <= 0)"
    if s["safety_violation"]:
        return f"[red]SAFETY VIOLATION[/] (closer than {s['safety_distance']:g} m)"
    return "[green]safety distance kept[/]"


def demo(
    out: Annotated[Path, typer.Option(help="output folder")] = Path("out"),
    fmt: FormatOption = FigureFormat.png,
    dpi: DpiOption = DEFAULT_DPI,
) -> None:
    """Run the thesis's four cases (Figures 3.2-3.5); write pictures and OUT/summary.md."""
    from rich.progress import track

    from losavoid.io.outputs import OutputError, output_lock
    from losavoid.runs import run_scenario, save_run

    rows = []
    try:
        with output_lock(out):
            for name in track(THESIS_CASES, description="thesis cases", console=console):
                result = run_scenario(load_scenario(name))
                save_run(result, out / name, fmt=fmt.value, dpi=dpi)
                rows.append((name, result))
            write_demo_index(out, rows, fmt.value)
    except (OutputError, OSError) as err:
        fail(str(err))
    console.print(
        f"wrote {escape(str(out / 'summary.md'))}, {escape(str(out / 'summary.json'))} and "
        f"{len(rows)} case folders ({', '.join(n for n, _ in rows)}: summary.json, "
        f"scenario.json, trajectory.parquet, run.{fmt.value})",
        highlight=False,
        soft_wrap=True,
    )


def _fmt(x: float | None, unit: str) -> str:
    return "-" if x is None else f"{x:.2f} {unit}"


def write_demo_index(out: Path, rows: list, fmt: str = "png") -> Path:
    """``summary.md``: one row per case, then each case's picture."""
    lines = [
        "# losavoid demo: the thesis's four cases",
        "",
        "| case | min separation | at | safety violation | contact | avoidance time "
        "| max path deviation | final deviation | time to rejoin |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in rows:
        s = r.summary
        lines.append(
            f"| {name} | {_fmt(s['min_distance'], 'm')} | "
            f"{_fmt(s['time_of_min_distance'], 's')} | {s['safety_violation']} | "
            f"{s['contact']} | "
            f"{_fmt(s['avoidance_time'], 's')} | {_fmt(s['max_path_deviation'], 'm')} | "
            f"{_fmt(s['final_path_deviation'], 'm')} | "
            f"{_fmt(s['time_to_rejoin'], 's')} |"
        )
    lines.append("")
    for name, r in rows:
        lines += [f"## {name}", "", r.scenario.description, "", f"![{name}]({name}/run.{fmt})", ""]
    from losavoid.io.atomic import dumps_strict, write_text

    path = write_text(out / "summary.md", "\n".join(lines))
    write_text(out / "summary.json", dumps_strict({n: r.summary for n, r in rows}))
    return path


def warm_cache(
    harness: Annotated[
        bool, typer.Option(help="also the baselines' compiled loop (about as long again)")
    ] = True,
    jobs: Annotated[
        int,
        typer.Option(min=0, max=64, help="processes compiling at once (0: one per core)"),
    ] = 0,
) -> None:
    """Compile the simulation kernels once into numba's disk cache, so a first run starts warm.

    ``make venv`` runs it. A later change to the package's sources compiles them again (the
    cache is stamped with them).
    """
    from losavoid.runs import warm_cache as fill

    for what, seconds in fill(harness=harness, jobs=jobs or None):
        console.print(f"{what}: {seconds:.1f} s", highlight=False)


def register(app: typer.Typer) -> None:
    """Add ``run``, ``demo`` and ``warm-cache`` to the app."""
    app.command()(run)
    app.command()(demo)
    app.command("warm-cache")(warm_cache)
