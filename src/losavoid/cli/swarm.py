"""``losavoid swarm``: run one world of many robots, compare methods over worlds, list worlds.

Bad input ends with one line on stderr naming the field and the value, exit code
2. Outputs follow the project's rules: the ``--out`` folder is locked for the
command, checked before any work, written under a staging name and swapped in
whole (``losavoid.io.outputs``), each file written atomically (``losavoid.io.atomic``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from losavoid.cli import option_types
from losavoid.cli.errors import fail
from losavoid.cli.options import DpiOption, FormatOption, SeedOption
from losavoid.viz.figures import DEFAULT_DPI, FigureFormat

console = Console()
err = Console(stderr=True)
app = typer.Typer(
    name="swarm",
    help="Worlds of many robots and obstacles: run one, compare methods (docs/swarm.md).",
    no_args_is_help=True,
    add_completion=False,
)

RUN_FILES = frozenset(
    {"summary.json", "robots.parquet", "world.png", "world.pdf", "world.svg", "world.gif",
     "world.mp4"}
)  # fmt: skip
COMPARE_FILES = frozenset({"results.parquet", "trials.parquet", "table.md", "table.json"})


def _worlds(text: str):
    from losavoid.swarm.spec import WorldError, load_world

    names = [s.strip() for s in text.split(",") if s.strip()]
    if not names:
        fail("WORLDS: no world named (give a comma-separated list of files or built-ins)")
    try:
        return [load_world(n) for n in names]
    except WorldError as e:
        fail(str(e))


DetectionRadiusOption = Annotated[
    float | None,
    typer.Option(
        help="sensing range of every method, m (replaces the world's)",
        callback=option_types.bounded(0.0, 1000.0, lo_open=True, unit="m"),
    ),
]


@app.command("worlds")
def worlds_command() -> None:
    """List the built-in worlds."""
    from losavoid.swarm.spec import builtin_worlds, load_world

    for name in builtin_worlds():
        w = load_world(name)
        console.print(f"{name:12s} {w.description}", highlight=False, soft_wrap=True)


@app.command("run")
def run_command(
    world: Annotated[str, typer.Argument(help="world YAML file or built-in name")],
    out: Annotated[Path, typer.Option(help="output folder")] = Path("out/swarm-run"),
    method: Annotated[
        str | None,
        typer.Option(help="method (and rule: los@ttc) instead of the world's avoidance.method"),
    ] = None,
    detection_radius: DetectionRadiusOption = None,
    seed: SeedOption = 0,
    every: Annotated[
        int, typer.Option(help="record poses every N steps (figure)", callback=option_types.BINS)
    ] = 4,
    fmt: FormatOption = FigureFormat.png,
    dpi: DpiOption = DEFAULT_DPI,
    animate: Annotated[bool, typer.Option(help="also write OUT/world.gif")] = False,
    mp4: Annotated[
        bool, typer.Option(help="write the animation as OUT/world.mp4 (needs imageio-ffmpeg)")
    ] = False,
    mcap: Annotated[
        Path | None,
        typer.Option(help="also write Foxglove channels of every robot here (docs/swarm.md)"),
    ] = None,
) -> None:
    """Run one world; write summary.json, robots.parquet and world.png to OUT."""
    from losavoid.io.atomic import dumps_strict, write_parquet, write_text
    from losavoid.io.outputs import (
        OutputError,
        check_file_target,
        check_folder_target,
        output_lock,
        staged_folder,
    )
    from losavoid.swarm.compare import parse_methods, world_for
    from losavoid.swarm.spec import WorldError

    (w,) = _worlds(world)
    if method is not None or detection_radius is not None:
        try:
            parsed = parse_methods(method or w.avoidance.method)
        except WorldError as e:
            fail(str(e).replace("--methods", "--method"))
        if len(parsed) != 1:
            fail(f"--method: give one method (got {method!r})")
        ((name, rule),) = parsed
        try:
            w = world_for(w, name, rule, detection_radius)
        except WorldError as e:
            fail(str(e))
    movie = "world.mp4" if mp4 else ("world.gif" if animate else None)
    if movie is not None:
        from losavoid.viz.animate import check_animation_format

        try:
            check_animation_format(movie)
        except (ValueError, RuntimeError) as e:
            fail(f"--mp4: {e}")
    try:
        with output_lock(out):
            check_folder_target(out, RUN_FILES)
            if mcap is not None:
                check_file_target(mcap)  # before the run: a folder given for the file
            from losavoid.swarm.world import run_world
            from losavoid.viz.figures import save_figure
            from losavoid.viz.swarm_plots import world_figure

            r = run_world(w, seed, record_every=every)
            with staged_folder(out) as stage:
                write_text(stage / "summary.json", dumps_strict(r.summary) + "\n")
                write_parquet(r.robots, stage / "robots.parquet")
                save_figure(world_figure(r), stage / f"world.{fmt.value}", dpi=dpi)
                if movie is not None:
                    from losavoid.swarm.tracks import obstacle_track
                    from losavoid.viz.swarm_animate import animate_world

                    animate_world(r, obstacle_track(r), stage / movie, progress=True)
            if mcap is not None:
                from losavoid.foxglove.swarm_scene import write_swarm_mcap

                with output_lock(mcap):
                    write_swarm_mcap(r, mcap)
    except OutputError as e:
        fail(str(e))
    s = r.summary
    t_all = f"all by {s['time_all']:.1f} s" if s["all_arrived"] else "not all"
    console.print(
        f"{s['world']} ({s['label']}, seed {seed}): {s['arrived']}/"
        f"{s['robots']} arrived ({t_all}); {s['contact_robots']} robots touched "
        f"({s['contact_events']} contacts), {s['rr_violation_robots']} came within the safety "
        f"distance of a robot, {s['deadlocked_robots']} deadlocked at the end; "
        f"{s['robots'] * (round(w.duration / w.dt) + 1) / max(s['wall_s'], 1e-9):.3g} "
        "robot-steps/s",
        highlight=False,
    )
    extra = (f", {movie}" if movie else "") + (f"; {mcap}" if mcap is not None else "")
    console.print(
        f"  wrote {out}/summary.json, robots.parquet, world.{fmt.value}{extra}", highlight=False
    )


@app.command("compare")
def compare_command(
    worlds: Annotated[str, typer.Argument(help="comma-separated world files or built-in names")],
    methods: Annotated[
        str, typer.Option(help="comma-separated methods, a rule after @ (los@ttc)")
    ] = "los,los-near,orca",
    seeds: Annotated[
        int,
        typer.Option(help="trials (seeds 0..N-1) per world and method", callback=option_types.BINS),
    ] = 20,
    out: Annotated[Path, typer.Option(help="output folder")] = Path("out/swarm-compare"),
    detection_radius: DetectionRadiusOption = None,
) -> None:
    """Run methods over worlds and seeds; write results.parquet, trials.parquet and table.md."""
    from losavoid.io.atomic import dumps_strict, write_parquet, write_text
    from losavoid.io.outputs import OutputError, check_folder_target, output_lock, staged_folder
    from losavoid.swarm.compare import parse_methods, run_trials, summarise, table_markdown
    from losavoid.swarm.spec import WorldError

    ws = _worlds(worlds)
    try:
        ms = parse_methods(methods)
    except WorldError as e:
        fail(str(e))
    try:
        with output_lock(out):
            check_folder_target(out, COMPARE_FILES)
            robots, trials = run_trials(ws, ms, seeds, note=lambda s: err.print(s, highlight=False),
                                        detection_radius=detection_radius)  # fmt: skip
            summary = summarise(trials)
            table = table_markdown(summary)
            with staged_folder(out) as stage:
                write_parquet(robots, stage / "results.parquet")
                write_parquet(trials, stage / "trials.parquet")
                write_text(stage / "table.md", table)
                rows = json.loads(summary.to_json(orient="records"))
                write_text(stage / "table.json", dumps_strict(rows) + "\n")
    except OutputError as e:
        fail(str(e))
    console.print(table, highlight=False, markup=False)
    console.print(f"wrote {out}/results.parquet, trials.parquet, table.md", highlight=False)


__all__ = ["app"]


def register(parent: typer.Typer) -> None:
    """Add the ``swarm`` group (worlds, run, compare) to the app."""
    parent.add_typer(app, name="swarm")
