"""The decision cycle's objects on their own: no episode runs here."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from explorl.core.config import RobotConfig
from explorl.core.errors import ConfigError
from explorl.core.types import CellState, Pose2
from explorl.cycle.executor import GoalExecutor, NavigationConfig, Outcome
from explorl.cycle.policy import ExplorationPolicy, PolicyConfig
from explorl.cycle.registry import make_selector
from explorl.decision.base import Choice, DecisionContext
from explorl.decision.candidates import find_candidates
from explorl.navigation.costmap import CostmapConfig, build_costmap
from explorl.navigation.follower import FollowerConfig
from explorl.navigation.planner import Planner
from explorl.world.gridmap import GridMap


def _room_with_unknown_strip() -> GridMap:
    """A 6 m x 4 m walled room, known free except an unknown strip at its right end: one frontier."""
    g = GridMap.filled(60, 40, 0.1, (-1.0, -2.0, 0.0), CellState.FREE)
    g.data[[0, -1], :] = CellState.OCCUPIED
    g.data[:, [0, -1]] = CellState.OCCUPIED
    g.data[1:-1, 50:59] = CellState.UNKNOWN
    return g


def _decide(policy: ExplorationPolicy, grid: GridMap, pose: Pose2, t: float) -> tuple[object, str]:
    cset, _ = policy.candidates(grid, pose)
    sel = make_selector("nearest")
    ctx = DecisionContext(t, pose, cset.candidates, grid)
    choice = sel.select(ctx) if cset.candidates else Choice(None)
    cand = policy.commit(t, pose, cset, choice, 1.0, 0.1)
    return cand, policy.records[-1].kind


def test_candidate_keeps_centroid_and_the_reachable_goal() -> None:
    grid = _room_with_unknown_strip()
    cm = build_costmap(grid)
    planner = Planner(cm)
    planner.from_robot(0.0, 0.0)
    cset = find_candidates(grid, Pose2(0, 0, 0), cm, planner, "mean_shift")
    assert len(cset.candidates) == 1
    c = cset.candidates[0]
    assert np.allclose(c.goal, c.path[-1])
    assert cm.value_at(*c.goal) < 253  # the goal is a cell the robot may stand on
    # blacklisting the region drops it from the candidates but keeps it as reachable-but-blacklisted
    cset2 = find_candidates(grid, Pose2(0, 0, 0), cm, planner, "mean_shift", blacklist=[(*c.goal, 0.75)])
    assert cset2.candidates == [] and len(cset2.blacklisted) == 1 and cset2.dropped["blacklisted"] == 1


def test_a_frontier_inside_a_blacklisted_disc_is_swept_before_the_run_stops() -> None:
    """The corridor case: the only frontier left lies inside a blacklisted region."""
    grid = _room_with_unknown_strip()
    cfg = PolicyConfig(blacklist_after=2, sweep_retries=2, stop_after_empty=1)
    policy = ExplorationPolicy(cfg)
    pose = Pose2(0.0, 0.0, 0.0)
    cand, kind = _decide(policy, grid, pose, 0.0)
    assert cand is not None and kind == "decide"
    far = Pose2(3.0, 0.0, 0.0)  # given up far from where it was sent: no retry exclusion
    policy.outcome(Outcome.NO_PROGRESS, far, 30.0)
    cand, kind = _decide(policy, grid, pose, 31.0)
    assert kind == "decide"
    policy.outcome(Outcome.REACHED, far, 60.0)  # reached, yet the frontier is still there
    assert len(policy.blacklist) == 1
    sweeps = 0
    for k in range(5):
        cand, kind = _decide(policy, grid, pose, 100.0 + k)
        if cand is None:
            break
        assert kind == "sweep"
        sweeps += 1
        policy.outcome(Outcome.NO_PATH, far, 101.0 + k)
    assert sweeps == cfg.sweep_retries  # offered again, a bounded number of times
    assert policy.finished and policy.stop_reason == "frontiers_exhausted" and policy.exhausted == 1
    # with nothing left at all the same rule says no_frontiers
    done = _room_with_unknown_strip()
    done.data[done.data == CellState.UNKNOWN] = CellState.FREE
    p2 = ExplorationPolicy(cfg)
    assert _decide(p2, done, pose, 0.0)[0] is None
    assert p2.finished and p2.stop_reason == "no_frontiers"


def test_a_sweep_redecided_while_driving_keeps_its_goal_and_its_count() -> None:
    """office:1051, seed 51, every 3 s: the corridor to the rest of the office lay in a region
    blacklisted at the start, and the 3 s re-decisions of its one sweep goal counted as the region's
    second sweep and then found it used up, so the run stopped at 27 % coverage."""
    grid = _room_with_unknown_strip()
    cfg = PolicyConfig(blacklist_after=2, sweep_retries=1, stop_after_empty=1)
    policy = ExplorationPolicy(cfg)
    pose, far = Pose2(0.0, 0.0, 0.0), Pose2(3.0, 0.0, 0.0)
    for what in (Outcome.NO_PROGRESS, Outcome.REACHED):  # two visits, the frontier still there
        _decide(policy, grid, pose, 0.0)
        policy.outcome(what, far, 30.0)
    assert len(policy.blacklist) == 1
    cand, kind = _decide(policy, grid, pose, 40.0)  # the one sweep this region has
    assert cand is not None and kind == "sweep" and not policy.kept
    assert policy.stats.sweeps == 1 and policy.blacklist[0].sweeps == 1
    for k in range(3):  # re-decisions while it drives there keep the goal and use no sweep
        again, kind = _decide(policy, grid, Pose2(0.5 * (k + 1), 0.0, 0.0), 43.0 + 3 * k)
        assert again is not None and kind == "sweep" and policy.kept
        assert np.allclose(policy.under_way, cand.goal)
    assert policy.stats.sweeps == 1 and policy.blacklist[0].sweeps == 1 and not policy.finished
    policy.outcome(Outcome.NO_PATH, far, 60.0)  # the sweep itself failed: now the region is used up
    assert policy.under_way is None and not policy.kept
    cand, kind = _decide(policy, grid, pose, 61.0)
    assert cand is None and policy.finished and policy.stop_reason == "frontiers_exhausted"


def test_retry_excludes_the_failed_goal_only_for_the_next_decision() -> None:
    grid = _room_with_unknown_strip()
    policy = ExplorationPolicy(PolicyConfig(stop_after_empty=3))
    pose = Pose2(0.0, 0.0, 0.0)
    _decide(policy, grid, pose, 0.0)
    policy.outcome(Outcome.STUCK, pose, 5.0)  # given up where it was sent: the next best, excluding it
    assert policy.next_kind == "retry" and policy.stats.retries == 1
    cand2, kind = _decide(policy, grid, pose, 6.0)
    assert cand2 is None and kind == "empty"  # the only frontier was excluded
    cand3, kind = _decide(policy, grid, pose, 10.0)
    assert cand3 is not None and kind == "decide"  # back once the exclusion is spent
    assert policy.outcomes[0][0] == "aborted"


def test_the_executor_reports_no_progress_and_reached() -> None:
    grid = GridMap.filled(50, 50, 0.1, (-2.5, -2.5, 0.0), CellState.FREE)
    ex = GoalExecutor(
        NavigationConfig(progress_timeout_s=5.0), RobotConfig(), FollowerConfig(), CostmapConfig()
    )
    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    ex.start(path, Pose2(0, 0, 0), 0.0)
    none = np.zeros((0, 2))
    assert ex.check(1.0, Pose2(0, 0, 0), grid, none, None, False) is None
    assert ex.check(6.0, Pose2(0, 0, 0), grid, none, None, False) is Outcome.NO_PROGRESS
    assert not ex.active
    ex.start(path, Pose2(0, 0, 0), 10.0)
    assert ex.command(Pose2(2.0, 0.05, 0.0)) is Outcome.REACHED
    ex.start(path, Pose2(0, 0, 0), 20.0)
    for k in range(7):
        out = ex.check(20.5 + 0.5 * k, Pose2(0, 0, 0), grid, none, None, True)
    assert out is Outcome.STUCK


def test_a_replan_whose_goal_was_mapped_inscribed_keeps_going_to_a_cell_beside_it() -> None:
    """``nearest`` every 3 s on the goal's three sets, seeds 0-19, aborted 7.6 goals a run, most of them
    (26 of 33 in three runs looked at) because a wall or lidar return mapped beside the goal made its
    own cell inscribed; with the goal tolerance it aborted 0.6 a run."""
    grid = GridMap.filled(50, 50, 0.1, (-2.5, -2.5, 0.0), CellState.FREE)
    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    wall = np.array([[2.1, 0.0]])  # a lidar return 0.1 m past the goal: the goal is inscribed now
    for tol, expect in ((0.5, None), (0.0, Outcome.NO_PATH)):
        ex = GoalExecutor(
            NavigationConfig(goal_tolerance_m=tol), RobotConfig(), FollowerConfig(), CostmapConfig()
        )
        ex.start(path, Pose2(0, 0, 0), 0.0)
        assert ex.check(20.0, Pose2(0, 0, 0), grid, np.zeros((0, 2)), wall, False) is expect
        if expect is None:
            assert ex.goal is not None and 0 < np.hypot(*(ex.goal - path[-1])) <= 0.5
            assert np.hypot(*(ex.goal - wall[0])) > 0.2  # outside the inscribed radius + padding
    with pytest.raises(ConfigError, match="goal_tolerance_m"):
        NavigationConfig(goal_tolerance_m=float("nan"))


def test_the_checks_read_the_map_only_to_replan() -> None:
    """``check`` runs at the lidar rate and takes the map as a function, called only when it replans
    (on the 1,511 m^2 office the map was read 7,882 times in 1,500 s with the checks reading it, 2,025
    without); the replan then gets the same path as from the map itself."""
    grid = GridMap.filled(50, 50, 0.1, (-2.5, -2.5, 0.0), CellState.FREE)
    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    reads = []

    def read() -> GridMap:
        reads.append(1)
        return grid

    nav = NavigationConfig(replan_period_s=2.0)
    lazy, eager = (GoalExecutor(nav, RobotConfig(), FollowerConfig(), CostmapConfig()) for _ in range(2))
    for ex in (lazy, eager):
        ex.start(path, Pose2(0, 0, 0), 0.0)
    none = np.zeros((0, 2))
    assert lazy.check(1.0, Pose2(0.2, 0, 0), read, none, None, False) is None and not reads
    assert lazy.check(2.5, Pose2(0.4, 0, 0), read, none, None, False) is None and len(reads) == 1
    assert eager.check(1.0, Pose2(0.2, 0, 0), grid, none, None, False) is None
    assert eager.check(2.5, Pose2(0.4, 0, 0), grid, none, None, False) is None
    assert lazy.follower is not None and eager.follower is not None
    assert np.array_equal(lazy.follower.path, eager.follower.path)


def test_on_arrival_the_robot_turns_to_face_the_frontier_before_the_goal_counts() -> None:
    ex = GoalExecutor(NavigationConfig(), RobotConfig(), FollowerConfig(), CostmapConfig())
    path = np.array([[0.0, 0.0], [1.0, 0.0]])
    ex.start(path, Pose2(0, 0, 0), 0.0, look_at=np.array([1.0, 1.0]))  # the frontier to the left
    v, w = ex.command(Pose2(1.0, 0.0, 0.0))  # at the goal, facing +x: turn left in place
    assert v == 0.0 and w > 0
    assert ex.command(Pose2(1.0, 0.0, 1.2)) == (0.0, w)  # still 0.37 rad off: keep turning
    assert ex.command(Pose2(1.0, 0.05, 1.5)) is Outcome.REACHED  # within 0.26 rad
    # facing the other way round, the turn is the short one; without a point to face, no turn
    ex.start(path, Pose2(0, 0, 0), 0.0, look_at=np.array([1.0, -1.0]))
    assert ex.command(Pose2(1.0, 0.0, 0.0))[1] < 0
    ex.start(path, Pose2(0, 0, 0), 0.0)
    assert ex.command(Pose2(1.0, 0.0, 3.0)) is Outcome.REACHED


def test_a_cluster_whose_mean_lies_in_mapped_space_keeps_its_richest_member() -> None:
    """Two unknown slots 1.8 m apart in a known room make one mean-shift cluster (1.5 m bandwidth)
    whose mean lies between them, where the gain is below the 0.5 m^2 floor; the candidate moves to
    the member that sees the most instead of being dropped (a bent corridor's frontier ended a run
    at 59 % that way)."""
    from explorl.frontiers.detect import information_gain

    g = GridMap.filled(100, 60, 0.1, (-1.0, -3.0, 0.0), CellState.FREE)
    g.data[[0, -1], :] = CellState.OCCUPIED
    g.data[:, [0, -1]] = CellState.OCCUPIED
    g.data[20:40, 20:23] = CellState.UNKNOWN  # x 1.0-1.3
    g.data[20:40, 38:41] = CellState.UNKNOWN  # x 2.8-3.1
    cm = build_costmap(g, None, CostmapConfig())
    planner = Planner(cm)
    planner.from_robot(0.0, 0.0)
    cset = find_candidates(g, Pose2(0.0, 0.0, 0.0), cm, planner, "mean_shift")
    assert len(cset.clusters) == 1
    mean = cset.clusters[0].centre
    assert information_gain(g, mean[None], 1.0)[0] < 0.5  # the mean alone would be dropped
    assert len(cset.candidates) == 1, cset.dropped
    c = cset.candidates[0]
    assert c.gain >= 0.5 and np.hypot(*(c.goal - mean)) > 0.5  # at a slot, not the mean
    np.testing.assert_allclose(c.centroid, mean)  # the centroid is still the cluster's


def test_the_escape_leads_away_from_an_obstacle_next_to_the_robot() -> None:
    """A box corner 0.17 m from the robot: the plan may leave its halo but not cut through it."""
    grid = GridMap.filled(60, 60, 0.05, (-1.5, -1.5, 0.0), CellState.FREE)
    box = (0.05, 0.1)  # a lethal cell up-left of the robot
    ix, iy = grid.world_to_cell(-box[0] - 0.1, box[1] + 0.05)
    grid.data[int(iy) : int(iy) + 3, int(ix) - 5 : int(ix) + 1] = CellState.OCCUPIED
    cm = build_costmap(grid, None, CostmapConfig())
    planner = Planner(cm, escape_m=0.3)
    path = planner.plan((0.0, 0.0), (-1.0, 1.0))
    assert path is not None
    clear = [float(cm.clearance_m[grid.cell_index(x, y)[1], grid.cell_index(x, y)[0]]) for x, y in path]
    inscribed = 0.15 + 0.05
    first_out = next(i for i, c in enumerate(clear) if c > inscribed)
    assert all(b >= a for a, b in itertools.pairwise(clear[: first_out + 1]))


@pytest.mark.parametrize(
    "bad",
    [
        {"retry_radius_m": 0},
        {"stop_after_empty": 0},
        {"sweep_retries": -1},
        {"same_goal_m": -0.1},
        {"redecide_growth_m2": float("nan")},
    ],
)
def test_policy_config_refuses_bad_values(bad: dict) -> None:
    from explorl.core.errors import ConfigError

    with pytest.raises(ConfigError):
        PolicyConfig(**bad)


def test_candidate_sets_mean_shift_components_and_their_union() -> None:
    from explorl.core.errors import ConfigError
    from explorl.ros.explorer import ExploreParams
    from explorl.sim.episode import EpisodeConfig

    g = _room_with_unknown_strip()
    g.data[1:8, 20:30] = CellState.UNKNOWN  # a second frontier, along the bottom wall
    cm = build_costmap(g, None, CostmapConfig())
    planner = Planner(cm)
    planner.from_robot(0.5, 0.0)
    n = {
        k: len(find_candidates(g, Pose2(0.5, 0.0, 0.0), cm, planner, k).clusters)
        for k in ("mean_shift", "components", "union")
    }
    assert n["union"] == n["mean_shift"] + n["components"] and min(n.values()) >= 1, n
    with pytest.raises(ConfigError, match="candidates"):
        EpisodeConfig(candidates="voronoi")
    with pytest.raises(ConfigError, match="candidates"):
        ExploreParams(candidates="voronoi")


def test_a_goal_under_way_is_redecided_only_after_the_period_and_when_the_map_grew() -> None:
    grid = _room_with_unknown_strip()
    policy = ExplorationPolicy(PolicyConfig(redecide_growth_m2=0.1))
    pose = Pose2(0.0, 0.0, 0.0)
    assert not policy.redecision_due(10.0, 5.0, 3.0)  # no goal under way
    cset, _ = policy.candidates(grid, pose)
    cand = policy.commit(0.0, pose, cset, Choice(0), 1.0, 0.1, known_area_m2=20.0)
    assert cand is not None
    assert not policy.redecision_due(2.9, 30.0, 3.0)  # too early
    assert not policy.redecision_due(9.0, 20.05, 3.0)  # late, but the map did not grow
    assert policy.redecision_due(3.0, 20.1, 3.0)
    assert not policy.redecision_due(100.0, 99.0, None)  # blocking goals
    # the same goal (within same_goal_m) is kept, another one is sent
    assert policy.keeps_goal(cand.goal, cand.goal + 0.3)
    assert not policy.keeps_goal(cand.goal, cand.goal + 1.0)
    assert not policy.keeps_goal(None, cand.goal)
    policy.outcome(Outcome.REACHED, pose, 5.0)
    assert not policy.redecision_due(50.0, 90.0, 3.0)  # nothing under way any more


def test_a_goal_ends_when_its_frontier_is_seen_only_with_end_when_seen() -> None:
    grid = _room_with_unknown_strip()
    pose = Pose2(0.0, 0.0, 0.0)
    for flag in (False, True):
        policy = ExplorationPolicy(PolicyConfig(end_when_seen=flag))
        cset, _ = policy.candidates(grid, pose)
        policy.commit(0.0, pose, cset, Choice(0), 1.0, 0.1)
        assert not policy.goal_seen(grid)  # the strip is still unknown
        seen = grid.copy()
        seen.data[1:-1, 50:59] = CellState.FREE  # mapped
        assert policy.goal_seen(seen) is flag
        policy.outcome(Outcome.SEEN, pose, 3.0)
        # a goal that went because it was seen is neither a failure nor a visit: nothing is blacklisted
        assert policy.failures == [] and policy.stats.aborted == 0 and policy.stats.reached == 0


def test_the_clearing_fallback_is_read_only_when_every_candidate_was_unreachable() -> None:
    """A wall of obstacle points across the room cuts the robot off its one frontier: the candidates
    are rebuilt on the fallback obstacles (the clearing recovery), which are then read, whether given
    as points or as the function giving them (the same set); with the way open they are not read."""
    grid, pose = _room_with_unknown_strip(), Pose2(0.0, 0.0, 0.0)
    wall = np.column_stack([np.full(41, 2.0), np.linspace(-2.0, 2.0, 41)])
    reads: list[int] = []

    def fallback() -> np.ndarray:
        reads.append(1)
        return np.zeros((0, 2))

    sets = []
    for given in (fallback, np.zeros((0, 2))):
        policy = ExplorationPolicy()
        cset, cleared = policy.candidates(grid, pose, wall, given)
        assert cleared and len(cset.candidates) == 1 and policy.stats.costmap_clearings == 1
        sets.append(cset.candidates[0])
    assert reads == [1]
    np.testing.assert_array_equal(sets[0].path, sets[1].path)
    _, cleared = ExplorationPolicy().candidates(grid, pose, None, fallback)
    assert not cleared and reads == [1]  # the way was open: the fallback was not read
