"""Motion-only pose refinement (the tracking step of ORB-SLAM): one pose against fixed landmarks.

Gauss-Newton on the bearing-range residuals of the landmarks a frame detects, with Huber weights,
starting from the odometry prediction. Landmarks stay fixed at their current map estimates; the
factor graph refines both later. A numba kernel: it runs at every keyframe.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True)
def _refine(
    pose: np.ndarray,
    lm: np.ndarray,
    ranges: np.ndarray,
    bearings: np.ndarray,
    sb: float,
    sr0: float,
    sr1: float,
    huber_k: float,
    iterations: int,
) -> None:
    m = lm.shape[0]
    h = np.zeros((3, 3))
    g = np.zeros(3)
    for _ in range(iterations):
        h[:] = 0.0
        g[:] = 0.0
        for i in range(m):
            dx = lm[i, 0] - pose[0]
            dy = lm[i, 1] - pose[1]
            q = max(dx * dx + dy * dy, 1e-12)
            r = math.sqrt(q)
            sr = sr0 + sr1 * ranges[i]
            eb = bearings[i] - (math.atan2(dy, dx) - pose[2])
            eb = (eb + math.pi) % (2.0 * math.pi) - math.pi
            rb = eb / sb
            rr = (ranges[i] - r) / sr
            norm = math.sqrt(rb * rb + rr * rr)
            w = 1.0 if norm <= huber_k else huber_k / norm
            jb0, jb1, jb2 = dy / q / sb, -dx / q / sb, -1.0 / sb
            jr0, jr1 = -dx / r / sr, -dy / r / sr
            jb = (jb0, jb1, jb2)
            jr = (jr0, jr1, 0.0)
            for a in range(3):
                g[a] += w * (jb[a] * rb + jr[a] * rr)
                for b in range(3):
                    h[a, b] += w * (jb[a] * jb[b] + jr[a] * jr[b])
        for a in range(3):
            h[a, a] += 1e-9
        step = np.linalg.solve(h, g)
        pose[0] += step[0]
        pose[1] += step[1]
        pose[2] = (pose[2] + step[2] + math.pi) % (2.0 * math.pi) - math.pi
        if abs(step[0]) < 1e-5 and abs(step[1]) < 1e-5 and abs(step[2]) < 1e-6:
            break


def refine_pose(
    guess: np.ndarray,
    landmarks: np.ndarray,
    ranges: np.ndarray,
    bearings: np.ndarray,
    bearing_sigma_rad: float,
    range_sigma_m: float,
    range_sigma_per_m: float,
    huber_k: float = 1.345,
    iterations: int = 5,
) -> np.ndarray:
    """The pose (x, y, yaw) that best explains the measurements of ``landmarks`` [M, 2] (M >= 2)."""
    pose = np.array(guess, dtype=np.float64)
    if len(landmarks) < 2:
        return pose
    _refine(
        pose,
        np.ascontiguousarray(landmarks, dtype=np.float64),
        np.ascontiguousarray(ranges, dtype=np.float64),
        np.ascontiguousarray(bearings, dtype=np.float64),
        bearing_sigma_rad,
        range_sigma_m,
        range_sigma_per_m,
        huber_k,
        iterations,
    )
    return pose


def whitened_rms(
    pose: np.ndarray,
    landmarks: np.ndarray,
    ranges: np.ndarray,
    bearings: np.ndarray,
    bearing_sigma_rad: float,
    range_sigma_m: float,
    range_sigma_per_m: float,
) -> float:
    """RMS of the whitened bearing-range residuals of ``pose`` (about 1 for a right pose)."""
    d = landmarks - pose[:2]
    eb = (bearings - (np.arctan2(d[:, 1], d[:, 0]) - pose[2]) + np.pi) % (2 * np.pi) - np.pi
    er = ranges - np.hypot(d[:, 0], d[:, 1])
    res = np.concatenate([eb / bearing_sigma_rad, er / (range_sigma_m + range_sigma_per_m * ranges)])
    return float(np.sqrt(np.mean(res**2))) if len(res) else 0.0


CHI2_3DOF_999 = 16.27
"""the chi-square value a 3-dof residual exceeds with probability 0.1 %"""


def plausible_correction(d: np.ndarray, cov: np.ndarray) -> bool:
    """Whether a pose correction ``d`` (x, y, yaw) is plausible under the covariance ``cov``: its
    Mahalanobis distance within the 99.9 % chi-square gate (3 dof)."""
    d = np.array(d, dtype=np.float64)
    d[2] = (d[2] + np.pi) % (2 * np.pi) - np.pi
    return float(d @ np.linalg.solve(cov, d)) <= CHI2_3DOF_999


@nb.njit(cache=True, nogil=True)
def _refine_gated(
    guess: np.ndarray,
    lm: np.ndarray,
    ranges: np.ndarray,
    bearings: np.ndarray,
    sb: float,
    sr0: float,
    sr1: float,
    huber_k: float,
    iterations: int,
    max_rms: float,
    gate_cov: np.ndarray,
    out: np.ndarray,
) -> bool:
    """:func:`refine_pose` of ``guess`` into ``out``, then both gates of :func:`gated_refinement` in one
    call: the whitened RMS (:func:`whitened_rms`) within ``max_rms`` and the correction within the
    chi-square gate (:func:`plausible_correction`)."""
    out[:] = guess
    m = lm.shape[0]
    if m >= 2:
        _refine(out, lm, ranges, bearings, sb, sr0, sr1, huber_k, iterations)
    sq = 0.0
    for i in range(m):
        dx = lm[i, 0] - out[0]
        dy = lm[i, 1] - out[1]
        eb = (bearings[i] - (math.atan2(dy, dx) - out[2]) + math.pi) % (2.0 * math.pi) - math.pi
        er = ranges[i] - math.hypot(dx, dy)
        rb = eb / sb
        rr = er / (sr0 + sr1 * ranges[i])
        sq += rb * rb + rr * rr
    if m and math.sqrt(sq / (2 * m)) > max_rms:
        return False
    d = out - guess
    d[2] = (d[2] + math.pi) % (2.0 * math.pi) - math.pi
    x = np.linalg.solve(gate_cov, d)
    return d[0] * x[0] + d[1] * x[1] + d[2] * x[2] <= CHI2_3DOF_999


def gated_refinement(
    guess: np.ndarray,
    landmarks: np.ndarray,
    ranges: np.ndarray,
    bearings: np.ndarray,
    sigmas: tuple[float, float, float],
    huber_k: float,
    max_rms: float,
    gate_cov: np.ndarray,
) -> np.ndarray | None:
    """:func:`refine_pose` of ``guess``, or None when rejected: when the whitened residuals stay above
    ``max_rms`` (a wrong local minimum, :func:`whitened_rms`) or the correction is implausible under
    ``gate_cov`` (:func:`plausible_correction`). ``sigmas``: bearing [rad], range [m] and range per
    metre noise.

    One compiled call: the refined pose has the bits of :func:`refine_pose`'s; the two gates are the
    same tests computed in a loop instead of numpy's array operations, so they could differ from
    those functions only for a residual within rounding of its threshold."""
    out = np.empty(3, dtype=np.float64)
    ok = _refine_gated(
        np.ascontiguousarray(guess, dtype=np.float64),
        np.ascontiguousarray(landmarks, dtype=np.float64),
        np.ascontiguousarray(ranges, dtype=np.float64),
        np.ascontiguousarray(bearings, dtype=np.float64),
        *sigmas,
        huber_k,
        5,
        max_rms,
        np.ascontiguousarray(gate_cov, dtype=np.float64),
        out,
    )
    return out if ok else None
