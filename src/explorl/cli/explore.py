"""``explorl explore``: one exploration episode; metrics.json, the final map, the trajectory, a GIF."""

from __future__ import annotations

import csv
import io
import json
import re
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from explorl.cli.common import (
    DEFAULT_WORKSPACE,
    BudgetOpt,
    DecideEveryOpt,
    SeedOpt,
    StartOpt,
    WorkspaceOpt,
    console,
    parse_candidates,
    parse_start,
    print_table,
    sim_progress,
    user_errors,
)

if TYPE_CHECKING:
    from PIL import Image

    from explorl.ros.bag import BagRecorder
    from explorl.sim.episode import Frame
    from explorl.sim.episode_metrics import EpisodeMetrics
    from explorl.sim.episode_records import EpisodeResult


def explore_command(
    world: Annotated[
        str, typer.Option("--world", help="aws_house | aws_bookstore | GENERATOR:SEED | FILE.yaml | name")
    ] = "aws_house",
    selector: Annotated[
        str,
        typer.Option(
            "--selector",
            help="frontier selector: nearest, explore_lite, greedy_gain, rrt_revenue, random, explorb, "
            "explorb_paper, explorb_original, explorb:KEY=VALUE,... (any ExplORB option), learned (the "
            "shipped learned rule), learned:MODEL.json, dqn:MODEL.pt",
        ),
    ] = "nearest",
    out: Annotated[
        Path | None, typer.Option(help="output folder (default: WORKSPACE/explore/WORLD_SELECTOR_SEED)")
    ] = None,
    budget: BudgetOpt = None,
    start: StartOpt = "",
    perfect_slam: Annotated[bool, typer.Option("--perfect-slam", help="perfect localisation")] = False,
    decide_every: DecideEveryOpt = None,
    end_when_seen: Annotated[
        bool, typer.Option("--end-when-seen", help="end a goal as soon as its frontier has been mapped")
    ] = False,
    no_obstacle_layer: Annotated[
        bool,
        typer.Option(
            "--no-obstacle-layer",
            help="the costmap holds the latest lidar scan only, not the obstacle layer (explorl before "
            "2026-12-18)",
        ),
    ] = False,
    gif: Annotated[bool, typer.Option("--gif", help="write an animation (one frame per 5 s)")] = False,
    bag: Annotated[
        Path | None,
        typer.Option(
            help="also record the episode as a ROS 1 bag (FILE.bag) or a ROS 2 MCAP file (FILE.mcap): "
            "/map, /tf, /odom, /scan, frontier markers, the goal and its path, at 2 Hz"
        ),
    ] = None,
    detectors: Annotated[str, typer.Option(help="frontier detectors: grid, rrt or grid,rrt")] = "grid",
    candidates: Annotated[
        str,
        typer.Option(
            help="candidate set: own (the selector's), mean_shift (the original's centroids), components "
            "(explore_lite's frontier components) or union"
        ),
    ] = "own",
    parity: Annotated[
        bool, typer.Option("--parity", help="the original's quirks: |x|+|y|<0.1 filter, 2nd-best retry")
    ] = False,
    seed: SeedOpt = 0,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Explore WORLD with SELECTOR until no frontier is left or the budget runs out."""
    with user_errors():
        from explorl.core.fileio import slug
        from explorl.cycle.executor import NavigationConfig
        from explorl.cycle.policy import PolicyConfig
        from explorl.cycle.registry import make_selector
        from explorl.sim.episode import EpisodeConfig, prepare_world, run_episode
        from explorl.world.registry import load_world

        sel = make_selector(selector)  # bad names fail before any work
        if bag is not None:
            from explorl.ros.bag import bag_format

            bag_format(bag)  # a bad extension fails before any work too
        cfg = EpisodeConfig(
            world=world,
            selector=selector,
            seed=seed,
            budget_s=budget,
            start=parse_start(start),
            perfect_slam=perfect_slam,
            decide_every_s=decide_every,
            policy=PolicyConfig(end_when_seen=end_when_seen),
            navigation=NavigationConfig(obstacle_layer=not no_obstacle_layer),
            detectors=tuple(d.strip() for d in detectors.split(",") if d.strip()),
            candidates=parse_candidates(candidates)[0],
            parity=parity,
        )
        w = prepare_world(cfg, load_world(world, seed=seed, workspace=workspace))
        total = cfg.budget_for(w.name, w.reachable_area_m2(), builtin=w.layout is not None)
        console.print(
            f"start ({w.spawn.x:.2f}, {w.spawn.y:.2f}, {w.spawn.yaw:.2f}), {w.start_source}; "
            f"budget {total:.0f} s",
            highlight=False,
            markup=False,
        )
        # a dqn:PATH selector names its model file, not the path: no '/' in the folder name
        sel_tag = re.sub(r"[^A-Za-z0-9_.:-]+", "_", sel_name_for_folder(selector))
        folder = out if out is not None else Path(workspace) / "explore" / slug(f"{w.name}_{sel_tag}_{seed}")
        recorder = None
        if bag is not None:
            from explorl.ros.bag import BagRecorder

            bag.parent.mkdir(parents=True, exist_ok=True)
            recorder = BagRecorder(bag)
        frames = _Frames(recorder, gif)
        frame_every = 0.5 if recorder is not None else 5.0

        with sim_progress(f"[bold]explore[/] {w.name} / {selector}") as progress:
            task = progress.add_task("", total=total, status="")

            def on_progress(t: float, cov: float) -> None:
                progress.update(task, completed=t, status=f"t={t:5.0f} s  coverage {100 * cov:5.1f} %")

            try:
                result = run_episode(
                    cfg,
                    world=w,
                    selector=sel,
                    on_frame=frames.on_frame,
                    frame_every_s=frame_every,
                    on_progress=on_progress,
                )
            except BaseException:
                if recorder is not None:
                    recorder.abort()
                raise
        if recorder is not None:
            console.print(f"recorded {recorder.messages} messages to {recorder.close()} ({recorder.kind})")
        m = result.metrics
        _write_outputs(folder, result, frames.images)
        print_table(
            f"explore {w.name} with {selector} (seed {seed}, {m.slam})",
            ["metric", "value"],
            _metric_rows(m, cfg.coverage_threshold, gif, folder),
        )


class _Frames:
    """What the episode's frames feed: the bag recorder (every frame) and, one frame per 5 s, the
    trail and the animation's images."""

    def __init__(self, recorder: BagRecorder | None, gif: bool) -> None:
        self.recorder, self.gif = recorder, gif
        self.images: list[Image.Image] = []
        self._trail: list[tuple[float, float]] = []
        self._next = 0.0

    def on_frame(self, f: Frame) -> None:
        import numpy as np

        from explorl.viz.render import render_exploration_frame

        if self.recorder is not None:
            self.recorder.on_frame(f)
        if f.t < self._next - 1e-6:  # the frames come every frame_every; keep one per 5 s
            return
        self._next = f.t + 5.0
        self._trail.append((f.pose.x, f.pose.y))
        if not self.gif:
            return
        self.images.append(
            render_exploration_frame(
                f.grid,
                f.pose,
                frontier_xy=f.frontier_xy,
                centroids=np.array([c.centroid for c in f.candidates]).reshape(-1, 2),
                goal=f.goal,
                path=f.path,
                keyframes=f.keyframes,
                trail=np.array(self._trail),
                scale=2,
                caption=f"t={f.t:4.0f}s  cov={100 * f.coverage:4.1f}%  {f.tracking}",
            )
        )


def _write_outputs(folder: Path, result: EpisodeResult, images: list[Image.Image]) -> None:
    """metrics.json, the map in the map's and the truth's frame, map.png, trajectory.csv and, when there
    are frames, explore.gif."""
    from explorl.core.fileio import atomic_write_text
    from explorl.viz.render import render_exploration_frame, save_gif, save_png
    from explorl.world.map_io import save_map

    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_text(folder / "metrics.json", json.dumps(result.metrics.to_dict(), indent=2) + "\n")
    save_map(result.grid, folder / "map.yaml")
    save_map(result.world_grid(), folder / "map_world.yaml")  # in the truth map's frame
    save_png(
        render_exploration_frame(
            result.grid,
            result.slam.pose,
            keyframes=result.slam.keyframe_poses(),
            trail=result.est_trajectory,
            scale=3,
        ),
        folder / "map.png",
    )
    atomic_write_text(folder / "trajectory.csv", _trajectory_csv(result))
    if images:
        save_gif(images, folder / "explore.gif", frame_ms=120)


def _trajectory_csv(result: EpisodeResult) -> str:
    """Coverage and the true and estimated pose, one row per second."""
    buf = io.StringIO()
    wr = csv.writer(buf)
    wr.writerow(["t_s", "coverage", "x_m", "y_m", "yaw_rad", "est_x_m", "est_y_m", "est_yaw_rad"])
    for t, c, tr, es in zip(
        result.coverage_t, result.coverage, result.true_trajectory, result.est_trajectory, strict=True
    ):
        wr.writerow([f"{t:.1f}", f"{c:.5f}", *(f"{v:.4f}" for v in tr), *(f"{v:.4f}" for v in es)])
    return buf.getvalue()


def _metric_rows(m: EpisodeMetrics, threshold: float, gif: bool, folder: Path) -> list[tuple[str, str]]:
    """The summary table of one episode."""
    iou = m.map_iou
    left = f", {m.frontiers_left} frontiers left" if m.frontiers_left else ""
    return [
        ("stopped", f"{m.stop_reason} at {m.exploration_time:.0f} s (budget {m.budget:.0f} s){left}"),
        ("completed", f"{m.completed} (coverage_free >= {100 * threshold:.0f} %)"),
        (
            "coverage_free",
            f"{100 * m.coverage_free:.1f} %  (t90 {_t(m.t90)}, t95 {_t(m.t95)}, t99 {_t(m.t99)}); "
            f"known {100 * m.coverage_known:.1f} % of {m.reachable_area_m2:.0f} m^2"
            + (
                f"; {100 * m.coverage_free_fitted:.1f} % with the map's frame fitted to the truth"
                if m.coverage_free_fitted is not None
                else ""
            ),
        ),
        ("start", f"({m.start[0]:.2f}, {m.start[1]:.2f}, {m.start[2]:.2f}), {m.start_source}"),
        (
            "path length",
            f"{m.path_length:.1f} m"
            + ("" if m.turning_in_place_s is None else f"; {m.turning_in_place_s:.0f} s turning in place"),
        ),
        (
            "decisions",
            f"{m.decisions} ({m.goals_reached} goals reached, {m.aborts} aborted, "
            f"{m.sweeps} sweeps), "
            f"median {m.decision_ms_median or 0:.1f} ms"
            + ("" if m.artefact_goal_s is None else f"; {m.artefact_goal_s:.0f} s toward artefacts")
            + (
                ""
                if m.artefact_goal_after_t95_s is None
                else f" ({m.artefact_goal_after_t95_s:.0f} s after t95)"
            ),
        ),
        (
            "SLAM",
            f"ATE {m.ate if m.ate is not None else float('nan'):.3f} m"
            + (
                f" ({m.ate_fitted:.3f} m after a rigid fit: the map is turned {m.map_rotation_deg:+.1f}°)"
                if m.ate_fitted is not None and m.map_rotation_deg is not None
                else ""
            )
            + f", {m.loop_closures} loop closures, lost {m.tracking_lost} times",
        ),
        ("map IoU free / occupied", f"{iou['free']:.3f} / {iou['occupied']:.3f}"),
        ("SLAM-lost recoveries", f"{m.recoveries} ({m.recovered} back on track)"),
        (
            "wall time",
            f"{m.wall_time:.2f} s ({m.real_time_factor or 0:.0f}x real time"
            + (", drawing the GIF frames included)" if gif else ")"),
        ),
        ("written to", str(folder)),
    ]


def _t(v: float | None) -> str:
    return "-" if v is None else f"{v:.0f} s"


def sel_name_for_folder(selector: str) -> str:
    """``dqn:runs/models/model.pt`` -> ``dqn:model``; other selector names as they are."""
    if selector.startswith("dqn:"):
        return "dqn:" + Path(selector[4:]).stem
    return selector
