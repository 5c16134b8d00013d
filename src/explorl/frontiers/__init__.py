"""Frontiers: detection on the estimated grid, clustering into centroids, gain and novelty."""

from explorl.frontiers.detect import (
    Cluster,
    connected_frontiers,
    frontier_components,
    frontier_mask,
    frontier_points,
    information_gain,
    mean_shift,
    novelty,
)

__all__ = [
    "Cluster",
    "connected_frontiers",
    "frontier_components",
    "frontier_mask",
    "frontier_points",
    "information_gain",
    "mean_shift",
    "novelty",
]
