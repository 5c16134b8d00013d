"""The factor-graph back end: GTSAM's iSAM2 over Pose2 keyframes and Point2 landmarks.

This is the only module that imports ``gtsam`` (PyPI ``gtsam`` 4.x, the ``slam`` extra). Keyframe ``k``
is the variable ``x<k>``, landmark ``i`` (the world's landmark index, i.e. the data association the
visual front end provides) is ``l<i>``.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from explorl.core.errors import ExplorlError

try:
    import gtsam
    from gtsam.symbol_shorthand import L, X
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ExplorlError(
        "SLAM needs GTSAM: pip install 'explorl[slam]' (or use SlamConfig(perfect=True))"
    ) from exc


class GtsamBackend:
    """Incremental smoothing (iSAM2) with odometry between-factors and robust bearing-range factors."""

    _RANGE_BIN_M = 0.1

    def __init__(
        self,
        *,
        bearing_sigma_rad: float,
        range_sigma_m: float,
        range_sigma_per_m: float,
        robust_kernel: str = "huber",
        robust_k: float = 1.345,
        relinearize_threshold: float = 0.05,
        relinearize_skip: int = 5,
    ):
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(relinearize_threshold)
        params.relinearizeSkip = relinearize_skip
        self._isam = gtsam.ISAM2(params)
        self._bearing_sigma = bearing_sigma_rad
        self._range_sigma = range_sigma_m
        self._range_sigma_per_m = range_sigma_per_m
        self._kernel: Any = None
        if robust_kernel == "huber":
            self._kernel = gtsam.noiseModel.mEstimator.Huber.Create(robust_k)
        elif robust_kernel == "cauchy":
            self._kernel = gtsam.noiseModel.mEstimator.Cauchy.Create(robust_k)
        self._models: dict[int, Any] = {}
        self.n_keyframes = 0
        self.n_factors = 0
        self.update_seconds: list[float] = []
        self.estimate_seconds: list[float] = []
        self.update_total_s = 0.0
        """the sum of ``update_seconds`` (kept as it grows)"""
        self.estimate_total_s = 0.0
        """the sum of ``estimate_seconds``"""
        self._pending_graph = gtsam.NonlinearFactorGraph()
        self._pending_values = gtsam.Values()
        self._pending = 0

    def _measurement_model(self, range_m: float) -> Any:
        """Noise model of a bearing-range measurement; range sigma quantised to 0.1 m bins of range."""
        k = int(range_m / self._RANGE_BIN_M)
        model = self._models.get(k)
        if model is None:
            r = (k + 0.5) * self._RANGE_BIN_M
            sigmas = np.array([self._bearing_sigma, self._range_sigma + self._range_sigma_per_m * r])
            base = gtsam.noiseModel.Diagonal.Sigmas(sigmas)
            model = base if self._kernel is None else gtsam.noiseModel.Robust.Create(self._kernel, base)
            self._models[k] = model
        return model

    def add_keyframe(
        self,
        initial: np.ndarray,
        *,
        prior_sigmas: np.ndarray | None = None,
        odometry: tuple[np.ndarray, np.ndarray] | None = None,
        ids: np.ndarray,
        ranges: np.ndarray,
        bearings: np.ndarray,
        new_ids: np.ndarray,
        new_xy: np.ndarray,
    ) -> None:
        """Stage keyframe ``n_keyframes`` at ``initial`` (x, y, yaw); :meth:`optimise` adds it to iSAM2.

        ``odometry`` = (relative pose from the previous keyframe, its 3x3 covariance); the first keyframe
        takes a prior with ``prior_sigmas`` instead. ``ids/ranges/bearings`` are its landmark
        measurements; ``new_ids``/``new_xy`` the landmarks first seen here with their initial positions.
        """
        k = self.n_keyframes
        graph = self._pending_graph
        values = self._pending_values
        if odometry is None:
            sig = np.asarray(prior_sigmas if prior_sigmas is not None else (1e-4, 1e-4, 1e-4), dtype=float)
            graph.add(
                gtsam.PriorFactorPose2(
                    X(k), gtsam.Pose2(*map(float, initial)), gtsam.noiseModel.Diagonal.Sigmas(sig)
                )
            )
        else:
            rel, cov = odometry
            graph.add(
                gtsam.BetweenFactorPose2(
                    X(k - 1),
                    X(k),
                    gtsam.Pose2(*map(float, rel)),
                    gtsam.noiseModel.Gaussian.Covariance(np.asarray(cov, dtype=float)),
                )
            )
        values.insert(X(k), gtsam.Pose2(*map(float, initial)))
        for i, (x, y) in zip(new_ids.tolist(), new_xy.tolist(), strict=True):
            values.insert(L(i), gtsam.Point2(x, y))
        for i, r, b in zip(ids.tolist(), ranges.tolist(), bearings.tolist(), strict=True):
            graph.add(gtsam.BearingRangeFactor2D(X(k), L(i), gtsam.Rot2(b), r, self._measurement_model(r)))
        self.n_keyframes = k + 1
        self._pending += 1

    def optimise(self) -> float:
        """One iSAM2 update with everything staged since the last one; returns its time [s]."""
        if self._pending == 0:
            return 0.0
        self.n_factors += self._pending_graph.size()
        t0 = time.perf_counter()
        self._isam.update(self._pending_graph, self._pending_values)
        dt = time.perf_counter() - t0
        self.update_seconds.append(dt)
        self.update_total_s += dt
        self._pending_graph = gtsam.NonlinearFactorGraph()
        self._pending_values = gtsam.Values()
        self._pending = 0
        return dt

    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """Current estimates of all keyframes [K, 3] (keyframe order) and landmarks [M, 2] (increasing id).

        This back-substitutes and copies the whole solution, so callers do it every few keyframes.
        """
        self.optimise()
        if self.n_keyframes == 0:
            return np.zeros((0, 3)), np.zeros((0, 2))
        t0 = time.perf_counter()
        values = self._isam.calculateEstimate()
        poses = np.asarray(gtsam.utilities.extractPose2(values), dtype=np.float64).reshape(-1, 3)
        points = np.asarray(gtsam.utilities.extractPoint2(values), dtype=np.float64).reshape(-1, 2)
        dt = time.perf_counter() - t0
        self.estimate_seconds.append(dt)
        self.estimate_total_s += dt
        return poses, points

    @staticmethod
    def version() -> str:
        return str(getattr(gtsam, "__version__", "unknown"))
