"""Depth scans anchored to keyframes: what the occupancy map is rebuilt from when the pose graph moves.

Each scan is stored with its keyframe and its pose relative to that keyframe, so its map-frame pose
follows the keyframe's estimate. ``at`` and ``box`` keep where each scan was last integrated and the
cells it visited there, so a rebuild re-integrates only what the moved scans meet
(:meth:`~explorl.slam.occupancy.OccupancyGrid.rebuild`).
"""

from __future__ import annotations

import numpy as np

from explorl.core.types import compose_poses
from explorl.sensors.scans import Scan
from explorl.slam.occupancy import OccupancyGrid
from explorl.slam.state import Growing


class KeyframeScans:
    """The stored depth scans: keyframe index, pose relative to it, ranges and hits (one beam fan)."""

    def __init__(self) -> None:
        self.angles: np.ndarray | None = None
        self.kf: list[int] = []
        self.rel = Growing((3,))
        self.at = Growing((3,))
        """the pose each stored scan is in the map at, and the cells it visits there (for rebuilds)"""
        self.box = Growing((4,), dtype=np.int64)
        self.ranges: Growing | None = None
        self.hits: Growing | None = None

    def __len__(self) -> int:
        return len(self.kf)

    def add(self, occupancy: OccupancyGrid, k: int, rel: np.ndarray, at: np.ndarray, scan: Scan) -> None:
        """Store ``scan``, taken at ``rel`` from keyframe ``k`` (map-frame pose ``at``), and integrate it."""
        if self.angles is None:
            self.angles = np.ascontiguousarray(scan.angles, dtype=np.float64)
            self.ranges = Growing((len(scan.angles),))
            self.hits = Growing((len(scan.angles),), dtype=np.bool_)
        assert self.ranges is not None and self.hits is not None
        self.kf.append(k)
        self.rel.append(rel)
        self.ranges.append(scan.ranges)
        self.hits.append(scan.hit)
        self.at.append(at)
        self.box.append(occupancy.integrate(at[None, :], self.angles, scan.ranges, scan.hit)[0])

    def poses(self, keyframes: np.ndarray) -> np.ndarray:
        """[S, 3] the scans' poses (map frame) given the keyframes' estimates [K, 3]."""
        kf = np.asarray(self.kf, dtype=np.int64)
        return compose_poses(keyframes[kf], self.rel.view)

    def rebuild(self, occupancy: OccupancyGrid, keyframes: np.ndarray, whole: bool = False) -> bool:
        """``occupancy`` as the map of every scan at its keyframe's estimate; only the part the scans
        that moved meet is re-integrated (the same map), unless ``whole``. False when no scan is stored."""
        if self.ranges is None or self.hits is None or self.angles is None:
            return False
        poses, ranges, hits = self.poses(keyframes), self.ranges.view, self.hits.view
        if whole:
            occupancy.reset()
            self.box.replace(occupancy.integrate(poses, self.angles, ranges, hits))
            self.at.replace(poses)
        else:
            occupancy.rebuild(poses, self.angles, ranges, hits, self.at.view, self.box.view)
        return True
