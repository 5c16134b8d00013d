"""``explorl slam``: SLAM on a world's scripted route; writes the map, the pose graph and the scores."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Annotated

import typer

from explorl.cli.common import DEFAULT_WORKSPACE, SeedOpt, WorkspaceOpt, console, print_table, user_errors


def slam_command(
    world: Annotated[
        str, typer.Option("--world", help="world spec: builtin | GEN:SEED | FILE.yaml | name")
    ] = ("aws_house"),
    duration: Annotated[float, typer.Option(help="simulated time to drive [s]", min=1.0)] = 600.0,
    perfect: Annotated[
        bool, typer.Option("--perfect", help="perfect localisation (no factor graph)")
    ] = False,
    out: Annotated[Path | None, typer.Option(help="output folder (default: WORKSPACE/slam/WORLD)")] = None,
    seed: SeedOpt = 0,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Drive the route with SLAM; write map.png, graph.png, map.pgm/yaml and slam.json, print the scores.

    The route repeats until DURATION, so long drives revisit places and close loops.
    """
    with user_errors():
        from explorl.cli.common import write_json
        from explorl.core.config import SlamConfig
        from explorl.core.types import relative_poses
        from explorl.sim.slam_drive import run_slam_drive
        from explorl.viz.render import Canvas, render_pose_graph, save_png
        from explorl.world.map_io import save_map
        from explorl.world.registry import load_world

        w = load_world(world, seed=seed, workspace=workspace)
        folder = out if out is not None else Path(workspace) / "slam" / w.name
        with console.status(f"SLAM on {w.name} for {duration:.0f} s of simulated time"):
            report, slam, _ = run_slam_drive(
                w, duration_s=duration, seed=seed, config=SlamConfig(perfect=perfect)
            )
        grid = slam.occupancy_map()
        truth = slam.keyframe_truth()
        truth_map = relative_poses(w.spawn.as_array(), truth) if truth is not None else None
        odo_map = relative_poses(w.spawn.as_array(), slam.keyframe_odometry())
        graph = slam.graph()
        edges = [(e.i, e.j, e.weight, e.kind) for e in graph.edges]
        save_png(Canvas(grid, 3).image, folder / "map.png")
        save_png(
            render_pose_graph(grid, graph.poses, edges, truth_map, odo_map, scale=3), folder / "graph.png"
        )
        save_map(grid, folder / "map.yaml")
        write_json(folder / "slam.json", {"world": w.name, "seed": seed, **asdict(report)})
        m = report.map
        print_table(
            f"SLAM on {w.name} ({report.mode})",
            ["figure", "value"],
            [
                ("simulated / wall time", f"{report.sim_seconds:.0f} s / {report.wall_seconds:.2f} s"),
                ("keyframes, edges, landmarks", f"{report.keyframes}, {report.edges}, {report.landmarks}"),
                ("ATE SLAM / odometry", f"{report.ate_m:.3f} m / {report.odometry_ate_m:.3f} m"),
                ("RPE (consecutive keyframes)", f"{report.rpe_trans_m:.3f} m, {report.rpe_rot_rad:.4f} rad"),
                ("loop closures, map rebuilds", f"{report.loop_closures}, {report.rebuilds}"),
                ("tracking lost", f"{report.lost_events} times, {report.lost_seconds:.0f} s"),
                (
                    "map IoU free / occupied",
                    f"{m.free_iou:.3f} / {m.occupied_iou:.3f} over {m.observed_m2:.0f} m²",
                ),
                ("written to", str(folder)),
            ],
        )
