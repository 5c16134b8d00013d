"""ExplORB's graph built as the original builds it (issue 18): node spacing, zero novelty, the
aliasing of real edge weights, named configurations, and what the paper's utility does with distance
on graphs of realistic density."""

from __future__ import annotations

import math

import numpy as np
import pytest

from explorl.core.errors import ConfigError
from explorl.core.types import CellState, Pose2
from explorl.cycle.registry import make_selector
from explorl.decision import Candidate, DecisionContext
from explorl.decision.dopt import (
    ORIGINAL_GRAPH,
    DoptConfig,
    hallucinate,
    hallucinated_nodes,
    prepare_graph,
    solid_from_grid,
    with_overrides,
)
from explorl.experiments.stats import distance_score_stats
from explorl.slam.covisibility import CovisibilityGraph, Edge, weighted_laplacian
from explorl.store.db import CandidateRow, DecisionRow
from explorl.world.gridmap import GridMap


def _straight(length: float, step: float = 0.1) -> np.ndarray:
    n = round(length / step) + 1
    return np.column_stack([np.linspace(0.0, length, n), np.zeros(n)])


def test_node_spacing_follows_the_resampled_path_length() -> None:
    """12 m of path at 0.1 m: 121 points, ceil(121 / 60) = 3 interior nodes (one per ~4 m); counted at
    NavFn's 0.05 m: 241 points, 5 interior nodes (one per 2-3 m), evenly spaced by arc length."""
    path = _straight(12.0)
    own = hallucinated_nodes(path, DoptConfig())
    navfn = hallucinated_nodes(path, DoptConfig(path_point_spacing_m=0.05))
    assert len(own) == 4 and len(navfn) == 6
    np.testing.assert_allclose(navfn[:, 0], [2.0, 4.0, 6.0, 8.0, 10.0, 12.0], atol=0.051)
    np.testing.assert_allclose(navfn[-1, :2], [12.0, 0.0])
    # the spacing counts metres, not points: a path of coarser points gives the same nodes
    coarse = hallucinated_nodes(_straight(12.0, 0.2), DoptConfig(path_point_spacing_m=0.05))
    assert len(coarse) == len(navfn)
    np.testing.assert_allclose(coarse[:, 0], navfn[:, 0], atol=0.11)
    # short paths: the candidate alone, or one node on the way; never a repeated node
    for length in (0.1, 0.3, 2.9, 3.05, 6.2):
        for random_nodes in (False, True):
            cfg = DoptConfig(path_point_spacing_m=0.05, random_nodes=random_nodes)
            r = hallucinated_nodes(_straight(length), cfg, np.random.default_rng(3))
            assert len(np.unique(r[:, 0])) == len(r)
            assert r[-1, 0] == pytest.approx(length)
    assert len(hallucinated_nodes(_straight(2.9), DoptConfig(path_point_spacing_m=0.05))) == 2
    with pytest.raises(ConfigError, match="path_point_spacing_m"):
        DoptConfig(path_point_spacing_m=0.0)


def _chain_graph(k: int, w: float = 5e3) -> CovisibilityGraph:
    poses = np.column_stack([np.linspace(0.5, 3.0, k), np.full(k, 3.0), np.zeros(k)])
    info = np.diag([4e3, 4e3, 1e4])
    return CovisibilityGraph(poses, [Edge(i, i + 1, "odometry", info, w) for i in range(k - 1)])


def _dense_graph(k: int, w: float = 5e3, seed: int = 0) -> CovisibilityGraph:
    """``k`` keyframes, each covisible with its next 5-10 (the density of ORB-SLAM's covisibility
    graph), every edge of weight ~``w``."""
    rng = np.random.default_rng(seed)
    g = _chain_graph(k, w)
    info = np.diag([4e3, 4e3, 1e4])
    for i in range(k):
        for j in range(i + 2, min(k, i + 1 + int(rng.integers(5, 11)))):
            g.edges.append(Edge(i, j, "covisibility", info, w * float(rng.uniform(0.5, 1.5)), 20))
    return g


def _open_space_context(graph: CovisibilityGraph, novelty: float = 0.5) -> DecisionContext:
    """Two frontiers in open space without landmarks (no loop closure), 2 m and 14 m from the newest
    keyframe."""
    grid = GridMap(np.full((60, 200), CellState.FREE, dtype=np.int8), 0.1)
    start = graph.poses[-1, :2]

    def cand(x: float) -> Candidate:
        xs = np.linspace(start[0], x, round((x - start[0]) / 0.1) + 1)
        path = np.column_stack([xs, np.full(len(xs), 3.0)])
        return Candidate(np.array([x, 3.0]), np.array([x, 3.0]), 1.0, novelty, 10, path, x - start[0])

    ctx = DecisionContext(0.0, Pose2(3.0, 3.0, 0.0), [cand(17.0), cand(5.0)], grid, graph)
    ctx.keyframe_landmarks = [np.zeros(0, dtype=np.int64) for _ in range(graph.n_nodes)]
    ctx.landmark_ids, ctx.landmark_xy = np.zeros(0, np.int64), np.zeros((0, 2))
    return ctx


def test_the_paper_utility_prefers_long_paths_only_on_sparse_graphs() -> None:
    """Without loop closures one more hallucinated node (odometry weight w) raises log U =
    (log n + log t) / n exactly when n log w + n log((n + 1) / n) - log n - log t > 0: on a pure chain
    (one spanning tree, t = w^(n-1), weights 5e3) that always holds and the far frontier wins; on a
    graph as dense as ORB-SLAM's (30 keyframes, each covisible with its next 5-10) log t is far above
    n log w and the near frontier wins. The rate score picks the near one on both."""
    far, near = 0, 1
    for graph, paper_pick in ((_chain_graph(6), far), (_dense_graph(30), near)):
        ctx = _open_space_context(graph)
        assert make_selector("explorb_paper").select(ctx).index == paper_pick
        assert make_selector("explorb").select(ctx).index == near
    # the closed-form condition against the utilities themselves, node by node on both graphs
    for graph in (_chain_graph(6), _dense_graph(30), _dense_graph(12, 40.0, 1)):
        lap = graph.laplacian()
        n, w = graph.n_nodes, 7.5e3
        log_t = float(np.linalg.slogdet(lap[1:, 1:])[1])
        for _ in range(6):
            grow = n * math.log(w) + n * math.log((n + 1) / n) - math.log(n) - log_t
            before = (math.log(n) + log_t) / n
            log_t += math.log(w)  # a new leaf multiplies every spanning tree by its weight
            n += 1
            after = (math.log(n) + log_t) / n
            assert (after > before) == (grow > 0)


def test_zero_novelty_adds_no_edges_in_the_original() -> None:
    ctx = _open_space_context(_chain_graph(6), novelty=0.0)
    real = prepare_graph(ctx.graph, ctx.keyframe_landmarks, ctx.landmark_ids, ctx.landmark_xy)
    solid = solid_from_grid(ctx.grid)
    c = ctx.candidates[1]
    kept = hallucinate(real, c, ctx.grid, solid, DoptConfig())
    assert kept.edges and kept.utility > 0  # explorl: edges scaled by 1 + 0
    gone = hallucinate(real, c, ctx.grid, solid, DoptConfig(zero_novelty_edges=False))
    assert gone.edges == [] and gone.utility == 0.0 and gone.log_trees == -math.inf
    assert len(gone.nodes) == len(kept.nodes)  # the nodes are drawn, they just connect to nothing
    # one candidate of novelty 0 among others: it cannot win with the paper's score or the rate
    ctx2 = _open_space_context(_dense_graph(30))
    zero = ctx.candidates[1]
    ctx2.candidates = [zero, ctx2.candidates[0]]
    for name in ("explorb_original", "explorb:graph=original"):
        choice = make_selector(name).select(ctx2)
        assert choice.index == 1 and choice.scores is not None
        assert choice.scores[0] in (0.0, -math.inf)


def test_real_weight_aliasing_reproduces_the_original_map_py() -> None:
    g = _dense_graph(12, seed=2)
    g.edges.append(Edge(10, 11, "covisibility", np.eye(3), 123.0, 9))  # the newest keyframe's last edge
    empty = [np.zeros(0, dtype=np.int64)] * g.n_nodes
    own = prepare_graph(g, empty, np.zeros(0, np.int64), np.zeros((0, 2)))
    last = prepare_graph(g, empty, np.zeros(0, np.int64), np.zeros((0, 2)), real_weights="last")
    lap = weighted_laplacian(g.n_nodes, [(e.i, e.j, 123.0) for e in g.edges])
    assert last.logdet == pytest.approx(float(np.linalg.slogdet(lap[1:, 1:])[1]), rel=1e-12)
    assert own.logdet == pytest.approx(g.log_spanning_trees(), rel=1e-12)
    assert own.logdet != pytest.approx(last.logdet)
    # --parity turns it on through the context, for any ExplORB configuration
    ctx = _open_space_context(g)
    plain = make_selector("explorb_paper").select(ctx)
    ctx.parity = True
    aliased = make_selector("explorb_paper").select(ctx)
    named = make_selector("explorb_paper:real_weights=last")
    ctx.parity = False
    assert aliased.scores == named.select(ctx).scores
    assert aliased.scores != plain.scores
    with pytest.raises(ConfigError, match="real_weights"):
        DoptConfig(real_weights="first")


def test_named_configurations_and_overrides() -> None:
    original = make_selector("explorb_original")
    assert original.name == "explorb_original"
    cfg = original.config  # type: ignore[attr-defined]
    assert cfg.score == "paper" and all(getattr(cfg, k) == v for k, v in ORIGINAL_GRAPH.items())
    assert original.graph_min_shared == 3  # type: ignore[attr-defined]
    assert make_selector("explorb").graph_min_shared is None  # type: ignore[attr-defined]
    rate = make_selector("explorb:graph=original,rate_offset_m=3")
    assert rate.name == "explorb:graph=original,rate_offset_m=3"
    assert rate.config.score == "rate" and rate.config.rate_offset_m == 3.0  # type: ignore[attr-defined]
    back = with_overrides(DoptConfig(), "graph=original, graph=explorl, covisibility_min_shared=none")
    assert back == DoptConfig()
    assert with_overrides(DoptConfig(), "random_nodes=true,max_loops_per_node=4").max_loops_per_node == 4
    for bad, message in (
        ("explorb:speed=3", "unknown option 'speed'"),
        ("explorb:score", "is not KEY=VALUE"),
        ("explorb:n_min=few", "'few' is not an integer"),
        ("explorb:random_nodes=maybe", "is not true or false"),
        ("explorb:graph=gazebo", "graph='gazebo'"),
        ("explorb:covisibility_min_shared=1", "must be >= 2"),
        ("explorb_paper:score=fastest", "DoptConfig.score"),
    ):
        with pytest.raises(ConfigError, match=message):
            make_selector(bad)


def _row(cands: list[tuple[float, float, float]], chosen: int = 0) -> DecisionRow:
    """A decision at the origin; candidates (x, utility, path)."""
    return DecisionRow(
        0.0, 0.0, 0.0, 0.0, tuple(CandidateRow(x, 0.0, u, 1.0, 0.5, p) for x, u, p in cands), chosen
    )


def test_distance_score_statistics_on_hand_made_decisions() -> None:
    falls = _row([(1.0, 3.0, 1.2), (2.0, 2.0, 2.5), (3.0, 1.0, 3.1)])  # nearest is best: rho -1
    rises = _row([(1.0, 1.0, 1.2), (2.0, 2.0, 2.5), (3.0, 3.0, 3.1), (4.0, 4.0, 4.0)])  # rho +1
    ties = _row([(1.0, 0.0, 1.0), (2.0, 0.0, 2.0), (3.0, 0.0, 3.0)])  # no rank: argmax is the first
    two = _row([(1.0, 1.0, 1.0), (2.0, 2.0, 2.0)])  # fewer than 3: not counted
    s = distance_score_stats("w", "s", [falls, rises, ties, two])
    assert s is not None and s.decisions == 3
    assert s.spearman_euclid == pytest.approx(0.0)  # median of -1 and +1; the ties do not count
    assert s.nearest_pct == pytest.approx(200 / 3) and s.farthest_pct == pytest.approx(100 / 3)
    assert s.chance_nearest_pct == pytest.approx(100 * (1 / 3 + 1 / 4 + 1 / 3) / 3)
    assert s.pick_path_m == pytest.approx((1.2 + 4.0 + 1.0) / 3)
    assert distance_score_stats("w", "s", [two]) is None
    unscored = _row([(1.0, 1.0, 1.0)] * 3)
    unscored = DecisionRow(0, 0, 0, 0, tuple(CandidateRow(c.x, c.y) for c in unscored.candidates), 0)
    assert distance_score_stats("w", "s", [unscored]) is None
