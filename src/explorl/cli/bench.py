"""``explorl bench``: benchmark commands that print figures (and write them with --json)."""

from __future__ import annotations

from dataclasses import asdict
from typing import Annotated

import typer

from explorl.cli.common import (
    DEFAULT_WORKSPACE,
    JsonOpt,
    SeedOpt,
    WorkspaceOpt,
    print_table,
    user_errors,
    write_json,
)

app = typer.Typer(help="Benchmarks: print a table of figures; --json FILE writes them.", no_args_is_help=True)


@app.command("sensors")
def sensors(
    world: Annotated[str, typer.Option("--world", help="world to cast in")] = "aws_house",
    seconds: Annotated[float, typer.Option(help="time per measurement [s]", min=0.1)] = 1.0,
    json_out: JsonOpt = None,
    seed: SeedOpt = 0,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Depth-fan, lidar and landmark-camera throughput on one core, after JIT warm-up.

    Each scan is one call from Python on the calling thread (no parallel kernels are involved).
    """
    with user_errors():
        from explorl.bench.sensors import bench_sensors
        from explorl.world.registry import load_world

        result = bench_sensors(load_world(world, seed=seed, workspace=workspace), seconds=seconds, seed=seed)
        print_table(f"sensors on {result.world} (one core)", ["sensor", "setup", "throughput"], result.rows())
        if json_out is not None:
            write_json(json_out, {"benchmark": "sensors", **asdict(result)})


@app.command("slam")
def slam(
    world: Annotated[str, typer.Option("--world", help="world whose scripted route is driven")] = "aws_house",
    duration: Annotated[float, typer.Option(help="simulated drive [s]", min=10.0)] = 600.0,
    json_out: JsonOpt = None,
    seed: SeedOpt = 0,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Wall time of a DURATION-second scripted drive with SLAM on and with perfect localisation.

    Whole-drive wall time (robot, odometry, sensors and SLAM) on one core after a warm-up; iSAM2 update
    times and the time to rebuild the map from every stored scan.
    """
    with user_errors():
        from explorl.bench.slam import bench_slam
        from explorl.cli.common import console
        from explorl.world.registry import load_world

        w = load_world(world, seed=seed, workspace=workspace)
        with console.status(f"driving {w.name} for {duration:.0f} s twice (SLAM, perfect)"):
            result = bench_slam(w, duration_s=duration, seed=seed)
        print_table(f"SLAM on {w.name} (one core)", ["figure", "setup", "value"], result.rows())
        if json_out is not None:
            write_json(json_out, {"benchmark": "slam", **asdict(result)})
