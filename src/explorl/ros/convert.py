"""ROS message contents <-> explorl types, as pure numpy functions (no ROS import; unit-tested alone).

The nodes copy these fields into and out of the real ``nav_msgs`` / ``sensor_msgs`` /
``visualization_msgs`` messages. Every check a message can fail raises :class:`BadMessage` with a
one-line reason, which the nodes log before they drop the message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from explorl.core.errors import ExplorlError
from explorl.core.types import CellState, Pose2
from explorl.sensors.scans import Scan
from explorl.world.gridmap import GridMap


class BadMessage(ExplorlError):
    """A ROS message that cannot be used (inconsistent size, NaN, a zero quaternion...)."""


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` about z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    q = np.array([x, y, z, w], float)
    if not np.all(np.isfinite(q)):
        raise BadMessage(f"orientation: not finite {tuple(q)}")
    n = float(np.linalg.norm(q))
    if n < 1e-6:
        raise BadMessage("orientation: zero quaternion")
    x, y, z, w = q / n
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def pose_from_parts(
    px: float, py: float, qx: float, qy: float, qz: float, qw: float, what: str = "pose"
) -> Pose2:
    """A planar pose from a position and a quaternion (a tf transform, a PoseStamped, an Odometry)."""
    if not (math.isfinite(px) and math.isfinite(py)):
        raise BadMessage(f"{what}: position not finite ({px}, {py})")
    try:
        yaw = quaternion_to_yaw(qx, qy, qz, qw)
    except BadMessage as exc:
        raise BadMessage(f"{what}: {exc}") from None
    return Pose2(float(px), float(py), yaw)


@dataclass(frozen=True)
class GridFields:
    """The parts of a ``nav_msgs/OccupancyGrid`` explorl reads and writes."""

    width: int
    height: int
    resolution: float
    origin: Pose2
    data: np.ndarray
    """int8, row-major from the origin (row 0 is the lowest y), -1 unknown, 0..100 occupancy"""


def grid_to_fields(grid: GridMap) -> GridFields:
    ox, oy, oyaw = grid.origin
    return GridFields(grid.width, grid.height, grid.resolution, Pose2(ox, oy, oyaw), grid.data.ravel().copy())


def grid_from_fields(
    width: int,
    height: int,
    resolution: float,
    origin: Pose2,
    data: np.ndarray | list[int] | bytes,
    occupied_from: int = 50,
) -> GridMap:
    """A :class:`GridMap` from an OccupancyGrid's fields; values >= ``occupied_from`` are occupied,
    other non-negative values free, negative unknown."""
    if width <= 0 or height <= 0:
        raise BadMessage(f"map: size {width} x {height} is empty")
    if not (math.isfinite(resolution) and resolution > 0):
        raise BadMessage(f"map: resolution {resolution!r} is not a positive number")
    if not all(math.isfinite(v) for v in (origin.x, origin.y, origin.yaw)):
        raise BadMessage("map: origin not finite")
    arr = np.frombuffer(data, np.int8) if isinstance(data, bytes | bytearray) else np.asarray(data)
    if arr.size != width * height:
        raise BadMessage(f"map: {arr.size} cells for a {width} x {height} grid ({width * height} expected)")
    arr = arr.astype(np.int16).reshape(height, width)
    if arr.max(initial=0) > 100 or arr.min(initial=0) < -1:
        raise BadMessage("map: cell values outside -1..100")
    out = np.full(arr.shape, CellState.UNKNOWN, np.int8)
    out[(arr >= 0) & (arr < occupied_from)] = CellState.FREE
    out[arr >= occupied_from] = CellState.OCCUPIED
    return GridMap(out, float(resolution), (origin.x, origin.y, origin.yaw))


@dataclass(frozen=True)
class ScanFields:
    angle_min: float
    angle_max: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: np.ndarray
    """float32; beams without a return are +inf (REP 117)"""


def scan_to_fields(scan: Scan, range_min: float = 0.12) -> ScanFields:
    a = np.asarray(scan.angles, float)
    inc = float(a[1] - a[0]) if len(a) > 1 else 0.0
    r = np.where(scan.hit, scan.ranges, np.inf).astype(np.float32)
    return ScanFields(float(a[0]), float(a[-1]), inc, range_min, float(scan.max_range_m), r)


def scan_points(
    angle_min: float, angle_increment: float, range_min: float, range_max: float, ranges: Any, pose: Pose2
) -> np.ndarray:
    """A ``sensor_msgs/LaserScan``'s returns as [N, 2] points in the map frame, seen from ``pose``
    (the scan's frame taken as the robot's); beams without a return (inf, NaN, outside the range
    limits) are dropped. These are the explorer's obstacle layer, as the lidar is move_base's."""
    r = np.asarray(ranges, float)
    if not (math.isfinite(angle_min) and math.isfinite(angle_increment)):
        raise BadMessage("scan: angle_min or angle_increment not finite")
    a = pose.yaw + angle_min + angle_increment * np.arange(r.size)
    ok = np.isfinite(r) & (r >= range_min) & (r <= range_max)
    r, a = r[ok], a[ok]
    return np.column_stack([pose.x + r * np.cos(a), pose.y + r * np.sin(a)])


def scan_beams(
    angle_min: float, angle_increment: float, range_min: float, range_max: float, ranges: Any, pose: Pose2
) -> tuple[np.ndarray, np.ndarray]:
    """A ``sensor_msgs/LaserScan`` as beam ends [B, 2] in the map frame and ``hit`` flags [B], for the
    obstacle layer: a return ends where it was measured; a beam without one (inf, or beyond
    ``range_max``) ends at ``range_max`` and clears its whole length; NaN and readings below
    ``range_min`` are dropped (they say nothing about the cells on the way)."""
    r = np.asarray(ranges, float)
    if not (math.isfinite(angle_min) and math.isfinite(angle_increment) and math.isfinite(range_max)):
        raise BadMessage("scan: angle_min, angle_increment or range_max not finite")
    a = pose.yaw + angle_min + angle_increment * np.arange(r.size)
    keep = ~np.isnan(r) & (r >= range_min)
    r, a = r[keep], a[keep]
    hit = r <= range_max
    r = np.where(hit, r, range_max)
    return np.column_stack([pose.x + r * np.cos(a), pose.y + r * np.sin(a)]), hit


@dataclass(frozen=True)
class MarkerSpec:
    """One ``visualization_msgs/Marker``: ``kind`` is 'points', 'spheres', 'sphere' or 'line'."""

    ns: str
    id: int
    kind: str
    points: np.ndarray
    """[N, 2] in the map frame"""
    color: tuple[float, float, float, float]
    scale: float


def exploration_markers(
    frontier_xy: np.ndarray,
    centroids_xy: np.ndarray,
    goal_xy: np.ndarray | None,
    hallucinated: list[np.ndarray] | None = None,
) -> list[MarkerSpec]:
    """Frontier points, candidate centroids, the chosen goal and ExplORB's hallucinated nodes (RViz)."""
    out = [
        MarkerSpec(
            "frontiers",
            0,
            "points",
            np.asarray(frontier_xy, float).reshape(-1, 2),
            (0.1, 0.4, 1.0, 0.8),
            0.05,
        ),
        MarkerSpec(
            "centroids",
            0,
            "spheres",
            np.asarray(centroids_xy, float).reshape(-1, 2),
            (1.0, 0.6, 0.0, 0.9),
            0.2,
        ),
        MarkerSpec(
            "goal",
            0,
            "sphere",
            np.zeros((0, 2)) if goal_xy is None else np.asarray(goal_xy, float).reshape(1, 2),
            (0.9, 0.0, 0.0, 1.0),
            0.35,
        ),
    ]
    for i, nodes in enumerate(hallucinated or []):
        out.append(
            MarkerSpec("hallucinated", i, "line", np.asarray(nodes, float)[:, :2], (0.6, 0.0, 0.8, 0.7), 0.04)
        )
    return out
