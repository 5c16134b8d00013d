"""From the estimated map to candidate goals: detect, cluster, filter, plan (the original's filter).

Centroids are dropped when closer than 0.25 m to the robot, in inscribed or lethal costmap cells, with
information gain below 0.5 m^2, or unreachable; each survivor gets its planned path. A centroid that
falls in an inscribed or lethal cell first moves to the nearest frontier cell of its own cluster that
does not (a frontier along a wall has its mean-shift centre next to the wall); it is dropped only when
no such cell exists. The candidate keeps both points: ``centroid`` (the cluster's centre, what the
original records) and ``goal`` (the moved point, the end of its path: what every front end sends).

Centroids inside a blacklisted disc are not dropped silently: when reachable, they come back as
``CandidateSet.blacklisted`` (planned like the others), so the exploration policy can tell "nothing
left" from "only regions that failed before" and retry those before it stops.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba as nb
import numpy as np

from explorl.core.timing import stage
from explorl.core.types import Pose2
from explorl.decision.base import Candidate
from explorl.frontiers.detect import (
    Cluster,
    frontier_components,
    frontier_points,
    information_gain,
    mean_shift,
    novelty,
)
from explorl.navigation.costmap import INSCRIBED, Costmap
from explorl.navigation.planner import Planner, path_length
from explorl.world.frame_kernels import geometry, to_cell
from explorl.world.gridmap import GridMap

CANDIDATE_SETS = ("mean_shift", "components", "union")
"""how frontier cells become candidates: the original's mean-shift centroids (1.5 m bandwidth),
explore_lite's 8-connected frontier components, or both sets together"""


@dataclass(frozen=True)
class FrontierConfig:
    bandwidth_m: float = 1.5
    """mean-shift bandwidth [m] (the original's)"""
    min_robot_distance_m: float = 0.25
    """centroids closer to the robot are dropped [m]"""
    max_cost: int = INSCRIBED
    """centroids on cells with this cost or more are dropped (inscribed, lethal)"""
    min_gain_m2: float = 0.5
    """centroids with less information gain are dropped [m^2]"""
    gain_radius_m: float = 1.0
    """information gain counts unknown cells within this radius [m]"""
    novelty_radius_m: float = 0.5
    """novelty: unknown fraction within this radius [m] (code 0.5 m; the paper says 1.5 m)"""
    min_cluster_cells: int = 5
    """clusters with fewer frontier cells are dropped (0.5 m at 0.1 m cells): a one- or two-cell gap in a
    wall the camera has not yet marked leaks 'frontier' into the unknown beyond it; the original's RRT
    detectors rarely pass such gaps, a grid detector always finds them"""


@dataclass
class CandidateSet:
    candidates: list[Candidate]
    clusters: list[Cluster]
    frontier_xy: np.ndarray
    dropped: dict[str, int] = field(default_factory=dict)
    blacklisted: list[Candidate] = field(default_factory=list)
    """reachable candidates inside a blacklisted disc (counted in ``dropped['blacklisted']``)"""


def find_candidates(
    grid: GridMap,
    pose: Pose2,
    costmap: Costmap,
    planner: Planner,
    clustering: str = "mean_shift",
    config: FrontierConfig | None = None,
    blacklist: list[tuple[float, float, float]] | None = None,
    detector_points: np.ndarray | None = None,
    use_grid: bool = True,
    origin_filter: bool = False,
    search: bool = False,
) -> CandidateSet:
    """Candidates on ``grid`` for a robot at ``pose``; ``planner`` must hold a Dijkstra from the robot,
    or, with ``search``, runs it here, to the candidates' goal cells only (the same paths and lengths).

    ``blacklist``: (x, y, radius) discs whose centroids are dropped. ``detector_points``: frontier points
    from other detectors (RRT) to cluster with (or, without ``use_grid``, instead of) the grid's
    frontier cells. ``origin_filter``: the original's drop of centroids with |x| + |y| < 0.1 (parity).
    """
    c = config or FrontierConfig()
    components: list[Cluster] | None = None
    with stage("frontier detection"):
        if clustering in ("components", "union"):  # the groups and the points in one pass
            components, pts = frontier_components(grid, c.min_cluster_cells)
            pts = pts if use_grid else np.zeros((0, 2))
        else:
            pts = frontier_points(grid) if use_grid else np.zeros((0, 2))
        if detector_points is not None and len(detector_points):
            pts = np.vstack([pts, detector_points])
    with stage("clustering"):
        if clustering == "components" and components is not None:
            clusters = components
        elif clustering == "union" and components is not None:
            clusters = mean_shift(pts, c.bandwidth_m) + components
        else:
            clusters = mean_shift(pts, c.bandwidth_m)
    dropped = {"small": 0, "near_robot": 0, "cost": 0, "gain": 0, "unreachable": 0, "blacklisted": 0}
    if not clusters:
        return CandidateSet([], [], pts, dropped)
    centres = np.array([k.centre for k in clusters])
    gains = information_gain(grid, centres, c.gain_radius_m)
    nov = novelty(grid, centres, c.novelty_radius_m)

    def move_to(k: int, xy: tuple[float, float]) -> None:
        """Candidate ``k`` stands at ``xy`` instead of its cluster's mean: its figures follow."""
        centres[k] = xy
        at = centres[k : k + 1]
        gains[k] = information_gain(grid, at, c.gain_radius_m)[0]
        nov[k] = novelty(grid, at, c.novelty_radius_m)[0]

    # where each kept cluster's goal stands: none of this depends on the paths
    kept: list[int] = []
    for k, cl in enumerate(clusters):
        x, y = float(cl.centre[0]), float(cl.centre[1])
        if origin_filter and abs(x) + abs(y) < 0.1:
            dropped["origin"] = dropped.get("origin", 0) + 1
            continue
        if cl.size < c.min_cluster_cells:
            dropped["small"] += 1
            continue
        if np.hypot(x - pose.x, y - pose.y) < c.min_robot_distance_m:
            dropped["near_robot"] += 1
            continue
        if costmap.value_at(x, y) >= c.max_cost:
            moved = _free_member(cl, costmap, c.max_cost)
            if moved is None:
                dropped["cost"] += 1
                continue
            move_to(k, moved)
        if gains[k] < c.min_gain_m2:
            # a spread-out cluster's mean can lie deep in mapped space (an L-shaped frontier round a
            # corner): the cluster still promises what its best member sees
            moved = _richest_member(cl, grid, costmap, c)
            if moved is None:
                dropped["gain"] += 1
                continue
            move_to(k, moved)
        kept.append(k)
    if search and kept:
        with stage("dijkstra from the robot"):
            planner.from_robot(pose.x, pose.y, centres[kept])
    reach = planner.cost_to(centres)
    out: list[Candidate] = []
    black: list[Candidate] = []
    for k in kept:
        cl = clusters[k]
        x, y = float(centres[k, 0]), float(centres[k, 1])
        if not np.isfinite(reach[k]):
            dropped["unreachable"] += 1
            continue
        with stage("candidate paths"):
            path = planner.path_to(x, y)
        if path is None:
            dropped["unreachable"] += 1
            continue
        cand = Candidate(
            cl.centre.copy(),
            path[-1].copy(),
            float(gains[k]),
            float(nov[k]),
            cl.size,
            path,
            path_length(path),
        )
        if blacklist and any(np.hypot(x - bx, y - by) <= br for bx, by, br in blacklist):
            dropped["blacklisted"] += 1
            black.append(cand)
            continue
        out.append(cand)
    return CandidateSet(out, clusters, pts, dropped, black)


def _richest_member(
    cluster: Cluster, grid: GridMap, costmap: Costmap, c: FrontierConfig
) -> tuple[float, float] | None:
    """The cluster's frontier cell below ``max_cost`` with the highest gain, if it reaches
    ``min_gain_m2`` (else None: the cluster promises nothing anywhere)."""
    cand = _free_members(cluster, costmap, c.max_cost)
    if not len(cand):
        return None
    gains = information_gain(grid, cand, c.gain_radius_m)
    j = int(np.argmax(gains))
    if gains[j] < c.min_gain_m2:
        return None
    return float(cand[j, 0]), float(cand[j, 1])


def _free_member(cluster: Cluster, costmap: Costmap, max_cost: int) -> tuple[float, float] | None:
    """The cluster's frontier cell nearest its centre whose cost is below ``max_cost``."""
    cand = _free_members(cluster, costmap, max_cost)
    if not len(cand):
        return None
    j = int(np.argmin(((cand - cluster.centre) ** 2).sum(1)))
    return float(cand[j, 0]), float(cand[j, 1])


def _free_members(cluster: Cluster, costmap: Costmap, max_cost: int) -> np.ndarray:
    """The cluster's frontier cells [N, 2] on the costmap with a cost below ``max_cost``."""
    m = np.ascontiguousarray(cluster.members, dtype=np.float64)
    g = costmap.grid
    return m[_below_cost(m, geometry(g), costmap.cost, g.width, g.height, max_cost)]


@nb.njit(cache=True, nogil=True)
def _below_cost(
    points: np.ndarray, geo: np.ndarray, cost: np.ndarray, w: int, h: int, max_cost: int
) -> np.ndarray:
    """[N] whether each point's cell (``GridMap.world_to_cell`` in frame ``geo``) lies in the w x h
    grid with a cost below ``max_cost`` (one pass; numpy's took ~20 us a cluster, for about half the
    clusters of every decision)."""
    ok = np.zeros(points.shape[0], dtype=np.bool_)
    for k in range(points.shape[0]):
        ix, iy = to_cell(geo, points[k, 0], points[k, 1])
        ok[k] = 0 <= ix < w and 0 <= iy < h and cost[iy, ix] < max_cost
    return ok
