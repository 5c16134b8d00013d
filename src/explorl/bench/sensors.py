"""Sensor throughput on a world, single core, after JIT warm-up.

Scans are timed one call at a time from Python (what the simulator does each step), at seeded random
free poses with clearance >= the robot radius.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from explorl.core.config import SensorsConfig
from explorl.core.rng import make_rng
from explorl.core.types import Pose2
from explorl.sensors.suite import SensorSuite
from explorl.world.world import World


@dataclass(frozen=True)
class SensorBenchResult:
    world: str
    depth_scans_per_s: float
    lidar_scans_per_s: float
    camera_obs_per_s: float
    depth_beams: int
    lidar_beams: int
    landmarks: int
    poses: int

    def rows(self) -> list[tuple[str, str, str]]:
        return [
            ("depth fan", f"{self.depth_beams} beams, 90°, 4 m", f"{self.depth_scans_per_s:,.0f} scans/s"),
            ("lidar", f"{self.lidar_beams} beams, 360°, 3.5 m", f"{self.lidar_scans_per_s:,.0f} scans/s"),
            (
                "landmark camera",
                f"{self.landmarks} landmarks, 6 m detection range",
                f"{self.camera_obs_per_s:,.0f} obs/s",
            ),
        ]


def random_free_poses(world: World, n: int, seed: int, min_clearance_m: float = 0.15) -> list[Pose2]:
    rng = make_rng(seed, "bench", "poses")
    iy, ix = np.nonzero(world.clearance >= min_clearance_m)
    pick = rng.integers(0, len(ix), size=n)
    x, y = world.truth.cell_to_world(ix[pick], iy[pick])
    yaw = rng.uniform(-math.pi, math.pi, size=n)
    return [Pose2(float(a), float(b), float(c)) for a, b, c in zip(x, y, yaw, strict=True)]


def _rate(fn: Callable[[Pose2], object], poses: list[Pose2], min_seconds: float) -> float:
    n = 0
    t0 = time.perf_counter()
    while True:
        for p in poses:
            fn(p)
        n += len(poses)
        dt = time.perf_counter() - t0
        if dt >= min_seconds:
            return n / dt


def bench_sensors(
    world: World, seconds: float = 1.0, seed: int = 0, config: SensorsConfig | None = None
) -> SensorBenchResult:
    suite = SensorSuite(world, config)
    poses = random_free_poses(world, 2000, seed)
    rng = make_rng(seed, "bench", "noise")
    # warm-up: compile (or load from cache) every kernel
    suite.depth.ranges_exact(poses[0])
    suite.lidar.ranges_exact(poses[0])
    suite.camera.observe(poses[0], 0.0, rng)
    depth = _rate(suite.depth.ranges_exact, poses, seconds)
    lidar = _rate(suite.lidar.ranges_exact, poses, seconds)
    cam = _rate(lambda p: suite.camera.observe(p, 0.0, rng), poses, seconds)
    return SensorBenchResult(
        world=world.name,
        depth_scans_per_s=depth,
        lidar_scans_per_s=lidar,
        camera_obs_per_s=cam,
        depth_beams=suite.depth.config.n_beams,
        lidar_beams=suite.lidar.config.n_beams,
        landmarks=len(world.landmarks),
        poses=len(poses),
    )
