"""Range sensors: the RGB-D camera used as a depth fan (mapping) and the 360° lidar (costmaps).

Ranges are along each beam [m]; a beam that hits nothing within ``max_range_m`` reads ``max_range_m``
and is flagged ``hit = False``. Range noise is Gaussian on hits, drawn from the caller's seeded rng.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from explorl.core.config import DepthCameraConfig, LidarConfig
from explorl.core.types import Pose2
from explorl.sensors.raycast import cast_fan, cast_fans
from explorl.world.gridmap import GridMap


@dataclass(frozen=True, eq=False)
class Scan:
    """One scan: beam ``angles`` relative to the robot heading [rad], ``ranges`` [m], ``hit`` flags."""

    pose: Pose2
    angles: np.ndarray
    ranges: np.ndarray
    hit: np.ndarray
    max_range_m: float

    def endpoints(self, pose: Pose2 | None = None) -> np.ndarray:
        """Coordinates [B, 2] of the beam end points from ``pose`` (default: the scan's own, world
        frame), in one compiled loop: numpy's ``x + ranges * cos(yaw + angles)`` and the same for y,
        operation by operation (the same bits)."""
        p = self.pose if pose is None else pose
        f64 = np.float64
        angles, ranges = np.ascontiguousarray(self.angles, f64), np.ascontiguousarray(self.ranges, f64)
        out = np.empty((len(angles), 2))
        _endpoints(float(p.x), float(p.y), float(p.yaw), angles, ranges, out)
        return out


class RangeSensor:
    """A fan of beams cast on a solid mask (ground truth)."""

    def __init__(
        self, grid: GridMap, solid: np.ndarray, angles: np.ndarray, max_range_m: float, noise_m: float
    ):
        self.grid = grid
        self.solid = np.ascontiguousarray(solid, dtype=np.uint8)
        self.angles = np.ascontiguousarray(angles, dtype=np.float64)
        self.max_range_m = float(max_range_m)
        self.noise_m = float(noise_m)
        self._max_t = self.max_range_m / grid.resolution
        self._buf = np.empty(len(self.angles), dtype=np.float64)

    def _grid_pose(self, pose: Pose2) -> tuple[float, float, float]:
        gx, gy = self.grid.grid_point(pose.x, pose.y)
        return gx, gy, pose.yaw - self.grid.origin[2]

    def ranges_exact(self, pose: Pose2) -> np.ndarray:
        """Noise-free ranges [m] (a new array)."""
        gx, gy, heading = self._grid_pose(pose)
        cast_fan(self.solid, gx, gy, heading, self.angles, self._max_t, self._buf)
        return self._buf * self.grid.resolution

    def scan(self, pose: Pose2, rng: np.random.Generator | None = None) -> Scan:
        gx, gy, heading = self._grid_pose(pose)
        cast_fan(self.solid, gx, gy, heading, self.angles, self._max_t, self._buf)
        n = len(self.angles)
        noisy = rng is not None and self.noise_m > 0
        normals = rng.standard_normal(n) if rng is not None and noisy else _NO_NOISE
        ranges, hit = np.empty(n, dtype=np.float64), np.empty(n, dtype=np.bool_)
        res = self.grid.resolution
        _scan_ranges(self._buf, res, self.max_range_m, self.noise_m, normals, noisy, ranges, hit)
        return Scan(pose, self.angles, ranges, hit, self.max_range_m)

    def ranges_batch(self, poses: np.ndarray) -> np.ndarray:
        """Noise-free ranges [N, B] [m] for world poses [N, 3] (parallel over poses)."""
        gx, gy = self.grid.world_to_grid(poses[:, 0], poses[:, 1])
        gposes = np.ascontiguousarray(np.column_stack([gx, gy, poses[:, 2] - self.grid.origin[2]]))
        out = np.empty((len(poses), len(self.angles)), dtype=np.float64)
        cast_fans(self.solid, gposes, self.angles, self._max_t, out)
        return out * self.grid.resolution


_NO_NOISE = np.zeros(0, dtype=np.float64)


@njit(cache=True, nogil=True)
def _endpoints(
    x: float, y: float, yaw: float, angles: np.ndarray, ranges: np.ndarray, out: np.ndarray
) -> None:
    for i in range(angles.shape[0]):
        a = yaw + angles[i]
        out[i, 0] = x + ranges[i] * math.cos(a)
        out[i, 1] = y + ranges[i] * math.sin(a)


@njit(cache=True, nogil=True)
def _scan_ranges(
    cells: np.ndarray,
    resolution: float,
    max_range: float,
    noise_m: float,
    normals: np.ndarray,
    noisy: bool,
    ranges: np.ndarray,
    hit: np.ndarray,
) -> None:
    """Ranges [m] and hit flags of one fan from its cell-unit ranges: a hit is a beam that ended short
    of ``max_range``; with ``noisy``, a hit's range gets ``noise_m`` x its standard normal draw, clipped
    to [0, max_range] (a miss keeps ``max_range``). The same operations as numpy's element-wise
    ``r = cells * res; hit = r < max; where(hit, clip(r + noise * n, 0, max), r)``, so the same bits, in
    one call instead of six array operations."""
    for i in range(cells.shape[0]):
        r = cells[i] * resolution
        h = r < max_range
        hit[i] = h
        if noisy and h:
            v = r + noise_m * normals[i]
            r = min(max(v, 0.0), max_range)
        ranges[i] = r


class DepthCamera(RangeSensor):
    """Depth fan across the camera's horizontal field of view (beam angles centred on the heading)."""

    def __init__(self, grid: GridMap, solid: np.ndarray, config: DepthCameraConfig | None = None):
        self.config = config or DepthCameraConfig()
        half = self.config.hfov_rad / 2
        angles = np.linspace(-half, half, self.config.n_beams)
        super().__init__(grid, solid, angles, self.config.max_range_m, self.config.range_noise_m)


class Lidar(RangeSensor):
    """360° lidar, beam 0 straight ahead, counter-clockwise."""

    def __init__(self, grid: GridMap, solid: np.ndarray, config: LidarConfig | None = None):
        self.config = config or LidarConfig()
        angles = np.arange(self.config.n_beams) * (2 * math.pi / self.config.n_beams)
        angles = np.where(angles >= math.pi, angles - 2 * math.pi, angles)
        super().__init__(grid, solid, angles, self.config.max_range_m, self.config.range_noise_m)
