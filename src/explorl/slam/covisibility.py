"""The covisibility pose graph the decision layer reasons on.

Nodes are keyframes. Two keyframes that observe at least ``min_shared`` common landmarks are joined by
a *covisibility* edge whose 3x3 information matrix is that of the relative pose implied by the shared
landmarks: the keyframe block of the two-keyframe bearing-range Hessian after marginalising the
landmarks (a Schur complement), with the first keyframe held fixed (the gauge). Consecutive keyframes
are also joined by an *odometry* edge carrying the inverse of the odometry covariance. Each edge's
weight is its D-optimality ``exp(mean(log(eig(I))))`` (paper eq. 5).

A departure (docs/explorb.md): the original takes the *off-diagonal* 6x6 block of ORB-SLAM's reduced
camera Hessian between the two keyframes, with weight exp(mean log eigenvalue) of it; this module takes
the 3-DoF information of one keyframe's pose given the other (the diagonal block of the pair's Schur
complement), which is positive definite by construction.

Because the adjoint of SE(2) has determinant 1, the D-opt weight does not depend on which keyframe
is held fixed or in which frame the relative pose is written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


def d_optimality(info: np.ndarray) -> float:
    """``exp(mean(log(eigenvalues)))`` of the symmetric part of ``info``; 0 if it is not positive definite."""
    return float(d_optimality_many(np.asarray(info, dtype=np.float64)[None])[0])


def d_optimality_many(infos: np.ndarray) -> np.ndarray:
    """:func:`d_optimality` of every matrix of ``infos`` [N, d, d] in one call."""
    if len(infos) == 0:
        return np.zeros(0)
    sym = 0.5 * (infos + np.transpose(infos, (0, 2, 1)))
    if not np.all(np.isfinite(sym)):
        return np.array([d_optimality_many(m[None])[0] if np.all(np.isfinite(m)) else 0.0 for m in sym])
    eig = np.linalg.eigvalsh(sym)
    out = np.zeros(len(infos))
    ok = eig[:, 0] > 0
    out[ok] = np.exp(np.mean(np.log(eig[ok]), axis=1))
    return out


def bearing_range_jacobians(pose: np.ndarray, lm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Jacobians of (bearing, range) of landmarks ``lm`` [M, 2] seen from ``pose`` (x, y, yaw).

    Returns (J_pose [M, 2, 3], J_landmark [M, 2, 2], range [M]); rows are (bearing, range) and the
    pose is parametrised in world coordinates. ``pose`` may also be [M, 3], one pose per landmark.
    """
    pose = np.asarray(pose)
    dx = lm[:, 0] - pose[..., 0]
    dy = lm[:, 1] - pose[..., 1]
    q = np.maximum(dx * dx + dy * dy, 1e-12)
    r = np.sqrt(q)
    jp = np.zeros((len(lm), 2, 3))
    jp[:, 0, 0] = dy / q
    jp[:, 0, 1] = -dx / q
    jp[:, 0, 2] = -1.0
    jp[:, 1, 0] = -dx / r
    jp[:, 1, 1] = -dy / r
    jl = -jp[:, :, :2].copy()
    return jp, jl, r


def pair_information(
    pose_i: np.ndarray,
    pose_j: np.ndarray,
    landmarks: np.ndarray,
    bearing_sigma_rad: float,
    range_sigma_m: float,
    range_sigma_per_m: float,
) -> np.ndarray:
    """Information (3x3) of keyframe j's pose given keyframe i fixed, from the landmarks both observe.

    H = J^T W J over both keyframes' bearing-range measurements of ``landmarks`` [M, 2]; the landmark
    blocks are eliminated: S = H_jj - sum_l H_jl H_ll^-1 H_lj.
    """
    pair = np.zeros(len(landmarks), dtype=np.int64)
    args = (bearing_sigma_rad, range_sigma_m, range_sigma_per_m)
    return pair_informations(np.asarray(pose_i)[None], np.asarray(pose_j)[None], landmarks, pair, *args)[0]


def pair_informations(
    poses_i: np.ndarray,
    poses_j: np.ndarray,
    landmarks: np.ndarray,
    pair: np.ndarray,
    bearing_sigma_rad: float,
    range_sigma_m: float,
    range_sigma_per_m: float,
) -> np.ndarray:
    """:func:`pair_information` of P keyframe pairs in one call: ``poses_i``, ``poses_j`` [P, 3], the
    shared landmarks of every pair stacked in ``landmarks`` [L, 2], ``pair`` [L] the pair each belongs
    to. Returns [P, 3, 3]."""
    n_pairs = len(poses_i)
    _jp_i, jl_i, r_i = bearing_range_jacobians(poses_i[pair], landmarks)
    jp_j, jl_j, r_j = bearing_range_jacobians(poses_j[pair], landmarks)
    wb = 1.0 / bearing_sigma_rad**2
    w_i = np.stack([np.full_like(r_i, wb), 1.0 / (range_sigma_m + range_sigma_per_m * r_i) ** 2], axis=1)
    w_j = np.stack([np.full_like(r_j, wb), 1.0 / (range_sigma_m + range_sigma_per_m * r_j) ** 2], axis=1)
    wjl_j = w_j[:, :, None] * jl_j  # W J_l for keyframe j
    h_ll = np.einsum("mka,mkb->mab", jl_i, w_i[:, :, None] * jl_i) + np.einsum("mka,mkb->mab", jl_j, wjl_j)
    h_jj = np.einsum("mka,mkb->mab", jp_j, w_j[:, :, None] * jp_j)  # per landmark [L, 3, 3]
    h_jl = np.einsum("mka,mkb->mab", jp_j, wjl_j)  # [L, 3, 2]
    det = h_ll[:, 0, 0] * h_ll[:, 1, 1] - h_ll[:, 0, 1] * h_ll[:, 1, 0]
    ok = np.abs(det) > 1e-18
    inv = np.zeros_like(h_ll)
    inv[ok, 0, 0] = h_ll[ok, 1, 1] / det[ok]
    inv[ok, 1, 1] = h_ll[ok, 0, 0] / det[ok]
    inv[ok, 0, 1] = -h_ll[ok, 0, 1] / det[ok]
    inv[ok, 1, 0] = -h_ll[ok, 1, 0] / det[ok]
    per_lm = h_jj - np.einsum("mab,mbc,mdc->mad", h_jl, inv, h_jl)
    flat = np.zeros((n_pairs, 9))
    for c in range(9):  # sum the landmarks of each pair (bincount: one pass per entry)
        flat[:, c] = np.bincount(pair, weights=per_lm.reshape(-1, 9)[:, c], minlength=n_pairs)
    s = flat.reshape(n_pairs, 3, 3)
    return 0.5 * (s + np.transpose(s, (0, 2, 1)))


@dataclass(frozen=True)
class Edge:
    i: int
    j: int
    kind: str
    """'covisibility' or 'odometry'"""
    information: np.ndarray
    weight: float
    """D-opt of ``information``"""
    shared: int = 0
    """landmarks both keyframes observe (covisibility edges)"""


@dataclass
class CovisibilityGraph:
    """Keyframe nodes (estimated poses, map frame) and weighted edges."""

    poses: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    edges: list[Edge] = field(default_factory=list)

    @property
    def n_nodes(self) -> int:
        return len(self.poses)

    def edges_of(self, kind: str) -> list[Edge]:
        return [e for e in self.edges if e.kind == kind]

    def neighbours(self, k: int) -> list[int]:
        return sorted({e.j if e.i == k else e.i for e in self.edges if k in (e.i, e.j)})

    def laplacian(self, kinds: tuple[str, ...] = ("covisibility", "odometry")) -> np.ndarray:
        """Weighted graph Laplacian (parallel edges add their weights)."""
        return weighted_laplacian(self.n_nodes, [(e.i, e.j, e.weight) for e in self.edges if e.kind in kinds])

    def log_spanning_trees(self, kinds: tuple[str, ...] = ("covisibility", "odometry")) -> float:
        """log of the weighted number of spanning trees (matrix-tree theorem)."""
        return log_spanning_trees(self.laplacian(kinds))


def weighted_laplacian(n: int, edges: list[tuple[int, int, float]]) -> np.ndarray:
    lap = np.zeros((n, n))
    if not edges:
        return lap
    arr = np.asarray(edges, dtype=np.float64).reshape(-1, 3)
    i = arr[:, 0].astype(np.int64)
    j = arr[:, 1].astype(np.int64)
    w = arr[:, 2]
    np.add.at(lap, (i, j), -w)
    np.add.at(lap, (j, i), -w)
    np.add.at(lap, (i, i), w)
    np.add.at(lap, (j, j), w)
    return lap


def log_spanning_trees(laplacian: np.ndarray) -> float:
    """log det of the Laplacian with its first row and column removed; -inf if the graph is disconnected."""
    if laplacian.shape[0] <= 1:
        return 0.0
    sign, logdet = np.linalg.slogdet(laplacian[1:, 1:])
    return float(logdet) if sign > 0 else -math.inf


Pair = tuple[int, int, np.ndarray, np.ndarray, np.ndarray]
"""keyframes i, j sharing landmarks: (i, j, pose i, pose j, the shared landmarks' xy) as of j's insertion"""


class EdgeRecorder:
    """The pose graph's edges as a SLAM makes keyframes: each keyframe's odometry edge and its pairs
    with earlier keyframes that share landmarks, recorded with the poses and landmarks of that moment
    and computed on the first request, all pending ones in one batch.

    Pairs with at least ``min_shared`` landmarks are the graph's covisibility edges; pairs with 2 to
    ``min_shared - 1`` are kept for :meth:`weak_edges` (a graph with a lower threshold)."""

    def __init__(
        self, min_shared: int, bearing_sigma_rad: float, range_sigma_m: float, range_sigma_per_m: float
    ):
        self.min_shared = min_shared
        self._sigmas = (bearing_sigma_rad, range_sigma_m, range_sigma_per_m)
        self._edges: list[Edge] = []
        self.pending: list[tuple[int, int, np.ndarray] | list[Pair]] = []
        """edges recorded but not computed yet, in order: (i, j, odometry covariance) or a keyframe's
        strong pairs; :attr:`edges` computes them"""
        self._lm_kfs: dict[int, list[int]] = {}
        """the keyframes that hold each landmark as a measurement"""
        self._weak_pairs: list[Pair] = []
        self._weak_edges: dict[int, Edge] = {}
        """the edges of ``_weak_pairs`` computed so far, by their index there"""
        self._weak_done: dict[int, tuple[int, list[Edge]]] = {}
        """by threshold: how many weak pairs were looked at, and the edges they gave"""

    def add_odometry(self, i: int, j: int, cov: np.ndarray) -> None:
        """The odometry edge between consecutive keyframes: the inverse of the odometry covariance."""
        self.pending.append((i, j, cov))

    def add_keyframe(self, k: int, ids: np.ndarray, poses: np.ndarray, landmarks_xy: np.ndarray) -> None:
        """Keyframe ``k`` holds landmarks ``ids``; ``poses`` [>= k + 1, 3] and ``landmarks_xy`` (by id) are
        the estimates now."""
        shared: dict[int, list[int]] = {}
        for i in ids.tolist():
            kfs = self._lm_kfs.get(i)
            if kfs is None:
                self._lm_kfs[i] = [k]
                continue
            for other in kfs:
                shared.setdefault(other, []).append(i)
            kfs.append(k)
        strong: list[Pair] = []
        for other, lms in shared.items():
            if len(lms) < 2:
                continue
            pair = (other, k, poses[other].copy(), poses[k].copy(), landmarks_xy[np.array(lms)].copy())
            (strong if len(lms) >= self.min_shared else self._weak_pairs).append(pair)
        if strong:
            self.pending.append(strong)

    @property
    def edges(self) -> list[Edge]:
        """The edges in the order they were recorded: each keyframe's odometry edge, then its
        covisibility edges."""
        if self.pending:
            todo, self.pending = self.pending, []
            batch = self._pair_edges([p for item in todo if isinstance(item, list) for p in item])
            at = 0
            for item in todo:
                if isinstance(item, list):
                    self._edges.extend(batch[at : at + len(item)])
                    at += len(item)
                else:
                    i, j, cov = item
                    info = np.linalg.inv(cov)
                    info = 0.5 * (info + info.T)
                    self._edges.append(Edge(i, j, "odometry", info, d_optimality(info)))
        return self._edges

    def weak_edges(self, min_shared: int) -> list[Edge]:
        """The weak pairs' edges with at least ``min_shared`` landmarks; only the pairs recorded since
        the last request are looked at, and their new edges computed in one batch."""
        done, out = self._weak_done.get(min_shared, (0, []))
        todo = [a for a in range(done, len(self._weak_pairs)) if len(self._weak_pairs[a][4]) >= min_shared]
        missing = [a for a in todo if a not in self._weak_edges]
        if missing:
            pairs = [self._weak_pairs[a] for a in missing]
            for a, e in zip(missing, self._pair_edges(pairs), strict=True):
                self._weak_edges[a] = e
        out = out + [self._weak_edges[a] for a in todo]
        self._weak_done[min_shared] = (len(self._weak_pairs), out)
        return out

    def _pair_edges(self, pairs: list[Pair]) -> list[Edge]:
        """Covisibility edges of (i, j, pose i, pose j, shared landmarks' xy) pairs, in one batch."""
        if not pairs:
            return []
        lm = np.concatenate([p[4] for p in pairs])
        which = np.repeat(np.arange(len(pairs)), [len(p[4]) for p in pairs])
        infos = pair_informations(
            np.array([p[2] for p in pairs]), np.array([p[3] for p in pairs]), lm, which, *self._sigmas
        )
        weights = d_optimality_many(infos)
        return [
            Edge(i, j, "covisibility", info, float(w), len(xy))
            for (i, j, _, _, xy), info, w in zip(pairs, infos, weights, strict=True)
        ]
