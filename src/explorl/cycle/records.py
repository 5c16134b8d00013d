"""What one decision leaves behind: the candidates it saw, what it chose, how long it took."""

from __future__ import annotations

from dataclasses import dataclass

from explorl.core.types import Pose2


@dataclass(frozen=True)
class DecisionRecord:
    t: float
    pose: Pose2
    candidates: int
    chosen: int | None
    goal: tuple[float, float] | None
    """where the robot was sent (the chosen candidate's goal, the end of its path)"""
    decision_ms: float
    """the whole cycle: map, costmap, Dijkstra, frontiers, selection"""
    selector_ms: float
    kind: str
    """'decide' | 'retry' (next best after an abort) | 'retry_second' (parity) | 'sweep' (a blacklisted
    region offered again) | 'fallback' (the selector declined every candidate; the nearest was taken)
    | 'empty'"""
    candidate_xy: tuple[tuple[float, float], ...] = ()
    """every candidate's frontier centroid"""
    utilities: tuple[float, ...] | None = None
    """every candidate's score, when the selector computes them (ExplORB's D-opt utility)"""
    gains: tuple[float, ...] = ()
    novelties: tuple[float, ...] = ()
    path_lengths: tuple[float, ...] = ()
