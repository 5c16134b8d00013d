"""Path following within the robot's limits (the role TEB plays in the original).

A carrot on the path ``lookahead_m`` ahead of the closest path point; the robot turns in place when
the carrot is more than ``turn_in_place_rad`` off its heading, otherwise drives with a proportional
heading correction and slows down near the goal. The robot itself enforces speed and acceleration
limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from explorl.core.config import RobotConfig
from explorl.core.types import Pose2, wrap_angle


@dataclass(frozen=True)
class FollowerConfig:
    lookahead_m: float = 0.4
    """carrot distance along the path [m]"""
    turn_in_place_rad: float = 0.6
    """heading error above which the robot turns in place [rad]"""
    heading_gain: float = 1.5
    """angular speed per radian of heading error [1/s]"""
    goal_tolerance_m: float = 0.28
    """the goal counts as reached within this distance [m] (the original's xy tolerance)"""
    slow_down_m: float = 0.5
    """the forward speed ramps down within this distance of the goal [m]"""


class PathFollower:
    def __init__(self, path: np.ndarray, robot: RobotConfig, config: FollowerConfig | None = None):
        self.path = np.asarray(path, dtype=np.float64)
        self.robot = robot
        self.config = config or FollowerConfig()
        seg = np.hypot(*np.diff(self.path, axis=0).T) if len(self.path) > 1 else np.zeros(0)
        self._s = np.concatenate([[0.0], np.cumsum(seg)])
        self._index = 0
        # the path's points and goal as Python floats for the per-step arithmetic (numpy scalars
        # would make each operation several times slower; the values and results are the same)
        self._xy: list[list[float]] = self.path.tolist()
        last = self._xy[-1] if self._xy else [math.nan, math.nan]
        self._gx: float = last[0]
        self._gy: float = last[1]

    @property
    def goal(self) -> np.ndarray:
        return self.path[-1]

    @property
    def length_m(self) -> float:
        return float(self._s[-1])

    def remaining_m(self) -> float:
        """Path length from the progress point to the goal [m]."""
        return float(self._s[-1] - self._s[self._index])

    def reached(self, pose: Pose2) -> bool:
        return math.hypot(self._gx - pose.x, self._gy - pose.y) <= self.config.goal_tolerance_m

    def command(self, pose: Pose2) -> tuple[float, float]:
        """(v, w) for the current pose estimate."""
        c = self.config
        # advance the progress index to the closest path point within the next 2 m; carrot ahead of it
        self._index, j = _progress_and_carrot(self.path, self._s, self._index, pose.x, pose.y, c.lookahead_m)
        tx, ty = self._xy[j]
        err = wrap_angle(math.atan2(ty - pose.y, tx - pose.x) - pose.yaw)
        w_max = self.robot.max_angular_speed_rps
        w = max(-w_max, min(w_max, c.heading_gain * err))
        if abs(err) > c.turn_in_place_rad:
            return 0.0, w
        dist_goal = math.hypot(self._gx - pose.x, self._gy - pose.y)
        v = self.robot.max_linear_speed_mps * min(1.0, 0.3 + dist_goal / c.slow_down_m) * math.cos(err)
        return max(0.0, v), w

    def blocked_by(self, points: np.ndarray, clearance_m: float, horizon_m: float = 1.5) -> bool:
        """Whether any obstacle point [N, 2] lies within ``clearance_m`` of the next ``horizon_m`` of path."""
        if len(points) == 0:
            return False
        return bool(
            _blocked(self.path, self._s, self._index, np.ascontiguousarray(points), clearance_m, horizon_m)
        )


@nb.njit(cache=True, nogil=True)
def _progress_and_carrot(
    path: np.ndarray, s: np.ndarray, index: int, x: float, y: float, lookahead: float
) -> tuple[int, int]:
    n = path.shape[0]
    limit = s[index] + 2.0
    best, best_d = index, 1e300
    k = index
    while k < n:
        d = (path[k, 0] - x) ** 2 + (path[k, 1] - y) ** 2
        if d < best_d:
            best, best_d = k, d
        if s[k] >= limit:
            break
        k += 1
    target = s[best] + lookahead
    j = best
    while j < n - 1 and s[j] < target:
        j += 1
    return best, j


@nb.njit(cache=True, nogil=True)
def _blocked(
    path: np.ndarray, s: np.ndarray, index: int, pts: np.ndarray, clearance: float, horizon: float
) -> bool:
    c2 = clearance * clearance
    limit = s[index] + horizon
    k = index
    while k < path.shape[0]:
        px, py = path[k, 0], path[k, 1]
        for i in range(pts.shape[0]):
            if (pts[i, 0] - px) ** 2 + (pts[i, 1] - py) ** 2 < c2:
                return True
        if s[k] >= limit:
            break
        k += 1
    return False
