"""The stop rule and doorways on worlds built to reproduce what ended real-map runs early (SLAM on,
unless a test says otherwise).

- A bent corridor with a side alcove: a frontier left inside a blacklisted disc (without the final
  sweep the run stops at ~57 %), and a frontier cluster whose mean lies in mapped space (dropped for
  gain, the run stopped at 59 %).
- A sweep goal re-decided while driving (every 3 s) is driven to, not given up (a generated office
  stopped at 27 %).
- A door: one the map's cells leave room for is passed; one narrower than the robot is not, and the
  run says how much space lies beyond it.
- A generated maze whose last frontiers lie behind the robot: the default look-around before the
  stop (two 4 s turns) leaves them unseen; turns that cover the circle find them.
"""

from __future__ import annotations

import math
from typing import Any

import pytest

from explorl.cycle.executor import NavigationConfig
from explorl.cycle.policy import PolicyConfig
from explorl.sim.episode import EpisodeConfig, run_episode
from explorl.sim.episode_metrics import EpisodeMetrics
from explorl.world.registry import load_world
from explorl.world.world import World

from ..worlds import halls_and_corridor, narrow_door


def _run(world: World, selector: str, seed: int, **kw: Any) -> EpisodeMetrics:
    cfg = EpisodeConfig(world=world.name, selector=selector, seed=seed, **kw)
    return run_episode(cfg, world=world).metrics


def test_a_frontier_inside_a_blacklisted_disc_is_swept_before_the_run_stops() -> None:
    """Built when the costmap held the latest lidar scan only (``obstacle_layer=False``), the case
    that ended a real-map run at half its coverage; with the obstacle layer the same seed goes
    around it, so the case is kept in the costmap it was found in."""
    world = halls_and_corridor()
    # built before the replan's goal tolerance: the goal given up there (no_path) is what blacklists
    # the corridor; with the tolerance the robot goes on to a cell beside it and needs no sweep
    latest = NavigationConfig(obstacle_layer=False, goal_tolerance_m=0.0)
    # and before the look-around: its longer empty turns see the far hall's frontier from the corridor
    m = _run(world, "nearest", 1, navigation=latest, empty_turn_s=4.0)
    assert m.completed and m.coverage_free >= 0.95, m.to_dict(with_config=False)
    assert m.sweeps >= 1  # the far hall was reached through a region swept again
    # the old rule (a blacklisted region is dropped for good) stops this run with half the world unseen
    old = _run(world, "nearest", 1, navigation=latest, policy=PolicyConfig(sweep_retries=0), empty_turn_s=4.0)
    assert not old.completed and old.coverage_free < 0.8
    assert old.stop_reason == "frontiers_exhausted" and old.frontiers_left >= 1
    now = _run(world, "nearest", 1, navigation=NavigationConfig(obstacle_layer=False))
    assert now.completed and now.aborts < m.aborts, (now.aborts, m.aborts)


def test_a_blacklisted_frontier_is_swept_with_the_obstacle_layer_too() -> None:
    """With the layer the corridor's far half is reached without it; the sweep still ends the run
    with no frontier left where the old rule leaves one behind (goal tolerance 0, as above)."""
    world = halls_and_corridor()
    nav = NavigationConfig(goal_tolerance_m=0.0)
    m = _run(world, "nearest", 0, navigation=nav)
    assert m.completed and m.sweeps >= 1 and m.stop_reason == "no_frontiers", m.to_dict(with_config=False)
    old = _run(world, "nearest", 0, navigation=nav, policy=PolicyConfig(sweep_retries=0))
    assert old.stop_reason == "frontiers_exhausted" and old.frontiers_left >= 1
    assert old.coverage_free <= m.coverage_free


def test_a_sweep_redecided_every_3_s_is_driven_to_its_end() -> None:
    """office:1051, seed 51 (a held-out world of the learning goal): two goals next to the start
    blacklist the disc the corridor to the rest of the office starts in. Re-deciding every 3 s, each
    re-decision of the sweep goal used to count as another sweep of that region and, once they were
    used up, gave the goal up: the run stopped at 27 % after 88 s."""
    world = load_world("office:1051", seed=51)  # the episode seed places the landmarks
    m = _run(world, "nearest", 51, candidates="components", decide_every_s=3.0)
    assert m.completed and m.stop_reason == "no_frontiers", m.to_dict(with_config=False)
    assert m.sweeps >= 1


def test_a_frontier_cluster_whose_mean_lies_in_mapped_space_is_still_explored() -> None:
    m = _run(halls_and_corridor(), "greedy_gain", 1)
    assert m.completed and m.coverage_free >= 0.95, m.to_dict(with_config=False)


@pytest.mark.parametrize("selector", ["nearest", "explorb", "explore_lite"])
def test_a_door_the_map_leaves_room_for_is_passed(selector: str) -> None:
    """0.60 m for a 0.30 m robot. At 0.1 m cells the map paints each jamb up to a cell into the
    opening and the planner keeps the robot radius + 0.05 m from every wall cell: this is about the
    narrowest door passed on every run (0.50 m closes in the costmap and is not passed)."""
    m = _run(narrow_door(0.6), selector, 0)
    assert m.completed and m.beyond_radius_m2 == 0.0, m.to_dict(with_config=False)


def test_a_room_sealed_by_a_doorway_mapped_shut_is_left_with_the_bare_radius() -> None:
    """house:7 with explorb: the robot entered a room whose doorway the map then painted down to
    four cells; every candidate was unreachable and the run stopped at 56 %. Boxed in (its planner
    reaching under half the mapped free space), it plans on the map alone with the bare radius."""
    m = _run(load_world("house:7"), "explorb", 7)
    assert m.completed and m.coverage_free >= 0.95, m.to_dict(with_config=False)


def test_a_door_narrower_than_the_robot_is_reported_beyond_the_radius() -> None:
    m = _run(narrow_door(0.25), "nearest", 0)
    assert not m.completed and m.stop_reason == "no_frontiers"
    # the second room (~4 m x 4 m less its walls' band) is what the radius cannot reach
    assert 0.35 * m.reachable_area_m2 <= m.beyond_radius_m2 <= 0.55 * m.reachable_area_m2
    assert m.coverage_free < 0.7


def test_the_look_around_covers_the_circle_and_finds_what_shorter_turns_leave_behind() -> None:
    """maze:4, episode seed 4, perfect localisation (the README's perfect-localisation quality
    table): the robot stands at the foot of an unexplored column whose frontiers are all filtered
    out. The two 4 s empty turns of the rule before (2.4 rad with a 90° camera) stop the run at 85 %;
    the default look-around, two 7.85 s turns (the circle less the camera's field of view), maps the
    column and completes."""
    cfg = EpisodeConfig()
    turned = 2 * cfg.empty_turn() * cfg.navigation.recovery_turn_rate_rps + cfg.sensors.depth.hfov_rad
    assert turned == pytest.approx(2 * math.pi) and cfg.empty_turn() == pytest.approx(7.854, abs=1e-3)
    world = load_world("maze:4", seed=4)
    short = _run(world, "nearest", 4, perfect_slam=True, empty_turn_s=4.0)
    assert short.stop_reason == "no_frontiers" and short.coverage_free < 0.9, short.coverage_free
    circle = _run(world, "nearest", 4, perfect_slam=True)
    assert circle.completed and circle.coverage_free >= 0.99, circle.coverage_free
