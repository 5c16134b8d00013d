"""Where an episode's wall time goes, stage by stage (``explorl bench profile``), and how the cost grows
with the map (``explorl bench scale``)."""

from __future__ import annotations

import resource
import sys
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass, field, replace
from typing import Any

from explorl.bench.kernels import KernelTimes, kernel_rows, timing_kernels
from explorl.core.timing import collecting
from explorl.sim.episode import EpisodeConfig, run_episode
from explorl.sim.plant import STEP_KINDS, Plant

DECISION_STAGES = (
    "map read (read-back, rebuilds, grid)", "costmap", "dijkstra from the robot", "frontier detection",
    "clustering", "candidate paths", "selection",
)  # fmt: skip


@dataclass(frozen=True)
class Profile:
    world: str
    selector: str
    simulated_s: float
    wall_s: float
    rows: list[tuple[str, str, float]]
    """(group, stage, seconds); the stages add up to ``wall_s``"""
    decisions: int
    decision_ms_median: float
    decision_ms_p95: float
    steps: list[tuple[str, int, float]] = field(default_factory=list)
    """(kind of step, steps, seconds of the plant's step) per :data:`~explorl.sim.plant.STEP_KINDS`,
    then ('outside the plant', steps, the rest of the wall time: decisions, following, the loop)"""
    kernels: list[tuple[str, int, float]] = field(default_factory=list)
    """with ``kernels``: (kernel, calls from Python, seconds), dearest first, then iSAM2's updates"""
    compiled_s: float | None = None
    """with ``kernels``: the seconds inside them and iSAM2's updates (the rest is Python, numpy, ...)"""

    @property
    def real_time_factor(self) -> float:
        return self.simulated_s / self.wall_s if self.wall_s > 0 else float("nan")

    def table(self) -> list[tuple[str, ...]]:
        per = 1e3 / self.simulated_s if self.simulated_s > 0 else float("nan")
        return [
            (group, name, f"{s:.3f}", f"{100 * s / self.wall_s:.1f}", f"{s * per:.2f}")
            for group, name, s in self.rows
        ]

    def kernel_title(self) -> str:
        c = self.compiled_s or 0.0
        return (
            f"compiled code: {c:.3f} s of {self.wall_s:.3f} s ({100 * c / self.wall_s:.0f} %), the package's "
            f"numba kernels called from Python and iSAM2's updates; the rest ({self.wall_s - c:.3f} s) is "
            "Python, numpy and gtsam's other calls"
        )

    def kernel_table(self) -> list[tuple[str, ...]]:
        return [
            (name, str(n), f"{sec:.3f}", f"{100 * sec / self.wall_s:.1f}", f"{1e6 * sec / max(n, 1):.1f}")
            for name, n, sec in self.kernels
        ]

    def step_table(self) -> list[tuple[str, ...]]:
        return [
            (kind, str(n), f"{sec:.3f}", f"{100 * sec / self.wall_s:.1f}", f"{1e6 * sec / max(n, 1):.0f}")
            for kind, n, sec in self.steps
        ]


PROFILE_HEADER = ["layer", "stage", "wall [s]", "share %", "ms per simulated s"]
STEP_HEADER = ["kind of step", "steps", "wall [s]", "share %", "us per step"]
KERNEL_HEADER = ["compiled kernel", "calls", "wall [s]", "share %", "us per call"]


def profile_episode(cfg: EpisodeConfig, kernels: bool = False) -> Profile:
    """Run ``cfg`` once with the stage timers on; SLAM's parts come from its own counters. With
    ``kernels``, every call from Python into a numba kernel is timed too (:mod:`explorl.bench.kernels`)."""
    plants: list[Plant] = []
    timed: AbstractContextManager[KernelTimes] = timing_kernels() if kernels else nullcontext({})
    with collecting() as st, timed as kt:
        res = run_episode(cfg, on_plant=plants.append)
    m = res.metrics
    wb = dict(m.wall_breakdown)
    slam = res.slam
    split = slam.step_split
    occ = float(slam.mapping_seconds)
    cov = float(slam.covisibility_seconds)
    parts = [
        ("landmark camera (detections, noise)", split["camera"]),
        ("iSAM2 updates", split["isam2"]),
        ("read-backs of the whole solution", split["read-backs"]),
        ("map rebuilds after loop closures", split["rebuilds"]),
        ("occupancy updates (depth scans, integration)", occ),
        ("covisibility graph", cov),
    ]
    rows: list[tuple[str, str, float]] = [
        ("robot", "kinematics, odometry, sensor poses", wb.get("robot", 0.0)),
        ("robot", "lidar", wb.get("lidar", 0.0)),
        (
            "SLAM",
            "front end: tracking, keyframes, refinement",
            wb.get("slam", 0.0) - sum(s for _, s in parts),
        ),
        *[("SLAM", name, s) for name, s in parts],
    ]
    inside = 0.0
    for name in DECISION_STAGES:
        rows.append(("decision", name, st.get(name, 0.0)))
        inside += st.get(name, 0.0)
    rows.append(
        ("decision", "the rest (gains, novelty, filter, bookkeeping)", wb.get("decisions", 0.0) - inside)
    )
    rows.append(("following", "goal checks, replanning", wb.get("planning", 0.0)))
    rows.append(("evaluation", "coverage against the truth", wb.get("coverage", 0.0)))
    if "rrt" in wb:
        rows.append(("decision", "RRT detectors", wb["rrt"]))
    follower, trace = st.get("path follower", 0.0), st.get("trace", 0.0)
    rows.append(("following", "path follower (carrot)", follower))
    rows.append(("loop", "trace (coverage curve, frames)", trace - wb.get("coverage", 0.0)))
    rows.append(
        (
            "loop",
            "the rest (the loop itself, recovery, records)",
            m.wall_time - sum(wb.values()) - follower - trace + wb.get("coverage", 0.0),
        )
    )
    kinds = plants[0].step_kinds
    steps = [(kind, int(kinds[kind][0]), float(kinds[kind][1])) for kind in STEP_KINDS]
    n_steps = sum(n for _, n, _ in steps)
    steps.append(("outside the plant", n_steps, float(m.wall_time) - sum(sec for _, _, sec in steps)))
    krows: list[tuple[str, int, float]] = []
    compiled = None
    if kernels:
        backend = slam.backend
        n_updates = len(backend.update_seconds) if backend is not None else 0
        krows = [*kernel_rows(kt), ("iSAM2 updates (gtsam)", n_updates, split["isam2"])]
        compiled = sum(sec for _, n, sec in krows)
    return Profile(
        m.world, m.selector, float(m.exploration_time), float(m.wall_time), rows, int(m.decisions),
        float(m.decision_ms_median or 0.0), float(m.decision_ms_p95 or 0.0), steps, krows, compiled,
    )  # fmt: skip


def peak_rss_mb() -> float:
    """This process's peak resident memory [MB] (ru_maxrss: KiB on Linux, bytes on macOS)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024 * 1024) if sys.platform == "darwin" else peak / 1024


SCALE_WARM_UP = "aws_house"
"""the world of ``bench scale``'s warm-up: small, so it adds little to the peak memory measured"""


def scale_task(cfg: EpisodeConfig) -> dict[str, Any]:
    """One episode of ``bench scale`` in a fresh worker: its cost, decision times and peak memory.

    The worker first runs 30 s of the same selector on :data:`SCALE_WARM_UP`, as every other bench
    warms up: loading the compiled kernels from numba's cache is ~0.5 s a process, a fifth of the
    smallest size's episode, which made it read dear and the growth to the largest read low."""
    run_episode(replace(cfg, world=SCALE_WARM_UP, start=None, budget_s=min(30.0, cfg.budget_s or 30.0)))
    res = run_episode(cfg)
    m = res.metrics
    return {
        "world": m.world,
        "free_m2": float(m.reachable_area_m2),
        "sim_s": float(m.exploration_time),
        "wall_s": float(m.wall_time),
        "ms_per_sim_s": 1e3 * float(m.wall_time) / max(float(m.exploration_time), 1e-9),
        "decision_ms_median": float(m.decision_ms_median or 0.0),
        "decision_ms_p95": float(m.decision_ms_p95 or 0.0),
        "decisions": int(m.decisions),
        "coverage_free": float(m.coverage_free),
        "peak_rss_mb": peak_rss_mb(),
    }
