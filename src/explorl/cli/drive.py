"""``explorl drive``: the scripted drive with all sensors, written as a trajectory, a picture and a GIF."""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from PIL import Image

from explorl.cli.common import (
    DEFAULT_WORKSPACE,
    SeedOpt,
    WorkspaceOpt,
    print_table,
    sim_progress,
    user_errors,
)
from explorl.core.errors import ExplorlError
from explorl.core.fileio import atomic_write_text
from explorl.core.types import Pose2
from explorl.sim.drive import DriveResult, StepRecord, scripted_drive
from explorl.viz.render import Canvas, draw_path, draw_points, draw_robot, draw_scan, save_gif, save_png
from explorl.world.registry import load_world
from explorl.world.world import World


def _frame(world: World, rec: StepRecord, trail: np.ndarray, scale: int) -> Image.Image:
    canvas = Canvas(world.truth, scale)
    draw_path(canvas, trail, (60, 160, 240), width=1)
    if rec.lidar is not None:
        draw_scan(canvas, rec.lidar, (230, 60, 40))
    if rec.depth is not None:
        draw_scan(canvas, rec.depth, (40, 170, 60), rays=True)
    if rec.observation is not None:
        draw_points(canvas, world.landmarks.xy[rec.observation.ids], (250, 160, 0), r=2.0)
    draw_robot(canvas, rec.true_pose)
    draw_robot(canvas, rec.odom_pose, color=(200, 80, 200))
    return canvas.image


def run_drive(world: World, seconds: float, seed: int, out: Path, gif: bool, scale: int = 2) -> DriveResult:
    frames: list[Image.Image] = []
    trail: list[tuple[float, float]] = []
    every = 20  # one GIF frame per 2 s of simulated time

    with sim_progress("[bold]drive[/] {task.description}") as progress:
        task = progress.add_task(world.name, total=seconds, status="")
        step = {"k": 0}

        def on_step(rec: StepRecord) -> None:
            step["k"] += 1
            trail.append((rec.true_pose.x, rec.true_pose.y))
            if step["k"] % 10 == 0:
                progress.update(
                    task, completed=rec.t, status=f"t={rec.t:5.0f} s  landmarks {len(rec.observation or ())}"
                )
            if gif and step["k"] % every == 1:
                frames.append(_frame(world, rec, np.array(trail), scale))

        result = scripted_drive(
            world, seed=seed, duration_s=seconds, on_step=on_step, scan_every=1 if gif else 0
        )
    out.mkdir(parents=True, exist_ok=True)
    _write_trajectory(result, out / "trajectory.csv")
    canvas = Canvas(world.truth, scale)
    draw_path(canvas, result.true_poses[:, :2], (30, 90, 230))
    draw_path(canvas, result.odom_poses[:, :2], (200, 80, 200))
    last = result.true_poses[-1] if len(result.true_poses) else world.spawn.as_array()
    draw_robot(canvas, Pose2.from_array(last))
    save_png(canvas.image, out / "trajectory.png")
    if gif and frames:
        save_gif(frames, out / "drive.gif", frame_ms=100)
    return result


def _write_trajectory(result: DriveResult, path: Path) -> None:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["t_s", "x_m", "y_m", "yaw_rad", "odom_x_m", "odom_y_m", "odom_yaw_rad", "landmarks_seen"])
    for t, p, o, n in zip(
        result.times, result.true_poses, result.odom_poses, result.landmarks_seen, strict=True
    ):
        w.writerow([f"{t:.1f}", *(f"{v:.4f}" for v in p), *(f"{v:.4f}" for v in o), int(n)])
    atomic_write_text(path, buf.getvalue())


def drive(
    world: Annotated[
        str, typer.Option("--world", help="a world with a scripted route (aws_house, aws_bookstore)")
    ] = "aws_house",
    seconds: Annotated[float, typer.Option(help="simulated time budget [s]", min=0.1)] = 600.0,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="output folder (default: WORKSPACE/drive/WORLD)")
    ] = None,
    gif: Annotated[bool, typer.Option("--gif", help="also write an animation of the drive")] = False,
    seed: SeedOpt = 0,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Drive the world's scripted route with every sensor on; writes the trajectory, a PNG and a GIF."""
    with user_errors():
        w = load_world(world, seed=seed, workspace=workspace)
        if w.layout is None or not w.layout.route:
            raise ExplorlError(f"world {world!r} has no scripted route (built-in worlds have one)")
        out_dir = out or (workspace / "drive" / w.name)
        result = run_drive(w, seconds, seed, out_dir, gif)
        err = np.hypot(*(result.true_poses[:, :2] - result.odom_poses[:, :2]).T)
        rows = [
            (
                "simulated time",
                f"{result.times[-1]:.1f} s ({'route finished' if result.finished else 'budget ended'})",
            ),
            ("distance", f"{result.distance_m:.1f} m, {result.collisions} blocked steps"),
            (
                "landmarks seen",
                f"mean {result.landmarks_seen.mean():.1f}, min {result.landmarks_seen.min()} per step",
            ),
            ("odometry drift", f"{err[-1]:.2f} m at the end, {err.max():.2f} m at most"),
            ("written", str(out_dir)),
        ]
        print_table(f"scripted drive on {w.name}", ["", ""], rows)
