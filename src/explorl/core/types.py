"""Basic geometric types and the ROS occupancy cell values.

Frames: x forward, y left, yaw counter-clockwise [rad]; distances [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np


class CellState(IntEnum):
    """Occupancy cell values as in ``nav_msgs/OccupancyGrid``."""

    UNKNOWN = -1
    FREE = 0
    OCCUPIED = 100


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True, slots=True, init=False)
class Pose2:
    """A planar pose: position [m] and heading [rad]."""

    x: float
    y: float
    yaw: float

    def __init__(self, x: float, y: float, yaw: float) -> None:
        # the slots set through their descriptors: what the frozen dataclass's generated __init__
        # does through object.__setattr__, at 0.25 instead of 0.4-0.57 us (poses are made ~15 times a
        # simulation step); the instance stays frozen
        _SET_X(self, x)
        _SET_Y(self, y)
        _SET_YAW(self, yaw)

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.yaw], dtype=np.float64)

    @staticmethod
    def from_array(a: np.ndarray | tuple[float, float, float] | list[float]) -> Pose2:
        return Pose2(float(a[0]), float(a[1]), float(a[2]))

    def compose(self, other: Pose2) -> Pose2:
        """self * other: ``other`` expressed in this pose's frame, mapped to the outer frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            wrap_angle(self.yaw + other.yaw),
        )

    def inverse(self) -> Pose2:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2(-c * self.x - s * self.y, s * self.x - c * self.y, wrap_angle(-self.yaw))

    def between(self, other: Pose2) -> Pose2:
        """The relative pose of ``other`` in this pose's frame (self^-1 * other).

        ``self.inverse().compose(other)`` written out, the same operations in the same order (so the
        same bits), without the intermediate pose: it runs several times every simulation step."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        ix, iy = -c * self.x - s * self.y, s * self.x - c * self.y
        iyaw = (-self.yaw + math.pi) % (2.0 * math.pi) - math.pi
        c, s = math.cos(iyaw), math.sin(iyaw)
        return Pose2(
            ix + c * other.x - s * other.y,
            iy + s * other.x + c * other.y,
            (iyaw + other.yaw + math.pi) % (2.0 * math.pi) - math.pi,
        )

    def distance_to(self, other: Pose2) -> float:
        return math.hypot(other.x - self.x, other.y - self.y)


_SET_X, _SET_Y, _SET_YAW = (getattr(Pose2, f).__set__ for f in ("x", "y", "yaw"))


def compose_poses(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise ``a * b`` of pose arrays [N, 3] (either may be a single pose [3])."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    yaw = (a[..., 2] + b[..., 2] + np.pi) % (2 * np.pi) - np.pi
    return np.stack([x, y, yaw], axis=-1)


def relative_poses(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise ``a^-1 * b`` of pose arrays [N, 3]: ``b`` expressed in the frame of ``a``."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    dx = b[..., 0] - a[..., 0]
    dy = b[..., 1] - a[..., 1]
    yaw = (b[..., 2] - a[..., 2] + np.pi) % (2 * np.pi) - np.pi
    return np.stack([c * dx + s * dy, -s * dx + c * dy, yaw], axis=-1)
