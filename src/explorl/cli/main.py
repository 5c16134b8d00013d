"""The ``explorl`` command."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from explorl import __version__
from explorl.cli import bench as bench_cmd
from explorl.cli import dataset as dataset_cmd
from explorl.cli import maps as maps_cmd
from explorl.cli.common import (
    DEFAULT_WORKSPACE,
    JobsOpt,
    SeedOpt,
    WorkspaceOpt,
    console,
    print_table,
    setup_logging,
    user_errors,
)
from explorl.cli.drive import drive, run_drive
from explorl.cli.experiment import experiment_command, reproduce_command
from explorl.cli.explore import explore_command
from explorl.cli.ros import ros_app
from explorl.cli.slam import slam_command
from explorl.cli.train import train_command, train_online_command

app = typer.Typer(
    help="explorl: active visual-graph SLAM exploration with deep-RL frontier selection.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
app.add_typer(maps_cmd.app, name="maps")
app.add_typer(bench_cmd.app, name="bench")
app.add_typer(dataset_cmd.app, name="dataset")
app.add_typer(ros_app, name="ros")
app.command("drive")(drive)
app.command("slam")(slam_command)
app.command("explore")(explore_command)
app.command("train")(train_command)
app.command("train-online")(train_online_command)
app.command("experiment")(experiment_command)
app.command("reproduce")(reproduce_command)


def _version(value: bool) -> None:
    if value:
        console.print(f"explorl {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    verbose: Annotated[
        int, typer.Option("--verbose", "-v", count=True, help="more log output (-vv: debug)")
    ] = 0,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="only warnings and errors")] = False,
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="print the version")
    ] = False,
) -> None:
    """Common options; see each command's --help."""
    setup_logging(verbose, quiet)
    # every command runs episodes or trains one process per core: one BLAS / numba thread each
    from explorl.core.threads import pin_threads, terminate_on_sigterm

    pin_threads(1)
    terminate_on_sigterm()


@app.command("demo")
def demo(
    workers: JobsOpt = 0,
    seed: SeedOpt = 0,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """What `make demo` runs: the quick study (`explorl reproduce --quick`), ending with what it made
    and the commands to try next. `explorl tour` shows the worlds, sensors and SLAM instead."""
    reproduce_command(quick=True, seed=seed, workers=workers, workspace=workspace)


@app.command("tour")
def tour(
    seconds: Annotated[float, typer.Option(help="simulated seconds of the scripted drive", min=1)] = 400.0,
    seed: SeedOpt = 0,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Render the built-in worlds and generated ones, drive aws_house's route with every sensor, run SLAM
    on that route (600 s) and draw its map and pose graph, then explore aws_house with the nearest
    frontier selector (metrics.json, map, trajectory, GIF)."""
    from explorl.viz.render import render_world, save_png
    from explorl.world.registry import builtin_names, load_world

    with user_errors():
        out = Path(workspace) / "tour"
        rows = []
        for name in [*builtin_names(), "house:1", "office:1", "bookstore:1", "maze:1"]:
            world = load_world(name, seed=seed)
            path = save_png(render_world(world, scale=3), out / f"{name.replace(':', '_')}.png")
            rows.append(
                (name, f"{world.free_area_m2():.0f} m^2 free", f"{len(world.landmarks)} landmarks", str(path))
            )
        print_table("worlds", ["world", "free space", "landmarks", "picture"], rows)
        world = load_world("aws_house", seed=seed)
        result = run_drive(world, seconds, seed, out / "drive_aws_house", gif=True)
        print_table(
            "scripted drive on aws_house",
            ["", ""],
            [
                (
                    "simulated",
                    f"{result.times[-1]:.0f} s, {result.distance_m:.1f} m, route finished: {result.finished}",
                ),
                ("landmarks seen per step", f"mean {result.landmarks_seen.mean():.1f}"),
                ("animation", str(out / "drive_aws_house" / "drive.gif")),
            ],
        )
        slam_command(
            world="aws_house", duration=600.0, out=out / "slam_aws_house", seed=seed, workspace=workspace
        )
        explore_command(
            world="aws_house",
            selector="nearest",
            out=out / "explore_aws_house",
            budget=None,
            perfect_slam=False,
            decide_every=None,
            gif=True,
            detectors="grid",
            parity=False,
            seed=seed,
            workspace=workspace,
        )
        console.print(f"tour output in {out}")


if __name__ == "__main__":  # pragma: no cover
    app()
