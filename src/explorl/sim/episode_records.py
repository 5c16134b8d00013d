"""What an exploration episode produces: decision records, animation frames, the result, store rows."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from explorl.core.types import Pose2
from explorl.decision.base import Candidate
from explorl.sim.episode_config import EpisodeConfig
from explorl.slam.system import Slam
from explorl.store.db import CandidateRow, DecisionRow
from explorl.world.gridmap import GridMap
from explorl.world.world import World


@dataclass(frozen=True)
class DecisionRecord:
    t: float
    pose: Pose2
    candidates: int
    chosen: int | None
    goal: tuple[float, float] | None
    decision_ms: float
    """the whole cycle: map, costmap, Dijkstra, frontiers, selection"""
    selector_ms: float
    kind: str
    """'decide' | 'retry' (next-best after an abort) | 'empty'"""
    candidate_xy: tuple[tuple[float, float], ...] = ()
    """every candidate's position"""
    utilities: tuple[float, ...] | None = None
    """every candidate's score, when the selector computes them (ExplORB's D-opt utility)"""
    gains: tuple[float, ...] = ()
    novelties: tuple[float, ...] = ()
    path_lengths: tuple[float, ...] = ()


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


@dataclass
class EpisodeResult:
    metrics: dict[str, Any]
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
