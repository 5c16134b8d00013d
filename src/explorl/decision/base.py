"""The one selector protocol every frontier selector implements, heuristic or learned.

A selector sees what the robot knows (estimated pose and map, candidates, the pose graph), never the
ground truth, and returns a :class:`Choice`: the index of the candidate to visit (or None for no goal)
and, when it scores every candidate, the scores. What it needs beyond the candidates is declared:
``needs_graph`` asks for the pose graph and the landmarks; an optional ``graph_min_shared`` (int or
None) asks for a covisibility threshold other than the SLAM's own. Nothing is written back into the
context.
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
    """A frontier the robot could drive to (map frame): its centroid and the reachable goal."""

    centroid: np.ndarray
    """(x, y) of the frontier cluster's centre [m] (what the original records)"""
    goal: np.ndarray
    """(x, y) the robot is sent to [m]: the end of ``path``; the centroid itself unless it lies in an
    inscribed or lethal cell, when it is the nearest free frontier cell of the same cluster"""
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
    parity: bool = False
    """the run reproduces the original's quirks (``--parity``); ExplORB then aliases its real edge
    weights as the original's ``Map.py`` does"""


@dataclass(frozen=True, eq=False)
class Choice:
    """A selector's answer: the chosen candidate and, when it scores every candidate, the scores."""

    index: int | None
    """the candidate to visit, or None for no goal"""
    scores: tuple[float, ...] | None = None
    """one per candidate, the score that was maximised (recorded with the decision)"""
    overlays: tuple[np.ndarray, ...] = ()
    """optional points per candidate to draw (ExplORB's hallucinated nodes), for markers and pictures"""


@runtime_checkable
class FrontierSelector(Protocol):
    name: str
    clustering: str
    """'mean_shift' (the original's filter) or 'components' (explore_lite)"""
    needs_graph: bool
    """whether the context must carry the pose graph and the landmarks"""

    def select(self, ctx: DecisionContext) -> Choice: ...


def best_of(scores: list[float] | np.ndarray) -> Choice:
    """The argmax of ``scores`` as a Choice that carries them (None when empty)."""
    if len(scores) == 0:
        return Choice(None)
    arr = np.asarray(scores, dtype=float)
    return Choice(int(np.argmax(arr)), tuple(float(v) for v in arr))
