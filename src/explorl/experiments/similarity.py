"""Geometric map similarity against the ground truth: IoU and F1 of free space, SSIM of the pictures.

The paper compared screenshots through ImageNet CNNs (cosine similarity of un-pooled features, >= 75 %
"similar"). These measures need no weights and say more: F1 counts unexplored free space as missed,
IoU is the overlap, SSIM compares the rendered maps (free 1, unknown 0.5, occupied 0) structurally.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from explorl.core.types import CellState, Pose2
from explorl.slam.metrics import truth_on_grid
from explorl.world.gridmap import GridMap


@dataclass(frozen=True)
class MapSimilarity:
    free_iou: float
    free_f1: float
    occupied_f1: float
    ssim: float


def render_gray(data: np.ndarray) -> np.ndarray:
    """Free 1, unknown 0.5, occupied 0 (float64)."""
    img = np.full(data.shape, 0.5)
    img[data == CellState.FREE] = 1.0
    img[data == CellState.OCCUPIED] = 0.0
    return img


def ssim(a: np.ndarray, b: np.ndarray, sigma: float = 1.5, data_range: float = 1.0) -> float:
    """Mean structural similarity of two images (Gaussian window, the usual constants)."""
    if a.shape != b.shape:
        raise ValueError(f"ssim: shapes differ {a.shape} vs {b.shape}")
    c1, c2 = (0.01 * data_range) ** 2, (0.03 * data_range) ** 2
    mu_a = ndimage.gaussian_filter(a, sigma)
    mu_b = ndimage.gaussian_filter(b, sigma)
    saa = ndimage.gaussian_filter(a * a, sigma) - mu_a**2
    sbb = ndimage.gaussian_filter(b * b, sigma) - mu_b**2
    sab = ndimage.gaussian_filter(a * b, sigma) - mu_a * mu_b
    num = (2 * mu_a * mu_b + c1) * (2 * sab + c2)
    den = (mu_a**2 + mu_b**2 + c1) * (saa + sbb + c2)
    return float(np.mean(num / den))


def _f1(est: np.ndarray, ref: np.ndarray) -> float:
    tp = np.count_nonzero(est & ref)
    denom = 2 * tp + np.count_nonzero(est & ~ref) + np.count_nonzero(~est & ref)
    return float(2 * tp / denom) if denom else float("nan")


def map_similarity(estimate: GridMap, truth: GridMap, start: Pose2) -> MapSimilarity:
    """``estimate`` (map frame) against ``truth`` (world frame, the robot started at ``start``)."""
    ref = truth_on_grid(truth, estimate, start)
    est_free = estimate.data == CellState.FREE
    ref_free = ref == CellState.FREE
    union = np.count_nonzero(est_free | ref_free)
    iou = float(np.count_nonzero(est_free & ref_free) / union) if union else float("nan")
    return MapSimilarity(
        iou,
        _f1(est_free, ref_free),
        _f1(estimate.data == CellState.OCCUPIED, ref == CellState.OCCUPIED),
        ssim(render_gray(estimate.data), render_gray(ref)),
    )
