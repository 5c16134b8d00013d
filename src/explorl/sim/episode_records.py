"""What an exploration episode produces: decision records, animation frames, the result, store rows."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from explorl.core.types import Pose2
from explorl.cycle.records import DecisionRecord
from explorl.decision.base import Candidate
from explorl.sensors.scans import Scan
from explorl.sim.episode_config import EpisodeConfig
from explorl.sim.episode_metrics import EpisodeMetrics
from explorl.slam.system import Slam
from explorl.store.db import CandidateRow, DecisionRow
from explorl.world.gridmap import GridMap
from explorl.world.world import World


@dataclass(frozen=True)
class Frame:
    """What the episode looks like at one moment (for animations)."""

    t: float
    true_pose: Pose2
    pose: Pose2
    grid: GridMap
    frontier_xy: np.ndarray
    candidates: list[Candidate]
    goal: np.ndarray | None
    path: np.ndarray | None
    keyframes: np.ndarray
    coverage: float
    tracking: str
    scan: Scan | None = None
    """the last lidar scan (robot frame angles; its pose is the true pose)"""
    odom: Pose2 | None = None
    """the odometry reading (odom frame)"""
    velocity: tuple[float, float] = (0.0, 0.0)
    """(v [m/s], w [rad/s]) commanded at this step"""


@dataclass
class EpisodeResult:
    metrics: EpisodeMetrics
    coverage_t: np.ndarray
    coverage: np.ndarray
    true_trajectory: np.ndarray
    """[N, 3] world frame, one row per second"""
    est_trajectory: np.ndarray
    """[N, 3] map frame, one row per second"""
    grid: GridMap
    decisions: list[DecisionRecord]
    outcomes: dict[int, tuple[str, float, float]]
    """decision index -> (outcome, travel time [s], newly mapped area [m^2]); outcome is 'reached',
    'aborted', 'cancelled' (SLAM lost), 'replaced' (a fixed-rate re-decision) or 'unfinished'"""
    world: World
    slam: Slam
    config: EpisodeConfig

    def world_grid(self) -> GridMap:
        """The explored map in the world's frame (the truth map's), for comparing with outside tools:
        the same cells, the origin moved by the start pose."""
        return grid_in_world(self.grid, self.world.spawn)


def grid_in_world(grid: GridMap, start: Pose2) -> GridMap:
    """``grid`` (map frame = the start pose) with its origin expressed in the world frame."""
    o = start.compose(Pose2(*grid.origin))
    return GridMap(grid.data, grid.resolution, (o.x, o.y, o.yaw))


def decision_rows(result: EpisodeResult) -> list[DecisionRow]:
    """The episode's decisions with a goal, as store rows (candidates, utilities, outcome)."""
    rows = []
    for i, d in enumerate(result.decisions):
        if d.chosen is None:
            continue
        n = len(d.candidate_xy)
        outcome = result.outcomes.get(i)
        cands = tuple(
            CandidateRow(
                d.candidate_xy[j][0],
                d.candidate_xy[j][1],
                None if d.utilities is None else d.utilities[j],
                d.gains[j] if d.gains else None,
                d.novelties[j] if d.novelties else None,
                d.path_lengths[j] if d.path_lengths else None,
            )
            for j in range(n)
        )
        rows.append(
            DecisionRow(
                d.t,
                d.pose.x,
                d.pose.y,
                d.pose.yaw,
                cands,
                d.chosen,
                outcome[0] if outcome else None,
                outcome[1] if outcome else None,
                outcome[2] if outcome else None,
            )
        )
    return rows
