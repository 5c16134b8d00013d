"""The learned selector: its features, its scoring rule, its model file and the policy search."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from explorl.core.errors import ExplorlError
from explorl.core.types import CellState, Pose2
from explorl.cycle.registry import make_selector
from explorl.decision import Candidate, DecisionContext
from explorl.decision.heuristics import ExploreLite
from explorl.rl.features import FEATURES, candidate_features
from explorl.rl.learned import (
    START_WEIGHTS,
    LearnedSelector,
    LinearModel,
    load_model,
    packaged_model_path,
)
from explorl.sim.episode import EpisodeConfig, run_episode
from explorl.world.gridmap import GridMap

GRID = GridMap(np.full((80, 80), CellState.FREE, dtype=np.int8), 0.1)


def _cand(x: float, y: float, size: int, path: list[tuple[float, float]], gain: float = 1.0) -> Candidate:
    p = np.array(path, float)
    length = float(np.hypot(*np.diff(p, axis=0).T).sum())
    return Candidate(np.array([x, y]), p[-1].copy(), gain, 0.4, size, p, length)


def _ctx(cands: list[Candidate], yaw: float = 0.0) -> DecisionContext:
    return DecisionContext(0.0, Pose2(0.0, 0.0, yaw), cands, GRID)


CANDS = [
    _cand(2.0, 0.0, 8, [(0, 0), (2, 0)]),  # ahead, 2 m, small
    _cand(0.0, 3.0, 40, [(0, 0), (0, 1), (0, 3)], gain=2.5),  # to the left, 3 m, big
    _cand(-3.0, 4.0, 20, [(0, 0), (0, 4), (-3, 4)]),  # behind a corner: 7 m of path for 5 m
]


def test_turn_features_equal_their_whole_array_definitions() -> None:
    """``heading_change`` and ``arrival_turn`` find the path's first point 1 m from its start and its
    last point 0.5 m from its goal in a compiled scan: the same points, so the same figures bit for
    bit, as the whole-array ``np.hypot`` tests (random walks, with paths shorter than both radii)."""
    import math

    from explorl.core.types import wrap_angle
    from explorl.rl.features import ARRIVAL_TOLERANCE_RAD, arrival_turn, heading_change

    rng = np.random.default_rng(5)
    short = [0, 0]  # paths with no point 1 m from the start / 0.5 m from the goal
    for trial in range(300):
        n = int(rng.integers(2, 60))
        steps = rng.normal(0.0, 0.05 if trial % 3 == 0 else 0.15, (n - 1, 2))
        p = np.vstack([[0.3, -0.2], 0.3 + np.cumsum(steps, axis=0)])
        c = Candidate(p[-1] + rng.normal(0, 0.5, 2), p[-1].copy(), 1.0, 0.5, 10, p, 1.0)
        ctx = DecisionContext(0.0, Pose2(0.3, -0.2, float(rng.uniform(-3, 3))), [c], GRID)
        far = np.nonzero(np.hypot(p[:, 0] - p[0, 0], p[:, 1] - p[0, 1]) >= 1.0)[0]
        d = p[far[0] if len(far) else -1] - p[0]
        short[0] += not len(far)
        want = abs(wrap_angle(math.atan2(float(d[1]), float(d[0])) - ctx.pose.yaw)) if np.any(d) else 0.0
        assert heading_change(ctx, c) == want
        look = c.centroid - p[-1]
        back = np.nonzero(np.hypot(p[:, 0] - p[-1, 0], p[:, 1] - p[-1, 1]) >= 0.5)[0]
        e = p[-1] - p[back[-1] if len(back) else 0]
        short[1] += not len(back)
        if float(np.hypot(*look)) < 0.1 or not np.any(e):
            want = 0.0
        else:
            turn = abs(wrap_angle(math.atan2(look[1], look[0]) - math.atan2(e[1], e[0])))
            want = max(0.0, turn - ARRIVAL_TOLERANCE_RAD)
        assert arrival_turn(c) == want
    assert 10 < short[0] < 290 and 10 < short[1] < 290  # both branches of both scans were taken


def test_features_in_physical_units() -> None:
    f = candidate_features(_ctx(CANDS), goals=[np.array([2.2, 0.1])])
    col = {n: f[:, i] for i, n in enumerate(FEATURES)}
    np.testing.assert_allclose(col["path_distance"], [2.0, 3.0, 7.0])
    np.testing.assert_allclose(col["size"], [0.8, 4.0, 2.0])
    np.testing.assert_allclose(col["heading_change"], [0.0, np.pi / 2, np.pi / 2])
    np.testing.assert_array_equal(col["visits"], [1, 0, 0])  # an earlier goal 0.22 m from the first
    np.testing.assert_allclose(col["isolation"], [np.hypot(2, 3), np.hypot(3, 1), np.hypot(3, 1)])
    np.testing.assert_allclose(col["detour"], [0.0, 0.0, 2.0])
    np.testing.assert_allclose(col["explore_lite_cost"], [5.2, 5.0, 19.0])
    np.testing.assert_allclose(col["gain_rate"], [1 / 3, 2.5 / 4, 1 / 8])
    assert not col["dopt"].any()  # not given: 0


def test_zero_weights_are_nearest_and_explore_lite_weights_are_its_cost() -> None:
    nearest = LearnedSelector(LinearModel({}))
    assert nearest.select(_ctx(CANDS)).index == 0
    lite = LearnedSelector(LinearModel(START_WEIGHTS["explore_lite"]))
    # explore_lite costs 5.2, 5.0, 19.0: the big frontier 3 m away beats the small one 2 m away
    assert lite.select(_ctx(CANDS)).index == 1 == ExploreLite().select(_ctx(CANDS)).index
    choice = lite.select(_ctx(CANDS))
    assert choice.scores is not None and np.argmax(choice.scores) == 1
    assert LearnedSelector(LinearModel({})).select(_ctx([])).index is None


def test_zero_weights_reproduce_the_nearest_episode() -> None:
    """In a whole episode the rule with no weights makes the nearest selector's every decision."""
    cfg = EpisodeConfig(world="maze:1", seed=3, budget_s=300.0, candidates="components")
    ref = run_episode(cfg).metrics
    got = run_episode(cfg, selector=LearnedSelector(LinearModel({}))).metrics
    assert got.decisions == ref.decisions > 3
    assert got.exploration_time == ref.exploration_time
    assert got.path_length == pytest.approx(ref.path_length)


def test_model_file_round_trip_checksum_and_errors(tmp_path, monkeypatch) -> None:
    m = LinearModel({"size": 0.25, "heading_change": -0.4}, "union", meta={"seed": 3})
    path = tmp_path / "m.json"
    digest = m.save(path)
    assert (tmp_path / "m.json.sha256").read_text().split()[0] == digest
    back = load_model(path)
    assert back.weights["size"] == 0.25 and back.weights["gain"] == 0.0
    assert back.candidates == "union" and back.meta == {"seed": 3}
    sel = make_selector(f"learned:{path}")
    assert sel.name == "learned:m.json" and sel.clustering == "union"
    # tampered, unverified, malformed: one line naming the file
    path.write_text(path.read_text().replace("0.25", "0.5"))
    with pytest.raises(ExplorlError, match="checksum mismatch"):
        load_model(path)
    (tmp_path / "m.json.sha256").unlink()
    with pytest.raises(ExplorlError, match="no checksum file"):
        load_model(path)
    monkeypatch.setenv("EXPLORL_TRUST_UNVERIFIED", "1")
    assert load_model(path).weights["size"] == 0.5
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "explorl-learned-selector", "weights": {"colour": 1.0}}))
    with pytest.raises(ExplorlError, match=r"bad\.json: weights: unknown feature 'colour'"):
        load_model(bad)
    bad.write_text("{not json")
    with pytest.raises(ExplorlError, match="not JSON"):
        load_model(bad)
    bad.write_text(json.dumps({"format": "something else"}))
    with pytest.raises(ExplorlError, match="format"):
        load_model(bad)


def test_the_packaged_model_loads_verified_and_is_not_a_heuristic() -> None:
    path = packaged_model_path()
    assert path.exists() and path.with_name(path.name + ".sha256").exists()
    sel = make_selector("learned")
    assert isinstance(sel, LearnedSelector) and sel.name == "learned"
    model = load_model(path)
    assert model.meta["trained_by"].startswith("explorl train-online")
    assert any(abs(v) > 1e-6 for v in model.weights.values())
    # it runs in the cycle its training command wrote: --run-every if given, else --decide-every
    cfg = model.meta["config"]
    assert model.decide_every_s == (cfg.get("run_every_s") or cfg["decide_every_s"])
    with pytest.raises(ExplorlError, match="dqn:MODEL"):
        make_selector("dqn")


def test_search_runs_generations_on_shared_worlds_and_starts_at_the_better_rule(tmp_path) -> None:
    pytest.importorskip("cma")
    from explorl.rl.search import SearchConfig, episode_base, episodes_total, search

    cfg = SearchConfig(
        generations=2, popsize=2, worlds_per_generation=1, worlds=("maze",), jobs=1, run_every_s=1.5
    )
    seen = []
    res = search(cfg, tmp_path, on_episode=seen.append)
    assert len(seen) == res.episodes == episodes_total(cfg) == 2 + 2 * 4
    assert res.start == min(res.start_times, key=res.start_times.__getitem__)
    assert [g.index for g in res.generations] == [0, 1]
    g0 = res.generations[0]
    # the first generation's worlds are the start's: the starting rule scores the same time again
    assert g0.start_s == pytest.approx(res.start_times[res.start])
    assert g0.mean_model_s == pytest.approx(g0.start_s)  # the mean starts at the starting rule
    assert g0.best_s <= g0.population_mean_s
    log = json.loads((tmp_path / "search.json").read_text())
    assert len(log["generations"]) == 2 and log["start"] == res.start
    assert res.decisions > 0 and res.decisions_per_second > 0
    assert res.model.meta["episodes"] == res.episodes
    # trained every 3 s, written to run every 1.5 s, and the file says both
    assert res.model.decide_every_s == 1.5 and res.model.meta["config"]["decide_every_s"] == 3.0
    assert res.model.meta["config"]["run_every_s"] == 1.5
    with pytest.raises(ExplorlError, match="run_every_s"):
        SearchConfig(run_every_s=0.0)
    # the three localisations: perfect, SLAM on as evaluated, SLAM on without its noise
    assert episode_base(cfg).perfect_slam and not episode_base(cfg).odometry.perfect
    slam = episode_base(replace(cfg, perfect_slam=False))
    assert not slam.perfect_slam and not slam.odometry.perfect and slam.slam.lost_below > 0
    clean = episode_base(replace(cfg, perfect_slam=False, clean_slam=True))
    assert not clean.perfect_slam and clean.odometry.perfect and clean.slam.lost_below == 0
    with pytest.raises(ExplorlError, match="clean_slam: needs perfect_slam=False"):
        SearchConfig(clean_slam=True)


def test_continuation_marks_the_goal_under_way_and_a_kept_goal_is_not_a_new_visit() -> None:
    from explorl.rl.features import SELECTOR_FEATURES, selector_features

    col = SELECTOR_FEATURES.index("continuation")
    assert not selector_features(_ctx(CANDS))[:, col].any()  # no goal under way (a blocking decision)
    ctx = _ctx(CANDS)
    ctx.last_goal = np.array([0.2, 3.5])  # driving to the second candidate's frontier
    np.testing.assert_array_equal(selector_features(ctx)[:, col], [0, 1, 0])
    sticky = LearnedSelector(LinearModel({"continuation": 2.0}))
    assert sticky.select(ctx).index == 1  # 3 m - 2 m beats the 2 m one
    assert sticky.goals == []  # kept, not visited again
    assert sticky.select(_ctx(CANDS)).index == 0 and len(sticky.goals) == 1
    assert LearnedSelector(LinearModel({"continuation": 0.5})).select(ctx).index == 0


def test_a_model_carries_its_decision_cycle(tmp_path) -> None:
    path = tmp_path / "m.json"
    LinearModel({"continuation": 1.0}, decide_every_s=3.0).save(path)
    sel = make_selector(f"learned:{path}")
    assert sel.decide_every_s == 3.0
    LinearModel({}).save(path)
    assert make_selector(f"learned:{path}").decide_every_s is None  # blocking goals
    body = json.loads(path.read_text())
    body["decide_every_s"] = "soon"
    from explorl.core.fileio import write_with_checksum

    write_with_checksum(path, json.dumps(body).encode())
    with pytest.raises(ExplorlError, match=r"m\.json: decide_every_s: a number of seconds"):
        load_model(path)
    with pytest.raises(ExplorlError, match="decide_every_s"):
        LinearModel({}, decide_every_s=0.0)


def test_tour_rest_is_the_greedy_tour_left_after_each_candidate_and_its_weight_plans_ahead() -> None:
    from explorl.rl.features import SELECTOR_FEATURES, selector_features, tour_rest

    # a corridor: A 1 m to the right with E 4 m beyond it, B 1.2 m to the left
    line = [
        _cand(1.0, 0.0, 20, [(0, 0), (1, 0)]),
        _cand(-1.2, 0.0, 20, [(0, 0), (-1.2, 0)]),
        _cand(5.0, 0.0, 20, [(0, 0), (5, 0)]),
    ]
    col = SELECTOR_FEATURES.index("tour_rest")
    # from A the nearest is B (2.2), then E (6.2); from B: A then E; from E: A then B
    np.testing.assert_allclose(selector_features(_ctx(line))[:, col], [8.4, 6.2, 6.2])
    assert LearnedSelector(LinearModel({})).select(_ctx(line)).index == 0  # nearest: 1 + 2.2 + 6.2 m
    assert LearnedSelector(LinearModel({"tour_rest": -1.0})).select(_ctx(line)).index == 1  # 1.2 + 6.2 m
    # the path distances bound the distance between goals: 2 m apart in the open, 6 m apart by path
    np.testing.assert_allclose(
        tour_rest(np.array([[2.0, 0.0], [2.0, 2.0]]), np.array([2.0, 8.0])), [6.0, 6.0]
    )
    assert tour_rest(np.array([[1.0, 1.0]]), np.array([1.5])).tolist() == [0.0]


def test_tour_rest_matches_a_plain_greedy_tour_with_ties_to_the_lower_index() -> None:
    from explorl.rl.features import tour_rest

    def plain(g: np.ndarray, d: np.ndarray) -> list[float]:
        n = len(g)
        out = []
        for s in range(n):
            left, cur, total = [k for k in range(n) if k != s], s, 0.0
            while left:
                legs = [max(float(np.hypot(*(g[cur] - g[k]))), abs(d[cur] - d[k])) for k in left]
                j = int(np.argmin(legs))  # the first of equal legs: the lower index
                total += legs[j]
                cur = left.pop(j)
            out.append(total)
        return out

    rng = np.random.default_rng(3)
    for n in (0, 1, 2, 5, 12, 25):
        g = np.round(rng.uniform(-4, 4, (n, 2)))  # whole metres: many equal legs
        d = np.round(rng.uniform(0, 8, n))
        np.testing.assert_allclose(tour_rest(g, d), plain(g, d), rtol=0, atol=1e-9)


def _pocket_ctx(data: np.ndarray, centroids: list[tuple[float, float]]) -> DecisionContext:
    grid = GridMap(data, 0.1)
    cands = [_cand(x, y, 5, [(0.5, 0.5), (x, y)]) for x, y in centroids]
    return DecisionContext(0.0, Pose2(0.5, 0.5, 0.0), cands, grid)


def test_pocket_is_the_unknown_behind_a_frontier_connected_through_unknown_cells() -> None:
    from explorl.rl.features import SELECTOR_FEATURES, pocket, selector_features

    free, occ, unk = CellState.FREE, CellState.OCCUPIED, CellState.UNKNOWN
    data = np.full((100, 100), free, dtype=np.int8)
    data[:, 50:] = unk  # an open unknown half-plane from x = 5 m on
    data[70:80, 20:30] = occ  # a closet: walls around 1 m x 1 m of unknown, open at its bottom
    data[71:80, 21:29] = unk
    data[70, 23:27] = unk  # its mouth (y = 7.0 m), where its frontier is
    data[10:20, 10:20] = occ  # a mapped block with unknown inside, walled on every side
    data[11:19, 11:19] = unk
    ctx = _pocket_ctx(data, [(4.95, 5.0), (2.5, 6.95), (1.0, 0.5), (2.1, 1.5)])
    p = pocket(ctx)
    half_disc = np.pi * 3.0**2 / 2
    assert p[0] == pytest.approx(half_disc, rel=0.05)  # the open wing: the half disc of 3 m
    assert p[1] == pytest.approx(0.1**2 * (9 * 8 + 4), abs=1e-9)  # the closet and its mouth, no more
    assert p[2] == 0.0  # no unknown cell within two cells of the centroid
    assert p[3] == 0.0  # the walled unknown block starts three cells away: not a seed, not reached
    f = selector_features(ctx)
    np.testing.assert_allclose(f[:, SELECTOR_FEATURES.index("pocket")], p)


def test_a_pocket_behind_a_wall_is_not_counted_across_it() -> None:
    from explorl.rl.features import pocket

    free, occ, unk = CellState.FREE, CellState.OCCUPIED, CellState.UNKNOWN
    data = np.full((80, 80), unk, dtype=np.int8)
    data[:, :30] = free
    data[:, 40] = occ  # a mapped wall 1 m beyond the frontier at x = 3 m: the unknown beyond it is cut
    near = pocket(_pocket_ctx(data, [(3.05, 4.0)]))[0]
    data[:, 40] = unk
    open_ = pocket(_pocket_ctx(data, [(3.05, 4.0)]))[0]
    band = 0.1**2 * np.count_nonzero(
        (np.hypot(*np.mgrid[0:80, 0:80][::-1] - np.array([30, 40])[:, None, None]) <= 30)
        & (np.arange(80)[None, :] >= 30) & (np.arange(80)[None, :] < 40)
    )  # fmt: skip
    assert near == pytest.approx(band, abs=1e-9)
    assert open_ > 2 * near


def test_a_search_can_go_on_from_the_packaged_model() -> None:
    from explorl.core.errors import ConfigError
    from explorl.rl.search import SearchConfig, episodes_total, start_rules

    packaged = load_model(packaged_model_path()).weights
    assert start_rules("learned") == {"learned": (packaged, None)}
    assert set(start_rules("auto")) == set(START_WEIGHTS)
    cfg = SearchConfig(start="learned", generations=1, popsize=2, worlds_per_generation=3)
    assert episodes_total(cfg) == 3 * (1 + 1 * 4)
    with pytest.raises(ConfigError, match="learned"):
        SearchConfig(start="best")


def test_connected_counts_leave_out_the_unknown_behind_a_wall_the_disc_counts() -> None:
    """A SLAM map draws a wall twice a few cells apart and leaves unknown cells between the two: the
    disc of ``gain`` counts them, the connected counts stop at the first wall (and equal ``pocket``'s
    flood fill at 1 m and 0.5 m)."""
    from explorl.frontiers.detect import information_gain, novelty
    from explorl.rl.features import SELECTOR_FEATURES, pocket, selector_features

    free, occ, unk = CellState.FREE, CellState.OCCUPIED, CellState.UNKNOWN
    data = np.full((80, 80), free, dtype=np.int8)
    data[:, 30:34] = unk  # the frontier's own unknown band, x = 3.0-3.4 m
    data[:, 34] = occ
    data[:, 35:37] = unk  # a sliver inside a double wall
    data[:, 37] = occ
    grid = GridMap(data, 0.1)
    at = np.array([[3.05, 4.05]])
    c = Candidate(
        at[0], np.array([2.9, 4.05]), float(information_gain(grid, at, 1.0)[0]),
        float(novelty(grid, at, 0.5)[0]), 5, np.array([[0.5, 4.05], [2.9, 4.05]]), 2.4,
    )  # fmt: skip
    ctx = DecisionContext(0.0, Pose2(0.5, 4.05, 0.0), [c], grid)
    col = {n: SELECTOR_FEATURES.index(n) for n in ("gain", "novelty", "gain_rate", "path_distance")}
    disc = selector_features(ctx)[0]
    conn = selector_features(ctx, unknown_counts="connected")[0]
    assert disc[col["gain"]] == c.gain and disc[col["novelty"]] == c.novelty
    ys, xs = np.mgrid[0:80, 0:80]
    within = np.hypot(xs + 0.5 - 30.5, ys + 0.5 - 40.5) <= 10.0
    band = 0.01 * np.count_nonzero(within & (xs >= 30) & (xs < 34))
    assert conn[col["gain"]] == pytest.approx(band, abs=1e-9) == pytest.approx(pocket(ctx, 1.0)[0])
    assert disc[col["gain"]] > conn[col["gain"]] + 0.2  # the sliver: ~0.3 m^2 the disc reads as gain
    assert conn[col["novelty"]] == pytest.approx(min(pocket(ctx, 0.5)[0] / (np.pi * 0.25), 1.0))
    assert conn[col["gain_rate"]] == pytest.approx(band / (2.4 + 1.0))
    others = [
        i for i in range(len(SELECTOR_FEATURES)) if i not in (col["gain"], col["novelty"], col["gain_rate"])
    ]
    np.testing.assert_array_equal(conn[others], disc[others])
    with pytest.raises(ValueError, match="unknown_counts"):
        selector_features(ctx, unknown_counts="ring")
    for counts, f in (("disc", disc), ("connected", conn)):  # the selector scores what its model says
        scores = LearnedSelector(LinearModel({"gain": 10.0}, unknown_counts=counts)).select(ctx).scores
        assert scores == pytest.approx([10.0 * f[col["gain"]] - 2.4])


def test_unknown_counts_is_a_model_field_kept_by_the_file(tmp_path: Path) -> None:
    from explorl.core.errors import ConfigError
    from explorl.rl.search import SearchConfig

    m = LinearModel({"gain": 1.0}, unknown_counts="connected")
    m.save(tmp_path / "m.json")
    assert load_model(tmp_path / "m.json").unknown_counts == "connected"
    assert load_model(packaged_model_path()).unknown_counts == "disc"  # a file without the field
    assert LearnedSelector(m).model.unknown_counts == "connected"
    with pytest.raises(ConfigError, match="unknown_counts: 'ring'"):
        LinearModel({}, unknown_counts="ring")
    with pytest.raises(ConfigError, match=r"SearchConfig\.unknown_counts"):
        SearchConfig(unknown_counts="ring")
    from explorl.rl.search import start_rules

    start = f"learned:{tmp_path / 'm.json'}"
    (name, (weights, _)), *_ = start_rules(start).items()
    assert name == start and weights["gain"] == 1.0 and sum(map(abs, weights.values())) == 1.0
    SearchConfig(start=start, unknown_counts="connected")
    with pytest.raises(ExplorlError, match=r"nowhere\.json"):
        SearchConfig(start=f"learned:{tmp_path / 'nowhere.json'}")


def _residual(hidden: int = 2, seed: int = 0, scale: float = 1.0):
    from explorl.rl.learned import RESIDUAL_INPUTS, Residual

    rng = np.random.default_rng(seed)
    u = rng.normal(size=(hidden, len(RESIDUAL_INPUTS)))
    return Residual(u, rng.normal(size=hidden), scale * rng.normal(size=hidden))


def test_a_residual_at_zero_is_the_linear_rule_and_any_residual_ignores_the_candidates_order() -> None:
    from explorl.rl.features import selector_features
    from explorl.rl.learned import RESIDUAL_INPUTS, Residual

    feats = selector_features(_ctx(CANDS))
    w = {"size": 0.3, "heading_change": -0.5}
    linear = LinearModel(w).scores(feats)
    np.testing.assert_array_equal(LinearModel(w, residual=Residual.zeros(3)).scores(feats), linear)
    r = _residual(scale=5.0)
    with_r = LinearModel(w, residual=r).scores(feats)
    assert np.abs(with_r - linear).max() > 0.1  # it moves the scores
    # by the network's own sum, computed here by hand for the first candidate
    z = r.inputs(feats)
    assert z.shape == (3, len(RESIDUAL_INPUTS))
    raw0 = [*feats[0, [0, 1, 2, 3, 4, 5, 6, 7, 8, 10, 12, 13, 14]], 2.0, np.log(4.0)]
    mean = np.array([r.norm[k][0] for k in RESIDUAL_INPUTS])
    std = np.array([r.norm[k][1] for k in RESIDUAL_INPUTS])
    np.testing.assert_allclose(z[0], (np.array(raw0) - mean) / std)
    assert with_r[0] - linear[0] == pytest.approx(float(np.tanh(r.u @ z[0] + r.b) @ r.a))
    # the same function of every candidate: reversing them reverses the scores
    rev = selector_features(_ctx(CANDS[::-1]))
    np.testing.assert_allclose(LinearModel(w, residual=r).scores(rev), with_r[::-1])
    assert LinearModel(w, residual=r).scores(feats[:0]).shape == (0,)


def test_a_residual_model_file_round_trips_and_bad_fields_name_themselves(tmp_path, monkeypatch) -> None:
    from explorl.rl.features import selector_features

    feats = selector_features(_ctx(CANDS))
    m = LinearModel({"pocket": -0.2}, residual=_residual(hidden=3, seed=1))
    m.save(tmp_path / "r.json")
    body = json.loads((tmp_path / "r.json").read_text())
    assert body["version"] == 2 and len(body["residual"]["a"]) == 3
    back = load_model(tmp_path / "r.json")
    assert back.residual is not None and back.residual.hidden == 3
    np.testing.assert_allclose(back.scores(feats), m.scores(feats), atol=1e-5)  # 6 decimals kept
    sel = make_selector(f"learned:{tmp_path / 'r.json'}")
    assert sel.select(_ctx(CANDS)).index == int(np.argmax(m.scores(feats)))
    # a linear model's file stays version 1, without the field (the packaged model's bytes)
    plain = json.loads(LinearModel({"size": 0.1}).to_json())
    assert plain["version"] == 1 and "residual" not in plain
    packaged = packaged_model_path()
    assert load_model(packaged).to_json() == packaged.read_text()
    monkeypatch.setenv("EXPLORL_TRUST_UNVERIFIED", "1")  # hand-edited files below, no checksums
    for field, value, message in (
        ("a", [1.0, 2.0], r"u must be \[2, 15\] and b \[2\]"),
        ("u", [[1.0, "x"]], "norm, u, b and a must be numbers"),
        ("inputs", ["size"], "inputs must be"),
        ("b", [float("nan")] * 3, "b: every entry must be a finite number"),
    ):
        bad = dict(body, residual=dict(body["residual"], **{field: value}))
        (tmp_path / "bad.json").write_text(json.dumps(bad))
        with pytest.raises(ExplorlError, match=r"bad\.json: residual: " + message):
            load_model(tmp_path / "bad.json")


def test_the_search_vector_encodes_a_residual_and_a_start_must_match_its_size(tmp_path) -> None:
    from explorl.core.errors import ConfigError
    from explorl.rl.search import SearchConfig, decode, encode

    w = {"size": 0.2, "tour_rest": -0.7}
    r = _residual(hidden=2, seed=4)
    x = encode((w, r), 2)
    assert x.shape == (12 + 2 * 15 + 2 + 2,)
    w2, r2 = decode(x, 2)
    assert w2 == pytest.approx({k: w.get(k, 0.0) for k in w2})
    assert r2 is not None
    np.testing.assert_allclose(r2.u, r.u)
    np.testing.assert_allclose(r2.b, r.b)
    np.testing.assert_allclose(r2.a, r.a)
    _, none = decode(encode((w, None), 0), 0)
    assert none is None
    zero = decode(encode((w, None), 2), 2)[1]
    assert zero is not None and not zero.a.any()  # a start without a residual starts at 0
    with pytest.raises(ConfigError, match="hidden"):
        SearchConfig(hidden=9)
    LinearModel(w, residual=r).save(tmp_path / "r.json")
    with pytest.raises(ConfigError, match="hidden=2"):
        SearchConfig(start=f"learned:{tmp_path / 'r.json'}", hidden=0)
    SearchConfig(start=f"learned:{tmp_path / 'r.json'}", hidden=2)


def test_a_search_with_a_residual_starts_at_the_starting_rule_and_writes_it(tmp_path) -> None:
    pytest.importorskip("cma")
    from explorl.rl.search import SearchConfig, search

    cfg = SearchConfig(
        generations=1, popsize=2, worlds_per_generation=1, worlds=("maze",), jobs=1, start="nearest",
        hidden=1, budget_s=200.0,
    )  # fmt: skip
    res = search(cfg, tmp_path)
    g0 = res.generations[0]
    assert g0.mean_model_s == pytest.approx(g0.start_s)  # the residual starts at 0: the start exactly
    assert res.model.residual is not None and res.model.residual.hidden == 1
    assert g0.residual is not None and len(g0.residual["a"]) == 1
    log = json.loads((tmp_path / "search.json").read_text())
    assert len(log["residual"]["u"]) == 1
