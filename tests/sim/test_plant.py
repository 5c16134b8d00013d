"""The plant's costmap inputs: the obstacle layer keeps what the lidar saw; the clearing recovery."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from explorl.core.types import CellState
from explorl.cycle.executor import NavigationConfig
from explorl.sim.episode_config import EpisodeConfig
from explorl.sim.plant import Plant

from ..worlds import halls_and_corridor


def _drive(obstacle_layer: bool) -> Plant:
    world = halls_and_corridor()
    cfg = EpisodeConfig(world=world.name, selector="nearest", seed=0, perfect_slam=True)
    cfg = replace(cfg, navigation=replace(NavigationConfig(), obstacle_layer=obstacle_layer))
    plant = Plant(cfg, world)
    for _ in range(300):  # 30 s along +x: from the first hall into the corridor (~5.8 m)
        plant.step(0.2, 0.0)
    return plant


def test_the_obstacle_layer_keeps_hits_the_latest_scan_no_longer_has() -> None:
    plant = _drive(True)
    assert plant.layer is not None
    p = plant.pose
    reach = plant.config.sensors.lidar.max_range_m
    far = plant.layer.points_beyond(p.x, p.y, reach)
    # the first hall's walls, seen on the way, lie beyond the lidar's reach now
    assert len(far) > 20 and float(far[:, 0].min()) < p.x - reach
    latest = plant.lidar_xy
    assert float(np.hypot(latest[:, 0] - p.x, latest[:, 1] - p.y).max()) <= reach + 0.05
    assert len(plant.obstacles()) > len(latest)
    # the old behaviour: the costmap holds the latest scan only
    old = _drive(False)
    assert old.layer is None
    np.testing.assert_array_equal(old.obstacles(), old.lidar_xy)


def test_the_clearing_recovery_keeps_the_far_layer_and_takes_the_latest_scan_near() -> None:
    plant = _drive(True)
    assert plant.layer is not None
    plant.add_contact()
    p = plant.pose
    reach = plant.config.sensors.lidar.max_range_m
    grid = plant.slam.occupancy.to_gridmap()
    far_before = plant.layer.points_beyond(p.x, p.y, reach)
    expected = plant.clearing_obstacles()
    assert len(expected) == len(plant.lidar_xy) + len(plant.layer.points_beyond(p.x, p.y, reach, grid))
    plant.clear_costmaps()
    assert plant.contacts == []
    np.testing.assert_array_equal(plant.layer.points_beyond(p.x, p.y, reach), far_before)
    near = plant.layer.points()
    near = near[np.hypot(near[:, 0] - p.x, near[:, 1] - p.y) <= reach]
    ix, iy = plant.layer.geometry.world_to_cell(*plant.lidar_xy.T)
    jx, jy = plant.layer.geometry.world_to_cell(*near.T)
    assert set(zip(jx.tolist(), jy.tolist(), strict=True)) == set(zip(ix.tolist(), iy.tolist(), strict=True))


def test_a_mark_the_map_holds_free_is_taken_for_stale() -> None:
    """A mark stays where its scan's pose estimate put it; after a loop closure moved the map, one on a
    cell the corrected map holds free is left out of the costmap (a wall seen from a pose a metre off
    lay across a corridor and closed it). The latest scan counts in full."""
    plant = _drive(True)
    assert plant.layer is not None
    grid = plant.slam.occupancy.to_gridmap()
    free = np.argwhere(grid.data == CellState.FREE)
    iy, ix = free[len(free) // 2]
    x, y = grid.cell_to_world(ix, iy)
    plant.layer.update(float(x) + 0.01, float(y), np.array([[float(x), float(y)]]), np.array([True]))
    assert any(np.allclose(q, (x, y)) for q in plant.layer.points())
    assert not any(np.allclose(q, (x, y)) for q in plant.obstacles())
    kept = plant.layer.points(unless_free=grid)
    kx, ky = grid.world_to_cell(*kept.T)
    assert len(kept) and np.all(grid.data[ky, kx] != CellState.FREE)
    assert len(plant.obstacles()) == len(plant.lidar_xy) + len(kept)


def test_turns_in_place_are_counted_and_turns_while_driving_are_not() -> None:
    world = halls_and_corridor()
    plant = Plant(EpisodeConfig(world=world.name, selector="nearest", seed=0, perfect_slam=True), world)
    for _ in range(10):
        plant.step(0.0, 0.5)  # turning on the spot (w ramps up from 0: every step turns)
    assert plant.turn_in_place_steps == 10
    for _ in range(20):
        plant.step(0.0, 0.0)  # the turn ramps down, then the robot stands
    standing = plant.turn_in_place_steps
    r = plant.config.robot
    ramp = math.ceil(r.max_angular_speed_rps / (r.max_angular_accel_rps2 * plant.config.sim.dt_s)) - 1
    assert standing == 10 + ramp and ramp == 7 and plant.state.w == 0.0
    for _ in range(20):
        plant.step(0.2, 0.3)  # an arc: translating, not counted
    assert plant.turn_in_place_steps == standing
