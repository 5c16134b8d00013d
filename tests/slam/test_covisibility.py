"""The covisibility graph's matrices on hand-computable cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from explorl.slam.covisibility import (
    bearing_range_jacobians,
    d_optimality,
    d_optimality_many,
    log_spanning_trees,
    pair_information,
    pair_informations,
    weighted_laplacian,
)


def test_d_optimality_of_a_diagonal_matrix_is_the_geometric_mean() -> None:
    assert d_optimality(np.diag([1.0, 4.0, 16.0])) == pytest.approx(4.0)
    assert d_optimality(np.diag([2.0, 2.0, 2.0])) == pytest.approx(2.0)


def test_d_optimality_of_a_singular_or_indefinite_matrix_is_zero() -> None:
    assert d_optimality(np.diag([1.0, 0.0, 3.0])) == 0.0
    assert d_optimality(np.diag([1.0, -1.0, 3.0])) == 0.0


def test_d_optimality_uses_the_symmetric_part_and_is_rotation_invariant() -> None:
    rng = np.random.default_rng(0)
    a = rng.standard_normal((3, 3))
    info = a @ a.T + 0.5 * np.eye(3)
    c, s = math.cos(0.7), math.sin(0.7)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    assert d_optimality(rot @ info @ rot.T) == pytest.approx(d_optimality(info))
    skew = np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 0]])
    assert d_optimality(info + skew) == pytest.approx(d_optimality(info))


def _numeric_pair_information(pi, pj, lms, sb, sr0, sr1):
    """Dense reference: numeric Jacobian of all (bearing, range) residuals w.r.t. (x_j, landmarks) with
    x_i fixed, H = J^T W J, then the Schur complement onto x_j with a dense inverse."""

    def meas(pose, lm):
        d = lm - pose[:2]
        return np.array([math.atan2(d[1], d[0]) - pose[2], math.hypot(d[0], d[1])])

    m = len(lms)
    n = 3 + 2 * m
    rows = []
    weights = []
    eps = 1e-6

    def residuals(v):
        pose_j = v[:3]
        pts = v[3:].reshape(m, 2)
        out = []
        for lm in pts:
            out.append(meas(pi, lm))
            out.append(meas(pose_j, lm))
        return np.concatenate(out)

    v0 = np.concatenate([pj, lms.ravel()])
    for k in range(n):
        dv = np.zeros(n)
        dv[k] = eps
        rows.append((residuals(v0 + dv) - residuals(v0 - dv)) / (2 * eps))
    jac = np.array(rows).T
    for lm in lms:
        for pose in (pi, pj):
            r = math.hypot(*(lm - pose[:2]))
            weights += [1 / sb**2, 1 / (sr0 + sr1 * r) ** 2]
    h = jac.T @ np.diag(weights) @ jac
    return h[:3, :3] - h[:3, 3:] @ np.linalg.inv(h[3:, 3:]) @ h[3:, :3]


def test_pair_information_matches_a_dense_numeric_schur_complement() -> None:
    rng = np.random.default_rng(3)
    pi = np.array([0.0, 0.0, 0.2])
    pj = np.array([0.6, 0.1, 0.4])
    lms = rng.uniform([1.5, -1.5], [4.0, 1.5], size=(12, 2))
    got = pair_information(pi, pj, lms, 0.01, 0.02, 0.01)
    ref = _numeric_pair_information(pi, pj, lms, 0.01, 0.02, 0.01)
    np.testing.assert_allclose(got, ref, rtol=1e-4, atol=1e-6 * np.abs(ref).max())


def test_batched_pair_information_equals_each_pair_alone() -> None:
    """The SLAM computes every new keyframe's edges in one batch: the same as pair by pair (against the
    dense numeric Schur complement), and the batched D-opt the same as one at a time."""
    rng = np.random.default_rng(6)
    poses_i = rng.uniform([-1, -1, -3], [1, 1, 3], size=(4, 3))
    poses_j = poses_i + rng.uniform([-0.5, -0.5, -0.4], [0.5, 0.5, 0.4], size=(4, 3))
    sizes = [2, 7, 3, 12]
    lms = [rng.uniform([1.5, -1.5], [4.0, 1.5], size=(m, 2)) for m in sizes]
    pair = np.repeat(np.arange(4), sizes)
    got = pair_informations(poses_i, poses_j, np.concatenate(lms), pair, 0.01, 0.02, 0.01)
    for p in range(4):
        ref = _numeric_pair_information(poses_i[p], poses_j[p], lms[p], 0.01, 0.02, 0.01)
        np.testing.assert_allclose(got[p], ref, rtol=1e-4, atol=1e-6 * np.abs(ref).max())
    odd = np.stack([np.diag([1.0, 0.0, 2.0]), np.full((3, 3), np.nan)])
    weights = d_optimality_many(np.concatenate([got, odd]))
    assert weights[:4].tolist() == pytest.approx([d_optimality(m) for m in got], rel=1e-12)
    assert weights[4] == 0.0 and weights[5] == 0.0  # singular, not finite


def test_pair_weight_does_not_depend_on_which_keyframe_is_fixed() -> None:
    rng = np.random.default_rng(4)
    pi = np.array([0.0, 0.0, 0.0])
    pj = np.array([0.8, -0.2, 0.5])
    lms = rng.uniform([1.5, -2.0], [5.0, 2.0], size=(20, 2))
    a = pair_information(pi, pj, lms, 0.01, 0.02, 0.01)
    b = pair_information(pj, pi, lms, 0.01, 0.02, 0.01)
    assert d_optimality(a) == pytest.approx(d_optimality(b), rel=1e-6)


def test_more_shared_landmarks_give_more_information() -> None:
    rng = np.random.default_rng(5)
    pi, pj = np.array([0.0, 0.0, 0.0]), np.array([0.5, 0.0, 0.0])
    lms = rng.uniform([1.5, -2.0], [5.0, 2.0], size=(40, 2))
    few = d_optimality(pair_information(pi, pj, lms[:10], 0.01, 0.02, 0.01))
    many = d_optimality(pair_information(pi, pj, lms, 0.01, 0.02, 0.01))
    assert many > 2.0 * few > 0.0


def test_jacobians_match_finite_differences() -> None:
    pose = np.array([0.3, -0.2, 0.4])
    lm = np.array([[2.0, 1.0], [-1.0, 3.0]])
    jp, jl, r = bearing_range_jacobians(pose, lm)

    def h(p, q):
        d = q - p[:2]
        return np.array([math.atan2(d[1], d[0]) - p[2], math.hypot(*d)])

    for m in range(2):
        for k in range(3):
            dp = np.zeros(3)
            dp[k] = 1e-6
            np.testing.assert_allclose(
                (h(pose + dp, lm[m]) - h(pose - dp, lm[m])) / 2e-6, jp[m, :, k], atol=1e-6
            )
        for k in range(2):
            dq = np.zeros(2)
            dq[k] = 1e-6
            np.testing.assert_allclose(
                (h(pose, lm[m] + dq) - h(pose, lm[m] - dq)) / 2e-6, jl[m, :, k], atol=1e-6
            )
    np.testing.assert_allclose(r, np.hypot(*(lm - pose[:2]).T))


def test_spanning_trees_of_a_chain_and_a_loop() -> None:
    chain = weighted_laplacian(4, [(0, 1, 1.0), (1, 2, 1.0), (2, 3, 1.0)])
    loop = weighted_laplacian(4, [(0, 1, 1.0), (1, 2, 1.0), (2, 3, 1.0), (3, 0, 1.0)])
    assert log_spanning_trees(chain) == pytest.approx(0.0)  # one spanning tree
    assert log_spanning_trees(loop) == pytest.approx(math.log(4.0))  # a 4-cycle has 4
    weighted = weighted_laplacian(3, [(0, 1, 2.0), (1, 2, 5.0)])
    assert log_spanning_trees(weighted) == pytest.approx(math.log(10.0))  # product of the weights
    split = weighted_laplacian(4, [(0, 1, 1.0), (2, 3, 1.0)])
    assert log_spanning_trees(split) == -math.inf


def test_edges_computed_on_request_in_one_batch_equal_those_computed_at_every_keyframe(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The SLAM records a keyframe's edges and computes them when the graph is first asked for, all
    pending ones in one batch: the same edges, in the same order, as computing them at every keyframe."""
    from explorl.sim.slam_drive import run_slam_drive
    from explorl.slam.system import Slam
    from explorl.world.registry import load_world

    world = load_world("aws_house")
    _, lazy, _ = run_slam_drive(world, duration_s=90.0)
    add = Slam._add_covisibility_edges

    def eager(self: Slam, k: int, ids: np.ndarray) -> None:
        add(self, k, ids)
        assert not self._graph.pending or len(self.edges) > 0  # computes what this keyframe recorded

    monkeypatch.setattr(Slam, "_add_covisibility_edges", eager)
    _, each, _ = run_slam_drive(world, duration_s=90.0)
    # the drive's report asked for the lazy run's edges once, at its end: one batch
    a, b = lazy.edges, each.edges
    assert len(a) == len(b) > 50 and {e.kind for e in a} == {"odometry", "covisibility"}
    for x, y in zip(a, b, strict=True):
        assert (x.i, x.j, x.kind, x.shared, x.weight) == (y.i, y.j, y.kind, y.shared, y.weight)
        np.testing.assert_array_equal(x.information, y.information)
