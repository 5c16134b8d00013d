"""ExplORB's D-optimality utility: spanning trees, the fast determinant update, hallucination."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from explorl.core.errors import ConfigError
from explorl.core.types import CellState, Pose2
from explorl.cycle.registry import make_selector
from explorl.decision import Candidate, DecisionContext
from explorl.decision.dopt import (
    DoptConfig,
    RealGraph,
    _log_trees_with,
    hallucinate,
    hallucinated_nodes,
    prepare_graph,
    rate_score,
    reference_log_trees,
    solid_from_grid,
    visible_landmarks,
)
from explorl.slam.covisibility import CovisibilityGraph, Edge, log_spanning_trees, weighted_laplacian
from explorl.world.gridmap import GridMap


def _brute_force_trees(n: int, edges: list[tuple[int, int, float]]) -> float:
    """Sum over every spanning tree of the product of its edge weights (enumerate n-1 edge subsets)."""

    def find(parent: list[int], a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    total = 0.0
    for subset in itertools.combinations(range(len(edges)), n - 1):
        parent = list(range(n))
        ok = True
        w = 1.0
        for k in subset:
            i, j, wt = edges[k]
            ri, rj = find(parent, i), find(parent, j)
            if ri == rj:
                ok = False
                break
            parent[ri] = rj
            w *= wt
        if ok:
            total += w
    return total


@pytest.mark.parametrize("seed", range(5))
def test_matrix_tree_theorem_matches_enumeration(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 5
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < 0.7]
    edges = [(i, j, float(rng.uniform(0.5, 3.0))) for i, j in pairs]
    brute = _brute_force_trees(n, edges)
    got = log_spanning_trees(weighted_laplacian(n, edges))
    if brute == 0.0:
        assert got == -math.inf
    else:
        assert got == pytest.approx(math.log(brute), rel=1e-9)


def test_chain_loop_and_star() -> None:
    w = 2.0
    chain = [(i, i + 1, w, "o") for i in range(4)]  # 5 nodes: one tree, weight w^4
    loop = [*chain, (4, 0, w, "o")]  # a 5-cycle: 5 trees of weight w^4
    star = [(0, i, w, "o") for i in range(1, 5)]  # one tree
    assert reference_log_trees(5, chain) == pytest.approx(4 * math.log(w))
    assert reference_log_trees(5, loop) == pytest.approx(math.log(5) + 4 * math.log(w))
    assert reference_log_trees(5, star) == pytest.approx(4 * math.log(w))
    assert reference_log_trees(5, chain[:2]) == -math.inf  # disconnected


def _real_graph(n: int, edges: list[tuple[int, int, float]]) -> RealGraph:
    g = CovisibilityGraph(np.zeros((n, 3)), [Edge(i, j, "odometry", np.eye(3) * w, w) for i, j, w in edges])
    return prepare_graph(g, [np.zeros(0, dtype=np.int64)] * n, np.zeros(0, dtype=np.int64), np.zeros((0, 2)))


@pytest.mark.parametrize("seed", range(8))
def test_fast_determinant_update_equals_the_direct_log_det(seed: int) -> None:
    rng = np.random.default_rng(seed)
    k = 30
    real_edges = [(i, i + 1, float(rng.uniform(1, 5))) for i in range(k - 1)]
    real_edges += [
        (int(a), int(b), float(rng.uniform(0.5, 2))) for a, b in rng.integers(0, k, (15, 2)) if a != b
    ]
    real = _real_graph(k, real_edges)
    h = int(rng.integers(1, 5))
    new = [(k - 1, k, 3.0, "odometry")] + [(k + j - 1, k + j, 3.0, "odometry") for j in range(1, h)]
    for _ in range(6):
        new.append((int(rng.integers(0, k)), k + int(rng.integers(0, h)), float(rng.uniform(0.1, 4)), "loop"))
    all_edges = [(i, j, w, "o") for i, j, w in real_edges] + new
    assert _log_trees_with(real, h, new) == pytest.approx(reference_log_trees(k + h, all_edges), rel=1e-9)


def test_utility_rewards_loop_closures() -> None:
    """Two candidates at the same distance; only one is seen from keyframes that observe its landmarks."""
    data = np.full((60, 100), CellState.FREE, dtype=np.int8)
    grid = GridMap(data, 0.1)
    # keyframes along y = 1, all observing landmarks 0..29 which sit near x = 8, y = 1.5
    k = 12
    poses = np.column_stack([np.linspace(0.5, 3.0, k), np.full(k, 1.0), np.zeros(k)])
    edges = [Edge(i, i + 1, "odometry", np.diag([4e3, 4e3, 1e4]), 5e3) for i in range(k - 1)]
    graph = CovisibilityGraph(poses, edges)
    lm_xy = np.column_stack([np.full(30, 8.0), np.linspace(0.5, 2.5, 30)])
    lm_ids = np.arange(30)
    kf_lms = [lm_ids.copy() for _ in range(k)]

    def cand(goal: tuple[float, float]) -> Candidate:
        start = poses[-1, :2]
        path = np.linspace(start, goal, 40)
        return Candidate(
            np.array(goal), np.array(goal), 1.0, 0.5, 10, path, float(np.hypot(*(np.array(goal) - start)))
        )

    towards = cand((6.0, 1.5))  # ends facing the landmarks: loop closures
    away = cand((3.0, 1.0 - 3.0))  # same-ish distance, facing away
    real = prepare_graph(graph, kf_lms, lm_ids, lm_xy)
    solid = solid_from_grid(grid)
    cfg = DoptConfig()
    h_towards = hallucinate(real, towards, grid, solid, cfg)
    h_away = hallucinate(real, away, grid, solid, cfg)
    assert any(e[3] == "loop" for e in h_towards.edges)
    assert not any(e[3] == "loop" for e in h_away.edges)
    assert h_towards.utility > h_away.utility > 0
    # the selector picks the loop-closing candidate and records every utility
    ctx = DecisionContext(0.0, Pose2(3.0, 1.0, 0.0), [away, towards], grid, graph)
    ctx.keyframe_landmarks, ctx.landmark_ids, ctx.landmark_xy = kf_lms, lm_ids, lm_xy
    # both scores pick the loop-closing candidate and record what they maximised
    for name in ("explorb_paper", "explorb"):
        sel = make_selector(name)
        assert sel.name == name
        choice = sel.select(ctx)
        assert choice.index == 1
        assert choice.scores is not None and len(choice.scores) == 2
    choice = make_selector("explorb_paper").select(ctx)
    assert choice.index == 1
    assert choice.scores is not None and choice.scores[1] == pytest.approx(h_towards.utility)
    choice = make_selector("explorb").select(ctx)
    gain = h_towards.log_trees - real.logdet
    assert choice.scores[1] == pytest.approx(gain / (towards.path_length + 2.0))


# The paper's utility against distance (a chain with weights 5e3 prefers long paths, a graph of
# ORB-SLAM's density near ones): tests/decision/test_dopt_original.py


def test_rate_score_orders_by_distance_for_gains_and_losses() -> None:
    assert rate_score(4.0, 2.0, 2.0) == pytest.approx(1.0)
    assert rate_score(4.0, 1.0, 2.0) > rate_score(4.0, 6.0, 2.0)
    assert rate_score(-1.0, 1.0, 2.0) > rate_score(-1.0, 6.0, 2.0)
    assert rate_score(-math.inf, 1.0, 2.0) == -math.inf
    with pytest.raises(ConfigError, match=r"DoptConfig\.score"):
        DoptConfig(score="fastest")


def test_hallucinated_nodes_follow_the_path() -> None:
    path = np.column_stack([np.linspace(0, 13.0, 131), np.zeros(131)])  # 131 points: k = 3
    nodes = hallucinated_nodes(path, DoptConfig())
    assert len(nodes) == 4
    np.testing.assert_allclose(nodes[-1, :2], [13.0, 0.0])
    np.testing.assert_allclose(nodes[:, 2], 0.0, atol=1e-12)  # heading along the path
    assert np.all(np.diff(nodes[:, 0]) > 0)
    rnd = hallucinated_nodes(path, DoptConfig(random_nodes=True), np.random.default_rng(1))
    rnd2 = hallucinated_nodes(path, DoptConfig(random_nodes=True), np.random.default_rng(1))
    np.testing.assert_array_equal(rnd, rnd2)
    assert len(hallucinated_nodes(path[:10], DoptConfig())) == 2
    # the random draw never repeats the candidate's own node (issue 18): short paths, many seeds
    for m in (2, 3, 4, 61, 62, 130):
        for seed in range(30):
            r = hallucinated_nodes(path[:m], DoptConfig(random_nodes=True), np.random.default_rng(seed))
            assert len(np.unique(r[:, 0])) == len(r), (m, seed)
            np.testing.assert_allclose(r[-1, :2], path[m - 1])


def test_visibility_of_a_hallucinated_node() -> None:
    data = np.full((40, 40), CellState.FREE, dtype=np.int8)
    data[:, 25] = CellState.OCCUPIED  # a wall at x = 2.5..2.6
    grid = GridMap(data, 0.1)
    lms = np.array([[2.45, 2.0], [3.5, 2.0], [1.0, 3.5], [-1.0, 2.0], [1.0, 0.5], [2.45, 0.3]])
    vis = visible_landmarks(grid, solid_from_grid(grid), np.array([0.5, 2.0, 0.0]), lms, DoptConfig())
    # on the wall's face: seen; behind the wall: hidden; outside the 90° view or behind the camera: not
    assert vis.tolist() == [0, 5]  # (2.45, 0.3) is just inside the 45° half-angle


def test_one_candidate_is_sent_and_none_without_candidates() -> None:
    sel = make_selector("explorb")
    grid = GridMap(np.zeros((10, 10), dtype=np.int8), 0.1)
    c = Candidate(
        np.array([0.5, 0.5]), np.array([0.5, 0.5]), 1.0, 0.5, 5, np.array([[0.0, 0.0], [0.5, 0.5]]), 0.7
    )
    assert sel.select(DecisionContext(0.0, Pose2(0, 0, 0), [c], grid)).index == 0
    assert sel.select(DecisionContext(0.0, Pose2(0, 0, 0), [], grid)).index is None
