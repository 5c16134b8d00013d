"""ExplORB's pose graph as one standard ROS message, ``std_msgs/Float64MultiArray`` (no ROS import here).

``explorl ros sim`` publishes it on ``/explorl/pose_graph`` (latched, with each map); ``explorl ros
explore`` reads it for the selectors that need the graph (``explorb``, ``explorb_paper``,
``explorb_original``). Any SLAM can publish the same: four blocks, one ``layout.dim`` each, in this
order, ``size`` rows of ``stride`` columns, the data row-major one block after the other:

| dim label | stride | one row |
|---|---|---|
| ``keyframes`` | 3 | x, y, yaw of keyframe k (map frame; row k is keyframe k) |
| ``edges`` | 14 | i, j, kind (0 odometry, 1 covisibility), shared landmarks (0: unknown), D-opt weight, |
| | | and the 3x3 information, row-major (9) |
| ``landmarks`` | 3 | id, x, y (map frame) |
| ``observations`` | 2 | keyframe k, landmark id (keyframe k observes the landmark) |

The publisher puts every covisibility edge it has (``explorl ros sim``: every pair sharing >= 2
landmarks); the reader keeps those sharing at least the selector's threshold (its
``graph_min_shared``, or the SLAM's default of 10); edges with ``shared`` 0 are always kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from explorl.core.config import SlamConfig
from explorl.ros.convert import BadMessage
from explorl.slam.covisibility import CovisibilityGraph, Edge

BLOCKS = (("keyframes", 3), ("edges", 14), ("landmarks", 3), ("observations", 2))
KINDS = ("odometry", "covisibility")
TOPIC = "/explorl/pose_graph"


@dataclass
class PoseGraphData:
    """What ExplORB's selector reads beside the map: the graph, each keyframe's landmarks, the landmarks."""

    graph: CovisibilityGraph
    keyframe_landmarks: list[np.ndarray]
    landmark_ids: np.ndarray
    landmark_xy: np.ndarray

    def at_threshold(self, min_shared: int | None) -> CovisibilityGraph:
        """The graph with the covisibility edges sharing >= ``min_shared`` landmarks (None: the SLAM's
        default); edges that do not say how many they share are kept."""
        n = SlamConfig().covisibility_min_shared if min_shared is None else min_shared
        keep = [e for e in self.graph.edges if e.kind != "covisibility" or e.shared == 0 or e.shared >= n]
        return CovisibilityGraph(self.graph.poses, keep)


def encode(
    graph: CovisibilityGraph,
    keyframe_landmarks: list[np.ndarray],
    landmark_ids: np.ndarray,
    landmark_xy: np.ndarray,
) -> tuple[list[tuple[str, int, int]], np.ndarray]:
    """(dims as (label, size, stride), data) of the message."""
    poses = np.asarray(graph.poses, dtype=np.float64).reshape(-1, 3)
    edges = np.array(
        [
            [e.i, e.j, KINDS.index(e.kind), e.shared, e.weight, *np.asarray(e.information, float).ravel()]
            for e in graph.edges
        ],
        dtype=np.float64,
    ).reshape(-1, 14)
    lms = np.column_stack([np.asarray(landmark_ids, float), np.asarray(landmark_xy, float).reshape(-1, 2)])
    obs = [
        np.column_stack([np.full(len(ids), k, float), np.asarray(ids, float)])
        for k, ids in enumerate(keyframe_landmarks)
    ]
    obs_arr = np.concatenate(obs) if obs else np.zeros((0, 2))
    blocks = [poses, edges, lms.reshape(-1, 3), obs_arr.reshape(-1, 2)]
    dims = [(label, len(b), stride) for (label, stride), b in zip(BLOCKS, blocks, strict=True)]
    return dims, np.concatenate([b.ravel() for b in blocks])


def decode(dims: list[tuple[str, int, int]], data: np.ndarray | list[float]) -> PoseGraphData:
    """The message back; a one-line :class:`BadMessage` for anything malformed."""
    arr = np.asarray(data, dtype=np.float64)
    if [(d[0], d[2]) for d in dims] != list(BLOCKS):
        want = ", ".join(f"{label} (stride {s})" for label, s in BLOCKS)
        raise BadMessage(f"pose graph: layout {[(d[0], d[2]) for d in dims]} is not {want}")
    sizes = [int(d[1]) for d in dims]
    if any(s < 0 for s in sizes) or sum(s * st for s, (_, st) in zip(sizes, BLOCKS, strict=True)) != arr.size:
        raise BadMessage(f"pose graph: {arr.size} numbers for blocks of sizes {sizes}")
    if not np.all(np.isfinite(arr)):
        raise BadMessage("pose graph: numbers not finite")
    out, pos = [], 0
    for s, (_, st) in zip(sizes, BLOCKS, strict=True):
        out.append(arr[pos : pos + s * st].reshape(s, st))
        pos += s * st
    poses, edges, lms, obs = out
    n = len(poses)
    edge_list = []
    for row in edges:
        i, j, kind = int(row[0]), int(row[1]), int(row[2])
        if not (0 <= i < n and 0 <= j < n) or i == j or kind not in (0, 1) or row[4] < 0:
            raise BadMessage(
                f"pose graph: edge {row[:5].tolist()} is not (i, j < {n}, kind 0|1, shared, weight >= 0)"
            )
        edge_list.append(Edge(i, j, KINDS[kind], row[5:].reshape(3, 3).copy(), float(row[4]), int(row[3])))
    ids = lms[:, 0].astype(np.int64)
    order = np.argsort(ids, kind="stable")
    ids, xy = ids[order], lms[order, 1:3]
    if len(np.unique(ids)) != len(ids):
        raise BadMessage("pose graph: a landmark id appears twice")
    ks = obs[:, 0].astype(np.int64)
    if len(ks) and (ks.min() < 0 or ks.max() >= n):
        raise BadMessage(f"pose graph: an observation names a keyframe outside 0..{n - 1}")
    by_k = np.argsort(ks, kind="stable")
    bounds: list[int] = np.cumsum(np.bincount(ks, minlength=n))[:-1].tolist() if n else []
    kf_lms = [np.asarray(part, dtype=np.int64) for part in np.split(obs[by_k, 1], bounds)] if n else []
    return PoseGraphData(CovisibilityGraph(poses.copy(), edge_list), kf_lms, ids, xy.copy())
