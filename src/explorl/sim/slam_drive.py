"""SLAM on a scripted drive: build a SLAM system for a world, drive its route, score the result."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from explorl.core.config import OdometryNoiseConfig, SensorsConfig, SlamConfig
from explorl.core.types import Pose2
from explorl.sim.drive import DriveResult, scripted_drive
from explorl.slam.metrics import MapAccuracy, ate, map_accuracy, rpe
from explorl.slam.system import Slam
from explorl.world.world import World


def slam_map_bounds(world: World, margin_m: float) -> tuple[float, float, float, float]:
    """The world's bounding box in the map frame (the start pose), grown by ``margin_m``."""
    x0, y0, x1, y1 = world.truth.bounds()
    inv = world.spawn.inverse()
    corners = [inv.compose(Pose2(x, y, 0.0)) for x in (x0, x1) for y in (y0, y1)]
    xs = [p.x for p in corners]
    ys = [p.y for p in corners]
    return min(xs) - margin_m, min(ys) - margin_m, max(xs) + margin_m, max(ys) + margin_m


def make_slam(
    world: World,
    config: SlamConfig | None = None,
    *,
    odometry: OdometryNoiseConfig | None = None,
    sensors: SensorsConfig | None = None,
) -> Slam:
    cfg = config or SlamConfig()
    return Slam(
        slam_map_bounds(world, cfg.occupancy.margin_m),
        cfg,
        odometry_noise=odometry,
        camera=(sensors or SensorsConfig()).camera,
    )


@dataclass(frozen=True)
class SlamReport:
    world: str
    mode: str
    sim_seconds: float
    wall_seconds: float
    slam_seconds: float
    """time inside Slam.step (includes the camera reads it asks for)"""
    keyframes: int
    edges: int
    landmarks: int
    ate_m: float
    odometry_ate_m: float
    rpe_trans_m: float
    rpe_rot_rad: float
    loop_closures: int
    lost_events: int
    lost_seconds: float
    optimisation_median_ms: float
    optimisation_p95_ms: float
    optimisation_total_s: float
    optimisation_updates: int
    rebuilds: int
    rebuild_median_ms: float
    map: MapAccuracy

    @property
    def real_time_factor(self) -> float:
        return self.sim_seconds / self.wall_seconds if self.wall_seconds > 0 else math.inf


def _lost_seconds(slam: Slam, end_t: float) -> float:
    total, since = 0.0, None
    for e in slam.events:
        if e.kind == "lost":
            since = e.t
        elif e.kind == "relocalised" and since is not None:
            total += e.t - since
            since = None
    return total + (end_t - since if since is not None else 0.0)


def run_slam_drive(
    world: World,
    *,
    duration_s: float = 600.0,
    seed: int = 0,
    config: SlamConfig | None = None,
    odometry: OdometryNoiseConfig | None = None,
    sensors: SensorsConfig | None = None,
    repeat_route: bool = True,
) -> tuple[SlamReport, Slam, DriveResult]:
    """Drive the world's scripted route for ``duration_s`` with SLAM and score it against ground truth."""
    slam = make_slam(world, config, odometry=odometry, sensors=sensors)
    t0 = time.perf_counter()
    drive = scripted_drive(
        world,
        seed=seed,
        duration_s=duration_s,
        odometry_config=odometry,
        sensors_config=sensors,
        scan_every=0,
        slam=slam,
        repeat_route=repeat_route,
    )
    est = slam.keyframe_poses()  # final read-back (may close a loop and rebuild the map)
    wall = time.perf_counter() - t0
    truth = slam.keyframe_truth()
    odo = slam.keyframe_odometry()
    assert truth is not None
    opt = np.asarray(slam.optimisation_seconds) * 1e3
    reb = np.asarray(slam.rebuild_seconds) * 1e3
    err = rpe(est, truth)
    end_t = float(drive.times[-1]) if len(drive.times) else 0.0
    report = SlamReport(
        world=world.name,
        mode="perfect" if slam.config.perfect else "slam",
        sim_seconds=end_t,
        wall_seconds=wall,
        slam_seconds=slam.step_seconds,
        keyframes=slam.n_keyframes,
        edges=len(slam.edges),
        landmarks=len(slam.landmark_estimates()[0]),
        ate_m=ate(est, truth, world.spawn),
        odometry_ate_m=ate(odo, truth, Pose2(0.0, 0.0, 0.0)),
        rpe_trans_m=err.trans_rmse_m,
        rpe_rot_rad=err.rot_rmse_rad,
        loop_closures=slam.loop_closures,
        lost_events=sum(e.kind == "lost" for e in slam.events),
        lost_seconds=_lost_seconds(slam, end_t),
        optimisation_median_ms=float(np.median(opt)) if len(opt) else 0.0,
        optimisation_p95_ms=float(np.percentile(opt, 95)) if len(opt) else 0.0,
        optimisation_total_s=float(opt.sum() / 1e3),
        optimisation_updates=len(opt),
        rebuilds=len(reb),
        rebuild_median_ms=float(np.median(reb)) if len(reb) else 0.0,
        map=map_accuracy(slam.occupancy_map(), world.truth, world.spawn),
    )
    return report, slam, drive
