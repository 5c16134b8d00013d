"""Depth scans anchored to keyframes: what the occupancy map is rebuilt from when the pose graph moves.

Each scan is stored with its keyframe and its pose relative to that keyframe, so its map-frame pose
follows the keyframe's estimate. ``at`` and ``box`` keep where each scan was last integrated and the
cells it visited there, so a rebuild re-integrates only what the moved scans meet
(:meth:`~explorl.slam.occupancy.OccupancyGrid.rebuild`), and only scans that moved by more than
``OccupancyConfig.rebuild_tolerance_m`` count as moved.
"""

from __future__ import annotations

import numpy as np

from explorl.core.types import compose_poses
from explorl.sensors.scans import Scan
from explorl.slam.occupancy import OccupancyGrid, ScanVotes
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
        self.votes = ScanVotes()
        """what each stored scan voted where it is in the map (a rebuild replays the scans that stay)"""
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
        self.box.append(occupancy.integrate_scan(at, self.angles, scan.ranges, scan.hit, self.votes))

    def poses(self, keyframes: np.ndarray) -> np.ndarray:
        """[S, 3] the scans' poses (map frame) given the keyframes' estimates [K, 3]."""
        kf = np.asarray(self.kf, dtype=np.int64)
        return compose_poses(keyframes[kf], self.rel.view)

    def rebuild(
        self, occupancy: OccupancyGrid, keyframes: np.ndarray, whole: bool = False, tolerance_m: float = 0.0
    ) -> bool:
        """``occupancy`` as the map of every scan at its keyframe's estimate; only the part the scans
        that moved meet is re-integrated (the same map), unless ``whole``. With ``tolerance_m``, a scan
        stays where the map has it while :func:`beam_displacement` to its estimate is at most that: the
        map of the scans at those poses, each within the tolerance of its estimate (``whole`` ignores
        it). False when no scan is stored."""
        if self.ranges is None or self.hits is None or self.angles is None:
            return False
        poses, ranges, hits = self.poses(keyframes), self.ranges.view, self.hits.view
        if whole:
            occupancy.reset()
            self.votes.clear()
            self.box.replace(occupancy.integrate(poses, self.angles, ranges, hits, self.votes))
            self.at.replace(poses)
            return True
        at = self.at.view
        if tolerance_m > 0:
            stay = beam_displacement(at, poses, ranges) <= tolerance_m
            poses[stay] = at[stay]
        occupancy.rebuild(poses, self.angles, ranges, hits, at, self.box.view, self.votes)
        return True


def beam_displacement(a: np.ndarray, b: np.ndarray, ranges: np.ndarray) -> np.ndarray:
    """[S] a bound on how far any point of a scan's beams moves between its poses ``a`` and ``b``
    [S, 3]: |dxy| + its farthest range x |dyaw| (a point at distance r from the sensor moves by at most
    r |dyaw| when the pose turns, ``ranges`` [S, B] the beams' ranges). The occupancy vote looks a hit
    cell up ``hit_offset_m`` past the range, which moves by that x |dyaw| more."""
    dyaw = np.abs(np.remainder(b[:, 2] - a[:, 2] + np.pi, 2 * np.pi) - np.pi)
    reach = ranges.max(axis=1) if ranges.shape[1] else np.zeros(len(a))
    return np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]) + reach * dyaw
