"""SLAM cost on a fixed drive: the scripted route of a world, repeated for a given simulated time.

Two runs after a short warm-up (JIT compilation and GTSAM start-up): SLAM on (iSAM2 back end) and
perfect localisation. Wall time covers the whole drive (robot, odometry, sensors, SLAM), on one core.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from explorl.core.config import SlamConfig
from explorl.sim.slam_drive import SlamReport, run_slam_drive
from explorl.world.world import World


@dataclass(frozen=True)
class SlamBenchResult:
    slam: SlamReport
    perfect: SlamReport
    full_rebuild_ms: float
    """re-integrating every stored scan of the SLAM run once"""
    scans: int

    def rows(self) -> list[tuple[str, str, str]]:
        s, p = self.slam, self.perfect
        return [
            ("simulated drive", f"{s.world}, scripted route", f"{s.sim_seconds:.0f} s"),
            ("wall time, SLAM on", f"{s.keyframes} keyframes, {s.edges} edges", f"{s.wall_seconds:.2f} s"),
            ("  per simulated second", "", f"{1e3 * s.wall_seconds / s.sim_seconds:.2f} ms"),
            ("  real-time factor", "", f"{s.real_time_factor:,.0f}x"),
            (
                "  iSAM2 update",
                f"{s.optimisation_updates} updates ({s.optimisation_total_s:.2f} s in all)",
                f"median {s.optimisation_median_ms:.2f} ms, p95 {s.optimisation_p95_ms:.2f} ms",
            ),
            (
                "  optimisation per keyframe",
                f"{s.keyframes} keyframes",
                f"{1e3 * s.optimisation_total_s / max(s.keyframes, 1):.2f} ms",
            ),
            ("  map rebuild", f"{self.scans} scans", f"{self.full_rebuild_ms:.1f} ms"),
            ("wall time, perfect localisation", f"{p.keyframes} keyframes", f"{p.wall_seconds:.2f} s"),
            ("  real-time factor", "", f"{p.real_time_factor:,.0f}x"),
            (
                "ATE SLAM / odometry",
                "keyframes vs ground truth",
                f"{s.ate_m:.3f} m / {s.odometry_ate_m:.3f} m",
            ),
            ("loop closures, lost", "", f"{s.loop_closures}, {s.lost_events} ({s.lost_seconds:.0f} s lost)"),
        ]


def bench_slam(world: World, duration_s: float = 600.0, seed: int = 0) -> SlamBenchResult:
    for perfect in (False, True):  # warm-up
        run_slam_drive(world, duration_s=20.0, seed=seed, config=SlamConfig(perfect=perfect))
    slam_report, slam, _ = run_slam_drive(world, duration_s=duration_s, seed=seed)
    perfect_report, _, _ = run_slam_drive(
        world, duration_s=duration_s, seed=seed, config=SlamConfig(perfect=True)
    )
    t0 = time.perf_counter()
    slam.rebuild_map(whole=True)
    rebuild_ms = (time.perf_counter() - t0) * 1e3
    return SlamBenchResult(slam_report, perfect_report, rebuild_ms, slam.n_scans)
