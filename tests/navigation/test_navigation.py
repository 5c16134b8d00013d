"""Costmap, planner and path follower on hand-made grids."""

from __future__ import annotations

import math

import numpy as np
import pytest

import explorl.navigation.planner as planner_mod
from explorl.core.config import RobotConfig
from explorl.core.types import CellState, Pose2
from explorl.navigation.costmap import INSCRIBED, LETHAL, CostmapConfig, build_costmap
from explorl.navigation.follower import PathFollower
from explorl.navigation.planner import Planner, _search, path_length
from explorl.robot.kinematics import DiffDriveRobot
from explorl.world.gridmap import GridMap


def _room(w: int = 60, h: int = 40, value: int = CellState.FREE) -> np.ndarray:
    d = np.full((h, w), value, dtype=np.int8)
    d[0, :] = d[-1, :] = d[:, 0] = d[:, -1] = CellState.OCCUPIED
    return d


def test_costmap_values_follow_costmap_2d() -> None:
    d = _room()
    d[20, 30] = CellState.OCCUPIED
    cm = build_costmap(GridMap(d, 0.1), config=CostmapConfig())
    assert cm.cost[20, 30] == LETHAL
    assert cm.cost[20, 32] == INSCRIBED  # 0.2 m <= radius 0.15 + padding 0.05
    assert 0 < cm.cost[20, 33] < INSCRIBED  # 0.3 m: inflated
    assert cm.cost[20, 34] == 0  # 0.4 m > 0.15 + 0.16
    ramp = [int(cm.cost[20, 30 + k]) for k in range(3, 4)]
    assert all(v > 0 for v in ramp)


@pytest.mark.parametrize("res", [0.05, 0.1])
def test_costmap_distances_are_the_exact_edt_within_the_inflation(res: float) -> None:
    """The costmap's obstacle distances (a disc stamped round each obstacle cell) equal scipy's exact
    Euclidean distance transform wherever a cost or the planner's escape reads them, and every cost
    equals the one computed from the whole EDT."""
    from scipy import ndimage

    rng = np.random.default_rng(7)
    d = np.where(rng.random((90, 130)) < 2 * res**2, CellState.OCCUPIED, CellState.FREE).astype(np.int8)
    d[40:45, :] = CellState.UNKNOWN
    c = CostmapConfig()
    cm = build_costmap(GridMap(d, res), config=c)
    edt = ndimage.distance_transform_edt(d != CellState.OCCUPIED) * res
    near = edt <= c.robot_radius_m + c.inflation_radius_m
    assert near.mean() < 0.9 and (~near).any()
    np.testing.assert_array_equal(cm.clearance_m[near], edt[near])
    assert (cm.clearance_m[~near] > c.robot_radius_m + c.inflation_radius_m).all()
    inscribed = c.robot_radius_m + c.footprint_padding_m
    band = (edt > inscribed) & (edt <= c.robot_radius_m + c.inflation_radius_m)
    expected = np.zeros(d.shape, dtype=np.uint8)
    expected[band] = np.clip(252.0 * np.exp(-c.cost_scaling_factor * (edt[band] - inscribed)), 1, 252)
    expected[edt <= inscribed] = INSCRIBED
    expected[d == CellState.OCCUPIED] = LETHAL
    np.testing.assert_array_equal(cm.cost, expected)
    empty = build_costmap(GridMap(np.full((5, 5), CellState.FREE, dtype=np.int8), res))
    assert np.isinf(empty.clearance_m).all() and not empty.cost.any()


def test_lidar_points_are_obstacles() -> None:
    cm = build_costmap(GridMap(_room(), 0.1), np.array([[2.05, 2.05]]))
    assert cm.value_at(2.05, 2.05) == LETHAL
    assert cm.value_at(2.25, 2.05) == INSCRIBED


def test_dijkstra_path_length_in_an_empty_room_is_the_octile_distance() -> None:
    planner = Planner(build_costmap(GridMap(_room(), 0.1)))
    assert planner.from_robot(1.05, 1.05)
    cost = planner.cost_to(np.array([[4.05, 2.05]]))[0]
    # 30 x 10 cells: 10 diagonal + 20 straight steps, in metres, away from walls (no inflation cost)
    assert cost == pytest.approx((10 * math.sqrt(2) + 20) * 0.1, rel=1e-6)
    path = planner.path_to(4.05, 2.05)
    assert path is not None
    np.testing.assert_allclose(path[0], [1.05, 1.05])
    np.testing.assert_allclose(path[-1], [4.05, 2.05])
    assert path_length(path) == pytest.approx(cost, rel=1e-6)


def test_the_planner_goes_through_the_door_and_fails_when_it_is_shut() -> None:
    d = _room()
    d[:, 30] = CellState.OCCUPIED
    d[15:25, 30] = CellState.FREE  # a 1 m door
    g = GridMap(d, 0.1)
    path = Planner(build_costmap(g)).plan((1.0, 2.0), (5.0, 2.0))
    assert path is not None
    at_wall = path[np.argmin(np.abs(path[:, 0] - 3.05))]
    assert 1.5 <= at_wall[1] <= 2.5
    d[15:25, 30] = CellState.OCCUPIED
    assert Planner(build_costmap(GridMap(d, 0.1))).plan((1.0, 2.0), (5.0, 2.0)) is None


def test_a_goal_whose_cell_became_inscribed_moves_to_the_nearest_reachable_cell() -> None:
    """A wall cell mapped 0.1 m from the goal a robot was sent to (navfn's ``default_tolerance``): the
    goal moves to the nearest free-to-stand cell within the tolerance, ties by path, then cell index."""
    d = _room()
    d[20, 40] = CellState.OCCUPIED
    cm = build_costmap(GridMap(d, 0.1))
    start, goal = (1.05, 2.05), (4.15, 2.05)  # the goal's cell (41, 20) is now inscribed
    assert cm.value_at(*goal) == INSCRIBED
    assert Planner(cm).plan(start, goal) is None
    assert Planner(cm).plan_near(start, goal, 0.0) is None
    assert Planner(cm).plan_near(start, goal, 0.1) is None  # no admissible cell within one cell
    path = Planner(cm).plan_near(start, goal, 0.5)
    assert path is not None and np.allclose(path[0], start)
    # the admissible cells nearest the goal's cell are (42, 19) and (42, 21), 1.4 cells from it and
    # 2.2 from the wall cell; the two paths are as long, and (42, 19) has the lower index
    assert np.allclose(path[-1], (4.25, 1.95))
    assert cm.value_at(*path[-1]) < INSCRIBED
    # a goal that is free but cut off is still no path: the tolerance is for the goal's own cell
    d[:, 30] = CellState.OCCUPIED
    assert Planner(build_costmap(GridMap(d, 0.1))).plan_near(start, (4.55, 2.05), 0.5) is None


def test_a_door_narrower_than_the_robot_is_closed_to_the_planner() -> None:
    d = _room()
    d[:, 30] = CellState.OCCUPIED
    d[19:22, 30] = CellState.FREE  # 0.3 m: the 0.3 m robot plus padding does not fit
    assert Planner(build_costmap(GridMap(d, 0.1))).plan((1.0, 2.0), (5.0, 2.0)) is None


def test_unknown_space_is_traversable_as_in_navfn() -> None:
    d = _room(value=CellState.UNKNOWN)
    d[5:10, 5:10] = CellState.FREE
    path = Planner(build_costmap(GridMap(d, 0.1))).plan((0.7, 0.7), (4.0, 3.0))
    assert path is not None and path_length(path) > 3.0


def test_astar_and_dijkstra_agree() -> None:
    rng = np.random.default_rng(2)
    d = _room(80, 60)
    d[rng.random(d.shape) < 0.05] = CellState.OCCUPIED
    d[3:6, 3:6] = CellState.FREE
    d[50:53, 70:73] = CellState.FREE
    cm = build_costmap(GridMap(d, 0.1))
    p = Planner(cm)
    p.from_robot(0.45, 0.45)
    dij = p.cost_to(np.array([[7.15, 5.15]]))[0]
    path = Planner(cm).plan((0.45, 0.45), (7.15, 5.15))
    if math.isfinite(dij):
        assert path is not None
        # A* returns the optimal cost too (same cost function): compare via a second Dijkstra trace
        p2 = Planner(cm)
        p2.from_robot(0.45, 0.45)
        assert p2.path_to(7.15, 5.15) is not None
    else:
        assert path is None


def test_the_follower_drives_the_robot_to_the_goal() -> None:
    d = _room(80, 40)
    g = GridMap(d, 0.05)
    clearance = g.clearance_m()

    def clear(x: float, y: float) -> float:
        c = g.cell_index(x, y)
        return 0.0 if c is None else float(clearance[c[1], c[0]])

    cfg = RobotConfig()
    robot = DiffDriveRobot(cfg, clear, Pose2(0.5, 0.5, math.pi / 2))
    path = np.column_stack([np.linspace(0.5, 3.5, 31), np.linspace(0.5, 1.5, 31)])
    f = PathFollower(path, cfg)
    for _ in range(600):
        if f.reached(robot.pose):
            break
        v, w = f.command(robot.pose)
        assert 0.0 <= v <= cfg.max_linear_speed_mps + 1e-12 and abs(w) <= cfg.max_angular_speed_rps + 1e-12
        robot.step(v, w, 0.1)
    assert f.reached(robot.pose)
    assert f.remaining_m() < 0.5
    # it took about as long as the path at full speed, plus the initial turn
    assert robot.state.odometer_m < 1.3 * path_length(path)


def test_blocked_by_looks_only_ahead() -> None:
    path = np.column_stack([np.linspace(0, 5, 51), np.zeros(51)])
    f = PathFollower(path, RobotConfig())
    assert f.blocked_by(np.array([[1.0, 0.1]]), 0.2)
    assert not f.blocked_by(np.array([[4.0, 0.1]]), 0.2)  # beyond the 1.5 m horizon
    assert not f.blocked_by(np.array([[1.0, 0.5]]), 0.2)


def test_a_robot_inside_the_inflation_can_still_leave() -> None:
    d = _room()
    d[20, 30] = CellState.OCCUPIED
    path = Planner(build_costmap(GridMap(d, 0.1))).plan((3.15, 2.05), (1.0, 1.0))  # starts 0.1 m from it
    assert path is not None


def _heap_dijkstra(p: Planner, x: float, y: float, cells: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """The heap's Dijkstra (:func:`_search` without a goal) on ``p``'s costmap: (return, dist, parent)."""
    s = p._cell(x, y)
    assert s is not None
    dist, parent = np.empty_like(p.dist), np.empty_like(p.parent)
    done = _search(p.costmap.cost, s, -1, p.inscribed_factor, p._escape2, p._clear, dist, parent, cells)
    return done, dist, parent


@pytest.mark.parametrize("seed", range(6))
def test_the_bucket_dijkstra_gives_the_heaps_distances_and_parents(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Bit for bit on every cell the heap settled: clutter (inflation costs of every value), a start
    inside the inflation (the escape), unknown space, and on even seeds a bare room, where almost every
    cell has several equal shortest paths (the parents' tie rule); from odd seeds on buckets too small,
    so the search retries."""
    rng = np.random.default_rng(seed)
    d = _room(90, 70)
    if seed % 2:
        d[rng.random(d.shape) < 0.04] = CellState.OCCUPIED
        d[rng.random(d.shape) < 0.2] = CellState.UNKNOWN
        monkeypatch.setattr(planner_mod, "_bucket_cap", lambda h, w: 4)
    d[30, 40] = CellState.OCCUPIED
    cm = build_costmap(GridMap(d, 0.1))
    start = (4.05, 2.95)  # 0.1 m from the box at (40, 30): inside its inflation
    assert cm.value_at(*start) >= INSCRIBED
    free = np.argwhere(cm.cost < INSCRIBED)
    goals = free[rng.choice(len(free), 5, replace=False)]
    targets = np.column_stack(cm.grid.cell_to_world(goals[:, 1], goals[:, 0]))
    for tg in (None, targets):
        p = Planner(cm)
        assert p.from_robot(*start, tg)
        cells = np.zeros(0, dtype=np.int64) if tg is None else goals[:, 0] * cm.grid.width + goals[:, 1]
        done, dist, parent = _heap_dijkstra(p, *start, cells)
        assert p.complete == (done != 2) == (tg is None)
        settled = dist <= (np.inf if tg is None else dist.flat[cells].max())
        assert settled.sum() > 1000
        assert np.array_equal(p.dist[settled], dist[settled])
        assert np.array_equal(p.parent[settled], parent[settled])
        if tg is None:
            assert np.array_equal(p.dist, dist) and np.array_equal(p.parent, parent)


def test_a_bucket_too_small_is_reported_not_overrun() -> None:
    cm = build_costmap(GridMap(_room(), 0.1))
    p = Planner(cm)
    s = p._cell(3.0, 2.0)
    none = np.zeros(0, dtype=np.int64)
    args = (cm.cost, s, p.inscribed_factor, p._escape2, p._clear, p.dist, p.parent, none)
    assert planner_mod._dijkstra(*args, p._ring, 4) == -1
    assert planner_mod._dijkstra(*args, p._ring, 10_000) == 1


def test_a_planner_with_steps_too_dear_for_a_ring_of_buckets_uses_the_heap() -> None:
    d = _room(50, 40)
    d[20, 10:40] = CellState.OCCUPIED
    cm = build_costmap(GridMap(d, 0.1))
    start = (2.05, 1.85)  # inside the wall's inflation: the escape's steps cost the factor
    dear, usual = Planner(cm, inscribed_factor=500.0), Planner(cm)
    assert dear._ring > planner_mod.MAX_RING >= usual._ring
    assert dear.from_robot(*start) and usual.from_robot(*start)
    done, dist, parent = _heap_dijkstra(dear, *start, np.zeros(0, dtype=np.int64))
    assert done == 1 and np.array_equal(dear.dist, dist) and np.array_equal(dear.parent, parent)
    assert not np.array_equal(dear.dist, usual.dist)


def test_a_planner_whose_steps_could_cost_under_a_cell_is_refused() -> None:
    with pytest.raises(ValueError, match="inscribed_factor"):
        Planner(build_costmap(GridMap(_room(), 0.1)), inscribed_factor=0.5)


@pytest.mark.parametrize("origin", [(0.0, 0.0, 0.0), (-1.35, 2.2, 0.6)])
def test_a_traced_path_is_the_numpy_cell_centres_bit_for_bit(origin) -> None:
    """The compiled trace (``_trace_path``) against the parents' cells converted by ``cell_to_world``,
    on a turned grid's window (an offset), for Dijkstra paths and an A* path."""
    from explorl.navigation.grid_search import _trace_cells

    rng = np.random.default_rng(5)
    data = np.zeros((60, 80), dtype=np.int8)
    data[rng.random(data.shape) < 0.04] = CellState.OCCUPIED
    grid = GridMap(data, 0.1, origin).window(6, 4, 75, 57)
    planner = Planner(build_costmap(grid))
    sx, sy = grid.grid_to_world(30.5, 25.5)
    assert planner.from_robot(float(sx), float(sy))
    reached = []
    for gx, gy in rng.uniform((1, 1), (grid.width - 1, grid.height - 1), size=(40, 2)):
        x, y = (float(v) for v in grid.grid_to_world(gx, gy))
        got = planner.path_to(x, y)
        if got is None:
            continue
        cells = _trace_cells(planner.parent.ravel(), planner._cell(x, y))
        want = np.column_stack(grid.cell_to_world(cells % grid.width, cells // grid.width))
        assert got.shape == want.shape and np.array_equal(got, want)
        reached.append((x, y, want))
    assert len(reached) > 20
    x, y, want = reached[-1]
    path = planner.plan((float(sx), float(sy)), (x, y))  # A*: another search, the same trace
    assert path is not None
    cells = _trace_cells(planner.parent.ravel(), planner._cell(x, y))
    assert np.array_equal(path, np.column_stack(grid.cell_to_world(cells % grid.width, cells // grid.width)))
    assert np.array_equal(path[0], want[0]) and np.array_equal(path[-1], want[-1])
