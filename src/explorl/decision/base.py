"""The one selector protocol every frontier selector implements, heuristic or learned.

A selector sees what the robot knows (estimated pose and map, candidates, the pose graph), never the
ground truth, and returns the index of the candidate to visit, or None for no goal.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from explorl.core.types import Pose2
from explorl.slam.covisibility import CovisibilityGraph
from explorl.world.gridmap import GridMap


@dataclass(frozen=True, eq=False)
class Candidate:
    """A frontier centroid the robot could drive to (map frame)."""

    position: np.ndarray
    """(x, y) [m]"""
    gain: float
    """unknown area within 1.0 m [m^2] (the original's information gain)"""
    novelty: float
    """unknown fraction within 0.5 m (ExplORB's sigma_f)"""
    size: int
    """frontier cells in its cluster"""
    path: np.ndarray
    """planned path [M, 2] from the robot"""
    path_length: float
    """[m]"""
    utility: float | None = None
    """a selector's score, when it computes one (e.g. ExplORB's D-opt utility)"""

    @property
    def euclidean_distance(self) -> float:
        return float(np.hypot(*(self.path[-1] - self.path[0]))) if len(self.path) else 0.0


@dataclass(eq=False)
class DecisionContext:
    t: float
    """simulated time [s]"""
    pose: Pose2
    """estimated robot pose (map frame)"""
    candidates: list[Candidate]
    grid: GridMap
    """the estimated occupancy grid (map frame)"""
    graph: CovisibilityGraph | None = None
    last_goal: np.ndarray | None = None
    """the previous goal, if any"""
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    """the selector's seeded stream"""
    keyframe_landmarks: list[np.ndarray] | None = None
    """landmark ids each keyframe of ``graph`` observes (selectors with ``needs_graph``)"""
    landmark_ids: np.ndarray | None = None
    landmark_xy: np.ndarray | None = None
    """estimated positions of the mapped landmarks (map frame)"""
    utilities: list[float] | None = None
    """filled by selectors that score every candidate (recorded with the decision)"""


@runtime_checkable
class FrontierSelector(Protocol):
    name: str
    clustering: str
    """'mean_shift' (the original's filter) or 'components' (explore_lite)"""

    def select(self, ctx: DecisionContext) -> int | None: ...
