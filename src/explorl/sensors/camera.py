"""The landmark camera: the visual front end that ORB-SLAM's feature tracking plays in the original.

A landmark is visible when it lies in front of the camera (0 < depth <= ``detection_range_m``, depth
along the optical axis), inside the horizontal field of view, and the straight line to it crosses no
solid cell. Each visible landmark is detected with a probability that falls with the turn rate (motion
blur), and measured as (range, bearing) with Gaussian noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from explorl.core.config import LandmarkCameraConfig
from explorl.core.memory import trim
from explorl.core.types import Pose2
from explorl.sensors.raycast import bucketed_points_in_view
from explorl.world.gridmap import GridMap


@dataclass(frozen=True, eq=False)
class LandmarkObservation:
    """Detected landmark ``ids`` with measured ``ranges`` [m] and ``bearings`` [rad] (robot frame)."""

    pose: Pose2
    ids: np.ndarray
    ranges: np.ndarray
    bearings: np.ndarray

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def points_robot_frame(self) -> np.ndarray:
        return np.column_stack([self.ranges * np.cos(self.bearings), self.ranges * np.sin(self.bearings)])


class LandmarkCamera:
    def __init__(
        self,
        grid: GridMap,
        solid: np.ndarray,
        landmarks_xy: np.ndarray,
        config: LandmarkCameraConfig | None = None,
    ):
        self.config = config or LandmarkCameraConfig()
        self.grid = grid
        self.solid = np.ascontiguousarray(solid, dtype=np.uint8)
        self.xy = np.ascontiguousarray(landmarks_xy, dtype=np.float64)
        gx, gy = grid.world_to_grid(self.xy[:, 0], self.xy[:, 1])
        self._gxy = np.ascontiguousarray(np.column_stack([gx, gy]))
        self._tan_half = math.tan(self.config.hfov_rad / 2)
        self._buf = np.empty(len(self.xy), dtype=np.int64)
        # landmarks bucketed by position (buckets of a quarter of the detection range): a query reads
        # the buckets its view's bounding box meets, not every landmark of the world
        self._bucket = max(self.config.detection_range_m / grid.resolution / 4, 1.0)
        self._o = (float(gx.min()), float(gy.min())) if len(gx) else (0.0, 0.0)
        bx = np.floor((gx - self._o[0]) / self._bucket).astype(np.int64)
        by = np.floor((gy - self._o[1]) / self._bucket).astype(np.int64)
        self._nbx = int(bx.max()) + 1 if len(bx) else 1
        self._nby = int(by.max()) + 1 if len(by) else 1
        key = by * self._nbx + bx
        self._items = np.ascontiguousarray(np.argsort(key, kind="stable"), dtype=np.int64)
        counts = np.bincount(key, minlength=self._nbx * self._nby)
        self._start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        del gx, gy, bx, by, key, counts
        trim()  # the temporaries of a big world's million landmarks (tens of MB) back to the OS

    def _query(self, pose: Pose2, occlusion: bool) -> np.ndarray:
        gx, gy = self.grid.grid_point(pose.x, pose.y)
        heading = pose.yaw - self.grid.origin[2]
        n = bucketed_points_in_view(
            self.solid,
            self._gxy,
            self._start,
            self._items,
            self._bucket,
            self._o[0],
            self._o[1],
            self._nbx,
            self._nby,
            gx,
            gy,
            math.cos(heading),
            math.sin(heading),
            self.config.detection_range_m / self.grid.resolution,
            self._tan_half,
            occlusion,
            0.0,
            self._buf,
        )
        return self._buf[:n].copy()

    def in_frustum(self, pose: Pose2) -> np.ndarray:
        """Indices of landmarks inside the frustum (depth and field of view, no occlusion test)."""
        return self._query(pose, False)

    def visible(self, pose: Pose2) -> np.ndarray:
        """Indices of landmarks in the frustum with line of sight (noise-free, always detected)."""
        return self._query(pose, True)

    def observe(self, pose: Pose2, angular_speed_rps: float, rng: np.random.Generator) -> LandmarkObservation:
        """Detections with motion-blur drop-out and range/bearing noise."""
        idx = self.visible(pose)
        p = self.config.detection_probability(angular_speed_rps)
        idx = idx[rng.random(idx.size) < p]
        noise = rng.standard_normal((2, idx.size))
        c = self.config
        ranges, bearings = _measure(
            self.xy,
            idx,
            pose.x,
            pose.y,
            pose.yaw,
            noise,
            c.range_noise_m,
            c.range_noise_per_m,
            c.bearing_noise_rad,
        )
        return LandmarkObservation(pose, idx, ranges, bearings)


@nb.njit(cache=True, nogil=True)
def _measure(
    xy: np.ndarray,
    idx: np.ndarray,
    px: float,
    py: float,
    yaw: float,
    noise: np.ndarray,
    range_noise: float,
    range_noise_per_m: float,
    bearing_noise: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(ranges, bearings) of landmarks ``xy[idx]`` from (px, py, yaw) with the standard normal draws
    ``noise`` [2, N] scaled to the range and bearing noise (the range never below 0, the bearing
    wrapped to [-pi, pi)); the same bits as numpy's element-wise arithmetic, in one call."""
    n = idx.shape[0]
    ranges = np.empty(n)
    bearings = np.empty(n)
    for k in range(n):
        dx = xy[idx[k], 0] - px
        dy = xy[idx[k], 1] - py
        r = math.hypot(dx, dy)
        ranges[k] = max(r + (range_noise + range_noise_per_m * r) * noise[0, k], 0.0)
        b = math.atan2(dy, dx) + (bearing_noise * noise[1, k] - yaw + math.pi)
        bearings[k] = b % (2 * math.pi) - math.pi
    return ranges, bearings


def visible_bruteforce(
    grid: GridMap, solid: np.ndarray, xy: np.ndarray, pose: Pose2, config: LandmarkCameraConfig
) -> np.ndarray:
    """Reference for :meth:`LandmarkCamera.visible` (tests only): per landmark, Python frustum check and
    brute-force occlusion against every solid cell."""
    from explorl.sensors.raycast import cast_ray_bruteforce

    out = []
    gx, gy = grid.world_to_grid(pose.x, pose.y)
    for i, (lx, ly) in enumerate(xy):
        dx, dy = lx - pose.x, ly - pose.y
        depth = math.cos(pose.yaw) * dx + math.sin(pose.yaw) * dy
        lateral = -math.sin(pose.yaw) * dx + math.cos(pose.yaw) * dy
        if not (
            0.0 < depth <= config.detection_range_m and abs(lateral) <= depth * math.tan(config.hfov_rad / 2)
        ):
            continue
        tgx, tgy = grid.world_to_grid(lx, ly)
        d = math.hypot(float(tgx) - float(gx), float(tgy) - float(gy))
        if d == 0.0:
            out.append(i)
            continue
        t = cast_ray_bruteforce(
            solid, float(gx), float(gy), (float(tgx) - float(gx)) / d, (float(tgy) - float(gy)) / d, d
        )
        if t >= d:
            out.append(i)
    return np.array(out, dtype=np.int64)
