"""``explorl maps``: list, show, export and import worlds."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from explorl.cli.common import DEFAULT_WORKSPACE, SeedOpt, WorkspaceOpt, console, print_table, user_errors
from explorl.core.types import Pose2
from explorl.viz.render import render_world, save_png
from explorl.world.generators import GENERATORS
from explorl.world.map_io import load_map, save_map
from explorl.world.registry import RegisteredMap, builtin_names, load_world, read_registry, register_map
from explorl.world.world import World, world_from_map_file

app = typer.Typer(help="List, render, export and import worlds.", no_args_is_help=True)


def _summary(world: World) -> list[tuple[str, str]]:
    xmin, ymin, xmax, ymax = world.truth.bounds()
    reach = world.reachable_free().sum() * world.truth.cell_area_m2
    return [
        ("world", world.name),
        ("grid", f"{world.truth.width} x {world.truth.height} cells at {world.truth.resolution:.3f} m"),
        ("extent", f"x {xmin:.2f} .. {xmax:.2f} m, y {ymin:.2f} .. {ymax:.2f} m"),
        ("free space", f"{world.free_area_m2():.1f} m^2 ({reach:.1f} m^2 reachable from the start)"),
        ("landmarks", f"{len(world.landmarks)}"),
        ("start", f"({world.spawn.x:.2f}, {world.spawn.y:.2f}, {math.degrees(world.spawn.yaw):.0f}°)"),
    ]


@app.command("list")
def list_maps(workspace: WorkspaceOpt = DEFAULT_WORKSPACE) -> None:
    """List the built-in worlds, the generators and the maps imported into the workspace."""
    with user_errors():
        rows: list[tuple[str, str, str]] = []
        for name in builtin_names():
            w = load_world(name)
            rows.append(
                (name, "built-in layout", f"{w.free_area_m2():.0f} m^2 free, {len(w.landmarks)} landmarks")
            )
        for g in GENERATORS:
            rows.append((f"{g}:SEED", "generator", "seeded procedural world"))
        for name, entry in read_registry(workspace).items():
            rows.append((name, "imported", entry.path))
        print_table("worlds", ["name", "kind", "details"], rows)


@app.command("show")
def show(
    name: Annotated[
        str, typer.Argument(help="world: built-in name, GENERATOR:SEED, FILE.yaml or imported name")
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="PNG file to write")],
    scale: Annotated[int, typer.Option(help="pixels per cell", min=1, max=16)] = 4,
    landmarks: Annotated[bool, typer.Option(help="draw the landmarks")] = True,
    seed: SeedOpt = 0,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Render a world (ground truth, landmarks, start pose) to a PNG."""
    with user_errors():
        world = load_world(name, seed=seed, workspace=workspace)
        save_png(render_world(world, scale=scale, landmarks=landmarks), out)
        print_table(f"{world.name} -> {out}", ["", ""], _summary(world))


@app.command("export")
def export(
    name: Annotated[str, typer.Argument(help="world to export")],
    out: Annotated[Path, typer.Option("--out", "-o", help="folder to write map.yaml + map.pgm into")],
    image_format: Annotated[str, typer.Option("--format", help="pgm or png")] = "pgm",
    seed: SeedOpt = 0,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Write a world's ground truth as a ROS map_server map (map.yaml + image)."""
    with user_errors():
        world = load_world(name, seed=seed, workspace=workspace)
        path = save_map(world.truth, Path(out) / "map.yaml", image_format=image_format)
        console.print(f"wrote {path} and {path.with_suffix('.' + image_format).name}")


@app.command("import")
def import_map(
    file: Annotated[Path, typer.Argument(help="map_server YAML file")],
    name: Annotated[
        str | None, typer.Option(help="name to register it under (default: the folder name)")
    ] = None,
    start: Annotated[
        str, typer.Option(help="start pose x,y,yaw [m, m, rad]; must be in free space")
    ] = "0,0,0",
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Validate a map_server map, print a summary and register it in the workspace for later runs."""
    with user_errors():
        try:
            sx, sy, syaw = (float(v) for v in start.split(","))
        except ValueError:
            raise typer.BadParameter("--start must be three numbers x,y,yaw") from None
        path = file.resolve()
        grid, meta = load_map(path)
        reg_name = name or (path.parent.name if path.stem == "map" else path.stem)
        world = world_from_map_file(path, spawn=Pose2(sx, sy, syaw), name=reg_name)
        register_map(workspace, RegisteredMap(reg_name, str(path), (sx, sy, syaw)))
        counts = {v: int(np.sum(grid.data == v)) for v in (-1, 0, 100)}
        rows = [
            *_summary(world),
            (
                "mode",
                f"{meta.mode} (negate {int(meta.negate)}, "
                f"thresholds {meta.free_thresh} / {meta.occupied_thresh})",
            ),
            ("cells", f"{counts[0]} free, {counts[100]} occupied, {counts[-1]} unknown (solid in the world)"),
            ("registered", f"as {reg_name!r} in {workspace}"),
        ]
        print_table(f"imported {path}", ["", ""], rows)
