"""The bridge's pure parts, without ROS: message conversion and the explorer's policy against the
simulated robot the ROS simulator node wraps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from explorl.core.errors import ConfigError
from explorl.core.types import CellState, Pose2
from explorl.ros.convert import (
    BadMessage,
    exploration_markers,
    grid_from_fields,
    grid_to_fields,
    pose_from_parts,
    quaternion_to_yaw,
    scan_beams,
    scan_points,
    scan_to_fields,
    yaw_to_quaternion,
)
from explorl.ros.explorer import ExploreParams, Explorer, ScanObstacles
from explorl.sim.episode_config import EpisodeConfig
from explorl.sim.sim_robot import SimRobot
from explorl.world.gridmap import GridMap

from ..worlds import two_rooms


def test_quaternions_round_trip_and_bad_ones_are_refused() -> None:
    for yaw in np.linspace(-3.1, 3.1, 13):
        assert quaternion_to_yaw(*yaw_to_quaternion(float(yaw))) == pytest.approx(yaw)
    assert quaternion_to_yaw(0, 0, 2 * math.sin(0.3), 2 * math.cos(0.3)) == pytest.approx(0.6)  # unnormalised
    with pytest.raises(BadMessage, match="zero quaternion"):
        quaternion_to_yaw(0, 0, 0, 0)
    with pytest.raises(BadMessage, match="tf: position not finite"):
        pose_from_parts(math.nan, 0.0, 0, 0, 0, 1, what="tf")
    with pytest.raises(BadMessage, match="odom: orientation: not finite"):
        pose_from_parts(0.0, 0.0, 0, 0, math.nan, 1, what="odom")


def test_occupancy_grid_fields_round_trip_and_validation() -> None:
    data = np.full((3, 4), CellState.UNKNOWN, np.int8)
    data[0, 1] = CellState.FREE
    data[2, 3] = CellState.OCCUPIED
    grid = GridMap(data, 0.05, (1.0, -2.0, 0.0))
    f = grid_to_fields(grid)
    assert (f.width, f.height) == (4, 3)
    assert f.data[1] == 0 and f.data[2 * 4 + 3] == 100  # row-major from the origin
    back = grid_from_fields(f.width, f.height, f.resolution, f.origin, f.data.tolist())
    np.testing.assert_array_equal(back.data, grid.data)
    assert back.origin == grid.origin
    # map_server probabilities: >= 50 occupied, other known values free
    g = grid_from_fields(3, 1, 0.1, Pose2(0, 0, 0), [30, 50, -1])
    assert g.data.tolist() == [[0, 100, -1]]
    assert grid_from_fields(2, 1, 0.1, Pose2(0, 0, 0), bytes([0, 100])).data.tolist() == [[0, 100]]
    with pytest.raises(BadMessage, match=r"map: 5 cells for a 2 x 3 grid \(6 expected\)"):
        grid_from_fields(2, 3, 0.1, Pose2(0, 0, 0), [0] * 5)
    with pytest.raises(BadMessage, match="resolution"):
        grid_from_fields(2, 1, 0.0, Pose2(0, 0, 0), [0, 0])
    with pytest.raises(BadMessage, match=r"outside -1\.\.100"):
        grid_from_fields(2, 1, 0.1, Pose2(0, 0, 0), [0, 101])
    with pytest.raises(BadMessage, match="empty"):
        grid_from_fields(0, 1, 0.1, Pose2(0, 0, 0), [])


def test_scan_fields_and_markers() -> None:
    robot = SimRobot(EpisodeConfig(world="two_rooms", perfect_slam=True), world=two_rooms())
    scan = robot.scan()
    f = scan_to_fields(scan)
    assert len(f.ranges) == len(scan.angles) == 360
    assert f.angle_increment == pytest.approx(2 * math.pi / 360)
    assert np.all(np.isinf(f.ranges[~scan.hit])) and np.all(np.isfinite(f.ranges[scan.hit]))
    ms = exploration_markers(np.zeros((5, 2)), np.ones((2, 2)), np.array([1.0, 1.0]), [np.zeros((3, 3))])
    assert [m.ns for m in ms] == ["frontiers", "centroids", "goal", "hallucinated"]
    assert ms[0].points.shape == (5, 2) and ms[2].points.shape == (1, 2) and ms[3].kind == "line"


def test_scan_points_are_the_returns_in_the_map_frame() -> None:
    pose = Pose2(1.0, 2.0, math.pi / 2)
    r = [1.0, math.inf, math.nan, 0.05, 2.0]  # no return, NaN and below range_min are dropped
    pts = scan_points(0.0, math.pi / 2, 0.12, 8.0, r, pose)
    np.testing.assert_allclose(pts, [[1.0, 3.0], [1.0, 4.0]], atol=1e-9)
    # a simulated scan lands where the plant's own lidar layer puts it
    robot = SimRobot(EpisodeConfig(world="two_rooms", perfect_slam=True), world=two_rooms())
    for _ in range(10):
        robot.step()
    scan, p = robot.scan(), robot.map_pose
    f = scan_to_fields(scan)
    got = scan_points(f.angle_min, f.angle_increment, f.range_min, f.range_max, f.ranges, p)
    a = p.yaw + scan.angles[scan.hit]
    want = np.column_stack([p.x + scan.ranges[scan.hit] * np.cos(a), p.y + scan.ranges[scan.hit] * np.sin(a)])
    np.testing.assert_allclose(got, want, atol=1e-4)
    with pytest.raises(BadMessage, match="scan"):
        scan_points(math.nan, 0.1, 0.1, 8.0, r, pose)


def test_scan_beams_end_at_the_range_limit_and_the_node_layer_is_the_plants() -> None:
    pose = Pose2(1.0, 2.0, math.pi / 2)
    r = [1.0, math.inf, math.nan, 0.05, 2.0, 9.0]  # NaN and below range_min dropped; inf, 9 > 8: no return
    ends, hit = scan_beams(0.0, math.pi / 2, 0.12, 8.0, r, pose)
    np.testing.assert_allclose(ends, [[1.0, 3.0], [-7.0, 2.0], [1.0, 4.0], [-7.0, 2.0]], atol=1e-9)
    assert hit.tolist() == [True, False, True, False]
    with pytest.raises(BadMessage, match="range_max"):
        scan_beams(0.0, 0.1, 0.1, math.inf, r, pose)
    # the node's layer, fed the simulated robot's scans as LaserScan fields, holds the plant's cells
    robot = SimRobot(EpisodeConfig(world="two_rooms", perfect_slam=True), world=two_rooms())
    node, latest = ScanObstacles(), ScanObstacles(keep=False)
    seen = None
    for _ in range(120):
        robot.plant.step(0.1, 0.25)
        scan = robot.plant.last_scan
        if scan is not None and scan is not seen:
            seen = scan
            f = scan_to_fields(scan)
            fields = (f.angle_min, f.angle_increment, f.range_min, f.range_max, f.ranges)
            node.add(robot.occupancy(), robot.map_pose, fields, robot.t)
            latest.add(robot.occupancy(), robot.map_pose, fields, robot.t)
    layer = robot.plant.layer
    assert layer is not None and node.layer is not None
    mine = np.column_stack(layer.geometry.world_to_cell(*layer.points().T))
    theirs = np.column_stack(node.layer.geometry.world_to_cell(*node.layer.points().T))
    assert len(mine) > 50 and abs(len(mine) - len(theirs)) <= 0.05 * len(mine)
    for a, b in ((mine, theirs), (theirs, mine)):  # float32 ranges: a cell apart at most
        gap = np.abs(a[:, None, :] - b[None, :, :]).max(axis=2).min(axis=1)
        assert gap.max() <= 1
    got = latest.points(robot.occupancy(), fresh=True)  # without keep: the latest scan's returns
    assert got is not None and latest.points(robot.occupancy(), fresh=False) is None
    np.testing.assert_array_equal(got, latest.latest)
    both = node.points(robot.occupancy(), fresh=True)  # with keep: those and the layer's marks
    assert both is not None and len(both) > len(got)
    cells = {tuple(c) for c in np.column_stack(node.layer.geometry.world_to_cell(*got.T)).tolist()}
    assert cells <= {tuple(c) for c in theirs.tolist()}


def test_params_from_the_parameter_server_are_checked() -> None:
    p = ExploreParams.from_mapping(
        {"selector": "explore_lite", "goal_timeout_s": "30", "stop_after_empty": 2}
    )
    assert p.selector == "explore_lite" and p.goal_timeout_s == 30.0 and p.stop_after_empty == 2
    with pytest.raises(ConfigError, match="unknown parameter"):
        ExploreParams.from_mapping({"selektor": "x"})
    with pytest.raises(ConfigError, match="goal_timeout_s: expected float"):
        ExploreParams.from_mapping({"goal_timeout_s": "soon"})
    with pytest.raises(ConfigError, match="pose_source"):
        ExploreParams(pose_source="gps")
    with pytest.raises(ConfigError, match="empty_turn_rad: must be >= 0 and below pi"):
        ExploreParams(empty_turn_rad=4.0)
    with pytest.raises(ConfigError, match="empty_turn_rad"):
        ExploreParams(empty_turn_rad=float("nan"))


def _drive(robot: SimRobot, explorer: Explorer, budget_s: float) -> None:
    while robot.t < budget_s and not explorer.finished:
        f = scan_to_fields(robot.scan())
        p = robot.map_pose
        lidar = scan_points(f.angle_min, f.angle_increment, f.range_min, f.range_max, f.ranges, p)
        d = explorer.decide(robot.occupancy(), p, robot.t, lidar)
        if d is None:
            for _ in range(20):
                robot.step()
            continue
        robot.set_goal(float(d.goal[0]), float(d.goal[1]), d.look_yaw(p))
        while robot.goal_state == "active" and robot.t < budget_s:
            robot.step()
        explorer.outcome("reached" if robot.goal_state == "reached" else "aborted", robot.map_pose)


@pytest.mark.parametrize("selector", ["nearest", "learned"])
def test_explorer_explores_the_simulated_robot_world_and_retries_aborts(selector: str) -> None:
    robot = SimRobot(EpisodeConfig(world="two_rooms", perfect_slam=True), world=two_rooms(), abort_goals=2)
    for _ in range(40):  # the SLAM starts mapping while the robot looks around
        robot.step()
    explorer = Explorer(ExploreParams(selector=selector))
    assert explorer.selector.name == selector
    _drive(robot, explorer, 600.0)
    s = explorer.stats
    assert s.finished and s.stop_reason in ("no_frontiers", "frontiers_exhausted")
    assert s.aborted >= 2 and s.retries >= 2  # the first two goals aborted where they were sent
    assert s.reached >= 2
    known = np.count_nonzero(robot.occupancy().data != CellState.UNKNOWN) * 0.01
    assert known > 0.8 * two_rooms().truth.free_area_m2()
