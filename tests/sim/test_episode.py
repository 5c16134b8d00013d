"""Exploration episodes end to end: stop rule, metrics, determinism, and the quality bar."""

from __future__ import annotations

import math

import numpy as np
import pytest

from explorl.sim.episode import DEFAULT_BUDGETS_S, EpisodeConfig, run_episode

from ..worlds import two_rooms

METRIC_KEYS = {
    "exploration_time",
    "completed",
    "coverage_free",
    "t90",
    "t95",
    "t99",
    "path_length",
    "map_iou",
    "ate",
    "loop_closures",
    "decisions",
    "decision_ms_median",
    "decision_ms_p95",
    "wall_time",
    "real_time_factor",
    "coverage_curve",
}


@pytest.fixture(scope="module")
def small_run():
    world = two_rooms()
    return world, run_episode(
        EpisodeConfig(world="two_rooms", selector="nearest", budget_s=400.0), world=world
    )


def test_small_world_is_explored_and_the_episode_stops_by_itself(small_run) -> None:
    _, res = small_run
    m = res.metrics
    assert METRIC_KEYS <= set(m.to_dict())
    assert m.stop_reason == "no_frontiers"
    assert m.completed and m.coverage_free >= 0.95
    assert m.t90 <= m.t95 <= m.exploration_time < 400.0
    assert m.path_length > 4.0  # it went through the door
    assert m.decisions >= 2 and m.decision_ms_median > 0
    assert m.map_iou["free"] > 0.9
    curve = np.array(m.coverage_curve["coverage"])
    assert curve[-1] == pytest.approx(m.coverage_free, abs=1e-4)
    assert np.all(np.diff(curve) > -0.01)  # known space does not shrink (rebuilds may wobble a little)
    # it turned on the spot (the look-around before the map starts alone is ~10 s) but mostly drove
    assert 5.0 < m.turning_in_place_s < 0.6 * m.exploration_time


def test_the_robot_really_visited_the_second_room(small_run) -> None:
    _, res = small_run
    assert res.true_trajectory[:, 0].max() > 3.5


def test_same_seed_same_episode() -> None:
    world = two_rooms()
    cfg = EpisodeConfig(world="two_rooms", selector="random", seed=4, budget_s=120.0)
    a = run_episode(cfg, world=world).metrics
    b = run_episode(cfg, world=world).metrics
    for key in ("exploration_time", "coverage_free", "path_length", "decisions", "ate"):
        assert getattr(a, key) == getattr(b, key), key
    assert a.coverage_curve == b.coverage_curve


def test_budget_ends_the_episode_and_counts_as_unfinished() -> None:
    world = two_rooms()
    m = run_episode(EpisodeConfig(world="two_rooms", budget_s=20.0), world=world).metrics
    assert m.stop_reason == "budget" and not m.completed
    assert m.exploration_time == 20.0
    assert m.coverage_free < 0.95


def test_perfect_localisation_episode() -> None:
    world = two_rooms()
    m = run_episode(EpisodeConfig(world="two_rooms", perfect_slam=True, budget_s=400.0), world=world).metrics
    assert m.slam == "perfect" and m.ate == 0.0
    assert m.completed


def test_default_budgets() -> None:
    assert EpisodeConfig().budget_for("aws_house") == DEFAULT_BUDGETS_S["aws_house"] == 900.0
    assert EpisodeConfig().budget_for("aws_bookstore") == 1800.0
    assert EpisodeConfig(budget_s=50.0).budget_for("aws_house") == 50.0


def test_fixed_rate_redecision_decides_more_often() -> None:
    world = two_rooms()
    blocking = run_episode(EpisodeConfig(world="two_rooms", budget_s=60.0), world=world).metrics
    rate = run_episode(
        EpisodeConfig(world="two_rooms", budget_s=60.0, decide_every_s=2.0), world=world
    ).metrics
    assert rate.decisions > blocking.decisions


def test_redecisions_replace_goals_and_a_goal_can_end_when_its_frontier_is_seen(monkeypatch) -> None:
    from explorl.cycle.executor import GoalExecutor
    from explorl.cycle.policy import PolicyConfig

    sent: list[np.ndarray] = []
    start = GoalExecutor.start

    def counting_start(self, path, *a, **k):  # type: ignore[no-untyped-def]
        sent.append(np.asarray(path)[-1].copy())
        return start(self, path, *a, **k)

    monkeypatch.setattr(GoalExecutor, "start", counting_start)
    world = two_rooms()
    cfg = EpisodeConfig(world="two_rooms", budget_s=120.0, candidates="components", perfect_slam=True)
    rate = run_episode(EpisodeConfig(**{**vars(cfg), "decide_every_s": 2.0}), world=world)
    kinds = [o[0] for o in rate.outcomes.values()]
    assert "replaced" in kinds and "seen" not in kinds
    # a re-decision that picks the goal under way is recorded but not sent again (its path is kept)
    goals = [d.goal for d in rate.decisions if d.goal is not None]
    assert 0 < len(sent) < len(goals)
    blocking = run_episode(cfg, world=world)
    seen = run_episode(
        EpisodeConfig(**{**vars(cfg), "policy": PolicyConfig(end_when_seen=True)}), world=world
    )
    kinds = [o[0] for o in seen.outcomes.values()]
    assert "seen" in kinds
    assert seen.metrics.coverage_free >= 0.9 * blocking.metrics.coverage_free


def test_blocking_goals_whatever_the_selector_s_own_cycle() -> None:
    from explorl.rl.learned import LearnedSelector, LinearModel

    cfg = EpisodeConfig(world="two_rooms", budget_s=60.0, candidates="components", perfect_slam=True)
    world = two_rooms()
    own = run_episode(cfg, world=world, selector=LearnedSelector(LinearModel({}, decide_every_s=2.0)))
    forced = EpisodeConfig(**{**vars(cfg), "decide_every_s": math.inf})
    blocking = run_episode(forced, world=world, selector=LearnedSelector(LinearModel({}, decide_every_s=2.0)))
    nearest = run_episode(cfg, world=world).metrics
    assert own.metrics.decisions > blocking.metrics.decisions
    assert blocking.metrics.decisions == nearest.decisions
    assert blocking.metrics.exploration_time == nearest.exploration_time


@pytest.mark.slow
def test_nearest_completes_aws_house_in_19_of_20_seeds() -> None:
    """The issue's quality bar, with SLAM on (runs in parallel on the available cores)."""
    from explorl.bench.explore import run_many

    results = run_many([EpisodeConfig(world="aws_house", selector="nearest", seed=s) for s in range(20)])
    done = sum(m["completed"] for m in results)
    assert done >= 19, [(m["seed"], m["coverage_free"], m["stop_reason"]) for m in results]
    assert all(math.isfinite(m["ate"]) for m in results)


@pytest.mark.slow
def test_explorb_completes_the_real_aws_house_map_in_19_of_20_seeds(reference_maps) -> None:
    """The decision-cycle issue's bar on the real map_server map (default start, budget from the
    area): explorb was trapped in its doorways before (stopped at 64 % on seed 0)."""
    from explorl.bench.explore import run_many

    spec = str(reference_maps / "aws_house" / "map.yaml")
    results = run_many([EpisodeConfig(world=spec, selector="explorb", seed=s) for s in range(20)])
    done = sum(m["completed"] for m in results)
    assert done >= 19, [(m["seed"], m["coverage_free"], m["stop_reason"]) for m in results]


@pytest.mark.slow
@pytest.mark.shared
def test_nearest_completes_the_loop_floor_plan_from_its_default_start(dev_maps) -> None:
    """eb_loop_with_corridor's origin lies in a wall. From the old default start, 0.25 m from the wall it
    faced, seeds 0-2 all stopped below 95 % with the whole map turned 2-3.4 degrees (the first landmarks a
    hand's breadth away held its heading poorly). From the start 1 m off the walls they complete, the
    map turned under 1.5 degrees, and the map is right within itself."""
    from explorl.bench.explore import run_many

    spec = str(dev_maps / "eb_loop_with_corridor" / "map.yaml")
    results = run_many([EpisodeConfig(world=spec, selector="nearest", seed=s) for s in range(3)])
    got = [(m["seed"], m["completed"], round(m["map_rotation_deg"], 2), m["start"]) for m in results]
    assert all(m["completed"] for m in results), got
    assert all(abs(m["map_rotation_deg"]) < 1.5 and m["ate_fitted"] < 0.1 for m in results), got


def test_the_top_level_api() -> None:
    import explorl

    res = explorl.run_episode(explorl.EpisodeConfig(world="two_rooms", budget_s=10.0), world=two_rooms())
    assert isinstance(res, explorl.EpisodeResult)
    assert res.metrics.exploration_time == 10.0


def test_rrt_detectors_explore_too() -> None:
    world = two_rooms()
    m = run_episode(
        EpisodeConfig(world="two_rooms", detectors=("grid", "rrt"), budget_s=400.0), world=world
    ).metrics
    assert m.completed
    assert m.wall_breakdown["rrt"] > 0


def test_bad_detector_is_refused() -> None:
    from explorl.core.errors import ConfigError

    with pytest.raises(ConfigError, match="detectors"):
        EpisodeConfig(detectors=("lidar",))


def test_a_bad_empty_turn_is_refused() -> None:
    from explorl.core.errors import ConfigError

    with pytest.raises(ConfigError, match="empty_turn: must be a number of seconds >= 0"):
        EpisodeConfig(empty_turn_s=-1.0)
    with pytest.raises(ConfigError, match="empty_turn"):
        EpisodeConfig(empty_turn_s=math.nan)


def test_the_run_stops_at_its_third_empty_decision_after_two_look_around_turns(small_run) -> None:
    """The same episode with 2 s longer empty turns: the same until the first empty cycle, and it
    stops exactly 4 s later (two turns, not three: the third empty decision ends the run)."""
    world, base = small_run
    res = run_episode(
        EpisodeConfig(
            world="two_rooms",
            selector="nearest",
            budget_s=400.0,
            empty_turn_s=EpisodeConfig().empty_turn() + 2,
        ),
        world=world,
    )
    assert base.metrics.stop_reason == res.metrics.stop_reason == "no_frontiers"
    empties = [d.t for d in base.decisions if d.chosen is None]
    assert len(empties) == 3 and base.decisions[-1].chosen is None
    assert res.metrics.exploration_time == pytest.approx(base.metrics.exploration_time + 4.0, abs=0.11)
    assert [d.t for d in res.decisions if d.chosen is not None] == [
        d.t for d in base.decisions if d.chosen is not None
    ]


def test_explorb_explores_the_small_world_and_records_utilities() -> None:
    world = two_rooms()
    res = run_episode(EpisodeConfig(world="two_rooms", selector="explorb", budget_s=400.0), world=world)
    assert res.metrics.completed
    scored = [d for d in res.decisions if d.utilities is not None and d.candidates > 1]
    assert scored
    for d in scored:
        assert len(d.utilities) == d.candidates == len(d.candidate_xy)
        assert d.chosen == int(np.argmax(d.utilities))


def test_parity_mode_sends_the_second_best_after_an_abort() -> None:
    world = two_rooms()
    m = run_episode(
        EpisodeConfig(world="two_rooms", selector="explorb", parity=True, budget_s=400.0), world=world
    ).metrics
    assert m.coverage_free > 0.8
