"""Trajectory and map accuracy against ground truth (evaluation only; the estimator never calls these).

Frames: estimates are in the map frame (the start pose); ground truth is in the world frame. The
frames are aligned by the known start pose, as the architecture prescribes, not by a least-squares fit,
so a wrong initial heading counts as error. :func:`rigid_fit` reports beside it how much of that error
is the map frame's own offset (the whole map turned and shifted) and what is left after removing it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from explorl.core.types import CellState, Pose2, compose_poses, relative_poses
from explorl.world.frame_kernels import geometry, truth_on_cells
from explorl.world.gridmap import GridMap


def to_world(est_map: np.ndarray, start: Pose2) -> np.ndarray:
    """Map-frame poses [N, 3] in the world frame."""
    return compose_poses(start.as_array(), np.asarray(est_map, dtype=np.float64).reshape(-1, 3))


def ate(est_map: np.ndarray, truth_world: np.ndarray, start: Pose2) -> float:
    """Absolute trajectory error: RMSE of the position error [m] after aligning by the start pose."""
    est = to_world(est_map, start)
    truth = np.asarray(truth_world, dtype=np.float64).reshape(-1, 3)
    if len(est) == 0:
        return float("nan")
    return float(np.sqrt(np.mean(np.sum((est[:, :2] - truth[:, :2]) ** 2, axis=1))))


@dataclass(frozen=True)
class RigidFit:
    rotation_rad: float
    """how far the estimate is turned against the truth (counter-clockwise positive): the best fit
    turns it back by this much"""
    ate_m: float
    """position RMSE [m] after the fit"""
    frame: Pose2
    """the map frame's pose in the world after the fit (the start pose, moved by it)"""


def rigid_fit(est_map: np.ndarray, truth_world: np.ndarray, start: Pose2) -> RigidFit:
    """The rotation and translation that best carry the estimated positions (in the world frame by the
    start pose) onto the true ones, least squares (Kabsch / Umeyama without scale, reflections
    excluded), and the ATE left after it: what the estimate gets wrong beyond where its frame sits."""
    est = to_world(est_map, start)[:, :2]
    truth = np.asarray(truth_world, dtype=np.float64).reshape(-1, 3)[:, :2]
    if len(est) < 2:
        return RigidFit(0.0, float("nan") if len(est) == 0 else 0.0, start)
    me, mt = est.mean(axis=0), truth.mean(axis=0)
    u, _, vt = np.linalg.svd((est - me).T @ (truth - mt))
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    rot = vt.T @ np.diag([1.0, d]) @ u.T
    fitted = (est - me) @ rot.T + mt
    err = float(np.sqrt(np.mean(np.sum((fitted - truth) ** 2, axis=1))))
    turn = float(np.arctan2(rot[1, 0], rot[0, 0]))
    origin = rot @ np.array([start.x, start.y]) + mt - rot @ me
    return RigidFit(-turn, err, Pose2(float(origin[0]), float(origin[1]), start.yaw + turn))


@dataclass(frozen=True)
class Rpe:
    trans_rmse_m: float
    rot_rmse_rad: float
    pairs: int


def rpe(est: np.ndarray, truth: np.ndarray) -> Rpe:
    """Relative pose error between consecutive poses (frame-independent)."""
    est = np.asarray(est, dtype=np.float64).reshape(-1, 3)
    truth = np.asarray(truth, dtype=np.float64).reshape(-1, 3)
    if len(est) < 2:
        return Rpe(float("nan"), float("nan"), 0)
    d_est = relative_poses(est[:-1], est[1:])
    d_true = relative_poses(truth[:-1], truth[1:])
    err = relative_poses(d_true, d_est)
    return Rpe(
        float(np.sqrt(np.mean(np.sum(err[:, :2] ** 2, axis=1)))),
        float(np.sqrt(np.mean(err[:, 2] ** 2))),
        len(err),
    )


def truth_on_grid(truth: GridMap, grid: GridMap, start: Pose2) -> np.ndarray:
    """Ground truth resampled onto ``grid`` (map frame): int8 ROS values per cell.

    Each map cell is sampled at k x k points (k = ceil(map resolution / truth resolution)); it is
    occupied if any sample is solid (or outside the truth), free if all are free. Compiled
    (:func:`~explorl.world.frame_kernels.truth_on_cells`): the same bits as the grids' numpy
    conversions, no per-cell temporaries.
    """
    k = max(1, int(np.ceil(grid.resolution / truth.resolution - 1e-9)))
    offs = (np.arange(k) + 0.5) / k
    pose = np.array([start.x, start.y, np.cos(start.yaw), np.sin(start.yaw)], dtype=np.float64)
    return truth_on_cells(truth.data, geometry(truth), geometry(grid), grid.height, grid.width, pose, offs)


@dataclass(frozen=True)
class MapAccuracy:
    free_iou: float
    occupied_iou: float
    observed_m2: float
    """area the estimate knows (free or occupied) [m^2]"""
    agreement: float
    """fraction of observed cells whose class matches the truth"""


def map_accuracy(estimate: GridMap, truth: GridMap, start: Pose2) -> MapAccuracy:
    """IoU of free and of occupied cells between the estimate and the truth, over the observed cells.

    Counted in the estimate's known box: every cell outside it is unobserved and in none of the sets."""
    box = estimate.known_bounds()
    if box is None:
        return MapAccuracy(float("nan"), float("nan"), 0.0, float("nan"))
    estimate = estimate.window(*box)
    ref = truth_on_grid(truth, estimate, start)
    observed = estimate.data != CellState.UNKNOWN
    est_free = estimate.data == CellState.FREE
    est_occ = estimate.data == CellState.OCCUPIED
    ref_free = (ref == CellState.FREE) & observed
    ref_occ = (ref == CellState.OCCUPIED) & observed

    def iou(a: np.ndarray, b: np.ndarray) -> float:
        union = np.count_nonzero(a | b)
        return float(np.count_nonzero(a & b) / union) if union else float("nan")

    n_obs = int(np.count_nonzero(observed))
    agree = np.count_nonzero(est_free & ref_free) + np.count_nonzero(est_occ & ref_occ)
    return MapAccuracy(
        iou(est_free, ref_free),
        iou(est_occ, ref_occ),
        n_obs * estimate.resolution**2,
        float(agree / n_obs) if n_obs else float("nan"),
    )
