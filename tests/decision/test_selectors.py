"""Heuristic selectors on hand-made candidates."""

from __future__ import annotations

import numpy as np
import pytest

from explorl.core.errors import ConfigError
from explorl.core.types import CellState, Pose2
from explorl.cycle.registry import builtin_names, make_selector
from explorl.decision import Candidate, DecisionContext, FrontierSelector
from explorl.decision.heuristics import ExploreLite, RrtRevenue
from explorl.world.gridmap import GridMap

GRID = GridMap(np.full((50, 50), CellState.FREE, dtype=np.int8), 0.1)


def _cand(x: float, y: float, gain: float, path_length: float, size: int = 20) -> Candidate:
    path = np.array([[0.0, 0.0], [x, y]])
    return Candidate(np.array([x, y]), np.array([x, y]), gain, 0.5, size, path, path_length)


def _ctx(cands: list[Candidate], seed: int = 0) -> DecisionContext:
    return DecisionContext(0.0, Pose2(0.0, 0.0, 0.0), cands, GRID, rng=np.random.default_rng(seed))


CANDS = [
    _cand(1.0, 0.0, gain=1.0, path_length=1.2, size=8),  # near, small
    _cand(4.0, 0.0, gain=3.0, path_length=4.5, size=40),  # far, big
    _cand(2.0, 1.0, gain=2.0, path_length=2.5, size=30),
]


def test_every_selector_implements_the_protocol_and_returns_none_without_candidates() -> None:
    for name in builtin_names():
        sel = make_selector(name)
        assert isinstance(sel, FrontierSelector)
        assert sel.name == name
        assert sel.clustering in ("mean_shift", "components")
        assert sel.select(_ctx([])).index is None


def test_nearest_and_greedy_gain() -> None:
    assert make_selector("nearest").select(_ctx(CANDS)).index == 0
    assert make_selector("greedy_gain").select(_ctx(CANDS)).index == 1


def test_explore_lite_cost_and_minimum_size() -> None:
    sel = ExploreLite()
    # costs: 3 * 1.2 - 0.8 = 2.8 (a 0.8 m frontier, kept); 3 * 4.5 - 4 = 9.5; 3 * 2.5 - 3 = 4.5
    assert sel.select(_ctx(CANDS)).index == 0
    small = [_cand(1.0, 0.0, 1.0, 1.2, size=5), CANDS[2]]  # 0.5 m frontier: below 0.75 m
    assert sel.select(_ctx(small)).index == 1
    assert ExploreLite(potential_scale=0.1).select(_ctx(CANDS)).index == 1  # gain dominates


def test_rrt_revenue_hysteresis() -> None:
    sel = RrtRevenue()
    # revenues: 1*2*3 - 1 = 5 ; 3*1*3 - 4 = 5 (4 m is outside the 3 m radius) ; 2*2*3 - 2.24 = 9.8
    assert sel.select(_ctx(CANDS)).index == 2
    # without hysteresis: 3 - 1 = 2 ; 9 - 4 = 5 ; 6 - 2.24 = 3.8
    assert RrtRevenue(hysteresis_gain=1.0).select(_ctx(CANDS)).index == 1
    far_big = [_cand(1.0, 0.0, 1.0, 1.0), _cand(3.5, 0.0, 3.0, 3.5)]
    assert RrtRevenue().select(_ctx(far_big)).index == 1  # 9 - 3.5 > 1 * 2 * 3 - 1
    assert RrtRevenue(info_multiplier=1.0).select(_ctx(far_big)).index == 0  # 2 - 1 > 3 - 3.5


def test_random_is_seeded() -> None:
    sel = make_selector("random")
    a = [sel.select(_ctx(CANDS, seed=3)).index for _ in range(5)]
    b = [sel.select(_ctx(CANDS, seed=3)).index for _ in range(5)]
    assert a == b and all(0 <= i < 3 for i in a)
    ctx = _ctx(CANDS, seed=4)
    picks = {sel.select(ctx).index for _ in range(50)}
    assert picks == {0, 1, 2}


def test_unknown_selector_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="selector: unknown 'dopt'"):
        make_selector("dopt")
