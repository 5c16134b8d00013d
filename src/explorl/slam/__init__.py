"""Active visual-graph SLAM: keyframes, GTSAM back end, covisibility graph, occupancy map."""

from explorl.slam.covisibility import CovisibilityGraph, Edge, d_optimality
from explorl.slam.occupancy import OccupancyGrid
from explorl.slam.system import SensorFeed, Slam, SlamEvent, TrackingState

__all__ = [
    "CovisibilityGraph",
    "Edge",
    "OccupancyGrid",
    "SensorFeed",
    "Slam",
    "SlamEvent",
    "TrackingState",
    "d_optimality",
]
