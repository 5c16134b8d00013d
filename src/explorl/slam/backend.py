"""The factor-graph back end: GTSAM's iSAM2 over Pose2 keyframes and Point2 landmarks.

This is the only module that imports ``gtsam`` (PyPI ``gtsam`` 4.x, the ``slam`` extra). Keyframe ``k``
is the variable ``x<k>``, landmark ``i`` (the world's landmark index, i.e. the data association the
visual front end provides) is ``l<i>``.

The read-back of the whole solution (:meth:`GtsamBackend.estimate`) does not go through
``calculateEstimate``: iSAM2's estimate is its linearisation point retracted by its delta, and the
linearisation point changes only where iSAM2 relinearises, at every ``relinearize_skip``-th update,
the variables whose delta then reaches ``relinearize_threshold`` in any component. So the back end
keeps its own copy of the linearisation point (new variables at their initial values, relinearised
ones retracted as iSAM2 retracts them) and each read-back is the delta, read in keys the back end
lists itself, plus a compiled retraction: the same bits as ``calculateEstimate`` (a test compares
them at every read-back of an episode; each read-back also checks a few variables against iSAM2's
own per-variable estimate). At 7,400 variables the copy into ``Values`` and the extraction back to
arrays cost 12 + 3.4 + 11 ms; reading the delta costs about 0.7 ms, beside the back-substitution
(about 1.5 ms) that both do.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Any

import numba as nb
import numpy as np

from explorl.core.errors import ExplorlError

try:
    import gtsam
    from gtsam.symbol_shorthand import L, X
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ExplorlError(
        "SLAM needs GTSAM: pip install 'explorl[slam]' (or use SlamConfig(perfect=True))"
    ) from exc

_log = logging.getLogger(__name__)


@nb.njit(cache=True, nogil=True)
def retract_pose2(lin: np.ndarray, delta: np.ndarray, out: np.ndarray) -> None:
    """``out[k]`` = ``lin[k]`` composed with ``Pose2.Expmap(delta[k])``, GTSAM's ``Pose2.retract``
    operation by operation (the same bits): poses as rows (x, y, cos, sin) [K, 4], tangents
    (vx, vy, w) [K, 3]. The rotation is renormalised as GTSAM's ``Rot2`` product does."""
    for k in range(lin.shape[0]):
        x1, y1, c1, s1 = lin[k, 0], lin[k, 1], lin[k, 2], lin[k, 3]
        v0, v1, w = delta[k, 0], delta[k, 1], delta[k, 2]
        c2 = math.cos(w)
        s2 = math.sin(w)
        if abs(w) < 1e-10:
            t0, t1 = v0, v1
        else:  # (v_ortho - R v_ortho) / w with v_ortho the tangent turned by +90 degrees
            o0 = 0.0 * v0 + -1.0 * v1
            o1 = 1.0 * v0 + 0.0 * v1
            t0 = (o0 - (c2 * o0 + -s2 * o1)) / w
            t1 = (o1 - (s2 * o0 + c2 * o1)) / w
        c = c1 * c2 - s1 * s2
        s = s1 * c2 + c1 * s2
        sq = c * c + s * s
        if abs(sq - 1.0) > 1e-10:
            sq = 1.0 / math.sqrt(sq)
            c *= sq
            s *= sq
        out[k, 0] = x1 + (c1 * t0 + -s1 * t1)
        out[k, 1] = y1 + (s1 * t0 + c1 * t1)
        out[k, 2] = c
        out[k, 3] = s


@nb.njit(cache=True, nogil=True)
def _pose_rows(lin: np.ndarray, delta: np.ndarray, out: np.ndarray) -> None:
    """``out`` [K, 3] (x, y, theta) of the retracted poses (theta as ``Rot2.theta``: atan2(s, c))."""
    tmp = np.empty((lin.shape[0], 4))
    retract_pose2(lin, delta, tmp)
    for k in range(lin.shape[0]):
        out[k, 0] = tmp[k, 0]
        out[k, 1] = tmp[k, 1]
        out[k, 2] = math.atan2(tmp[k, 3], tmp[k, 2])


def merge_sorted(
    by_id: np.ndarray, sorted_ids: np.ndarray, new_ids: np.ndarray, n_old: int
) -> tuple[np.ndarray, np.ndarray]:
    """``argsort`` (and the sorted keys) of ``n_old`` unique ids, sorted as ``by_id`` / ``sorted_ids``,
    with ``new_ids`` (unique, none of them among the old) appended as rows ``n_old``, ``n_old + 1``,
    ...: the old order with the new rows inserted where their ids fall, the permutation a stable
    ``argsort`` of all the ids gives (unique keys have one sorted order), without sorting them all
    again (a stable sort of 8,000 ids cost ~0.46 ms at every iSAM2 update of a big map)."""
    order = np.argsort(new_ids, kind="stable")
    keys = new_ids[order]
    # where the new rows land in the merged order: before the old ids above them (np.insert does the
    # same, at several times the cost of these few passes)
    pos = np.searchsorted(sorted_ids, keys) + np.arange(len(keys))
    old = np.ones(len(by_id) + len(keys), dtype=np.bool_)
    old[pos] = False
    merged_rows = np.empty(len(old), dtype=np.int64)
    merged_rows[old], merged_rows[pos] = by_id, n_old + order
    merged_keys = np.empty(len(old), dtype=np.int64)
    merged_keys[old], merged_keys[pos] = sorted_ids, keys
    return merged_rows, merged_keys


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
        self._relin_threshold = float(relinearize_threshold)
        self._relin_skip = int(relinearize_skip)
        self._n_updates = 0
        # iSAM2's linearisation point, kept here (module docstring), in the order the variables were
        # added: keyframes as rows (x, y, cos, sin), landmarks (x, y) with their ids; the keys in the
        # same order (what the delta is read in); the variables staged for the next update apart
        self._lin_pose = np.zeros((0, 4))
        self._lin_xy = np.zeros((0, 2))
        self._lin_ids = np.zeros(0, dtype=np.int64)
        self._by_id = np.zeros(0, dtype=np.int64)
        """the landmark rows in ascending id (the order :meth:`estimate` answers in)"""
        self._sorted_ids = np.zeros(0, dtype=np.int64)
        """the landmark ids in ascending order (``_lin_ids[_by_id]``)"""
        self._pose_keys: list[int] = []
        self._lm_base = int(L(0))
        """the key of landmark 0: landmark ``i``'s is this plus ``i`` (GTSAM's symbol: the letter in the top
        byte, the index below), so ascending ids are ascending keys"""
        self._lm_keyvec: Any = None
        """the landmarks' keys in ascending id as a ``KeyVector`` (None: to be built, after new ones):
        the delta is read in that order, which walks iSAM2's key-ordered delta in order (1.6 -> 1.0 ms
        for 9,500 landmarks, against reading them in the order they were added)"""
        self._staged_pose: list[tuple[float, float, float, float]] = []
        self._staged_ids: list[int] = []
        self._staged_xy: list[tuple[float, float]] = []
        self._watch = (-1, -1)
        """a keyframe and a landmark row (-1: none) the last relinearisation moved: the read-back checks
        them, with the newest keyframe"""
        self._fast = True
        """False once a read-back failed its check: ``calculateEstimate`` from then on"""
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
        x0, y0, th0 = map(float, initial)
        values.insert(X(k), gtsam.Pose2(x0, y0, th0))
        self._staged_pose.append((x0, y0, math.cos(th0), math.sin(th0)))  # Rot2.fromAngle's
        for i, (x, y) in zip(new_ids.tolist(), new_xy.tolist(), strict=True):
            values.insert(L(i), gtsam.Point2(x, y))
            self._staged_ids.append(i)
            self._staged_xy.append((x, y))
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
        # iSAM2 relinearises at its update_count-th update when update_count % relinearizeSkip == 0,
        # after bringing its delta up to date: reading the delta here does that same computation
        relin = (self._n_updates + 1) % self._relin_skip == 0 and len(self._lin_pose) > 0
        delta = self._delta() if relin and self._fast else None
        self._isam.update(self._pending_graph, self._pending_values)
        self._n_updates += 1
        if delta is not None:
            self._relinearise(*delta)
        self._add_staged()
        dt = time.perf_counter() - t0
        self.update_seconds.append(dt)
        self.update_total_s += dt
        self._pending_graph = gtsam.NonlinearFactorGraph()
        self._pending_values = gtsam.Values()
        self._pending = 0
        return dt

    def _delta(self) -> tuple[np.ndarray, np.ndarray]:
        """iSAM2's delta (brought up to date) of the landmarks [M, 2] in ascending id and of the
        keyframes [K, 3] in the order they were added."""
        delta = self._isam.getDelta()
        if self._lm_keyvec is None:
            self._lm_keyvec = gtsam.KeyVector((self._lm_base + self._sorted_ids).tolist())
        d_xy = np.asarray(delta.vector(self._lm_keyvec), dtype=np.float64).reshape(-1, 2)
        d_pose = np.asarray(delta.vector(self._pose_keys), dtype=np.float64).reshape(-1, 3)
        return d_xy, d_pose

    def _relinearise(self, d_xy: np.ndarray, d_pose: np.ndarray) -> None:
        """What iSAM2's update just did to its linearisation point: every variable whose delta (before
        the update) reached the threshold in a component is retracted by it."""
        thr = self._relin_threshold
        rows = np.flatnonzero(np.max(np.abs(d_xy), axis=1) >= thr)  # in ascending id, as d_xy
        lm = self._by_id[rows]  # their rows in the order added
        if len(lm):
            self._lin_xy[lm] += d_xy[rows]
        kf = np.flatnonzero(np.max(np.abs(d_pose), axis=1) >= thr)
        if len(kf):
            out = np.empty((len(kf), 4))
            retract_pose2(self._lin_pose[kf], np.ascontiguousarray(d_pose[kf]), out)
            self._lin_pose[kf] = out
        if len(kf) or len(lm):
            self._watch = (int(kf[0]) if len(kf) else -1, int(lm.min()) if len(lm) else -1)

    def _add_staged(self) -> None:
        if self._staged_pose:
            k0 = len(self._pose_keys)
            self._pose_keys.extend(X(k) for k in range(k0, k0 + len(self._staged_pose)))
            self._lin_pose = np.concatenate([self._lin_pose, np.asarray(self._staged_pose)])
            self._staged_pose = []
        if self._staged_ids:
            self._lm_keyvec = None
            self._lin_xy = np.concatenate([self._lin_xy, np.asarray(self._staged_xy)])
            new = np.asarray(self._staged_ids, dtype=np.int64)
            n_old = len(self._lin_ids)
            self._by_id, self._sorted_ids = merge_sorted(self._by_id, self._sorted_ids, new, n_old)
            self._lin_ids = np.concatenate([self._lin_ids, new])
            self._staged_ids, self._staged_xy = [], []

    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """Current estimates of all keyframes [K, 3] (keyframe order) and landmarks [M, 2] (increasing id).

        This brings the back-substitution up to date (iSAM2's delta), so callers do it every few keyframes.
        """
        self.optimise()
        if self.n_keyframes == 0:
            return np.zeros((0, 3)), np.zeros((0, 2))
        t0 = time.perf_counter()
        poses, points = self._read_back() if self._fast else self._calculate_estimate()
        dt = time.perf_counter() - t0
        self.estimate_seconds.append(dt)
        self.estimate_total_s += dt
        return poses, points

    def _calculate_estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """iSAM2's ``calculateEstimate``, extracted to arrays (what :meth:`_read_back` reproduces)."""
        values = self._isam.calculateEstimate()
        poses = np.asarray(gtsam.utilities.extractPose2(values), dtype=np.float64).reshape(-1, 3)
        points = np.asarray(gtsam.utilities.extractPoint2(values), dtype=np.float64).reshape(-1, 2)
        return poses, points

    def _read_back(self) -> tuple[np.ndarray, np.ndarray]:
        """The estimate from the kept linearisation point and iSAM2's delta (module docstring). The
        newest keyframe, and a keyframe and a landmark the last relinearisation moved, are checked
        against iSAM2's own estimate of them; a mismatch turns the fast path off for good (with a
        warning) and answers from ``calculateEstimate``."""
        d_xy, d_pose = self._delta()
        points = self._lin_xy[self._by_id] + d_xy
        poses = np.empty((len(self._lin_pose), 3))
        _pose_rows(self._lin_pose, np.ascontiguousarray(d_pose), poses)
        kf, lm = self._watch
        ok = all(
            (p.x(), p.y(), p.theta()) == tuple(poses[k].tolist())
            for k in {len(poses) - 1, kf} - {-1}
            for p in [self._isam.calculateEstimatePose2(X(k))]
        )
        if ok and lm >= 0:
            ref = np.asarray(self._isam.calculateEstimatePoint2(L(int(self._lin_ids[lm]))), dtype=np.float64)
            rank = np.searchsorted(self._sorted_ids, self._lin_ids[lm])  # its row in ascending id
            ok = bool(np.array_equal(ref.reshape(-1), points[rank]))
        if not ok:
            _log.warning("iSAM2 read-back: the kept linearisation point disagrees; using calculateEstimate")
            self._fast = False
            return self._calculate_estimate()
        return poses, points

    @staticmethod
    def version() -> str:
        return str(getattr(gtsam, "__version__", "unknown"))
