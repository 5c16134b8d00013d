"""The decision's work on a window of the map around its known part gives what the whole map gives.

Issue 16's "make the cost local": the costmap, the Dijkstra from the robot, the frontiers, the gains and
the replans run on :func:`known_window`; the occupancy grid reclassifies only what scans touched; the
coverage meter reads only the known box; the truth's clearance and the meter's references are built in
blocks. Each is checked here against the whole-map computation it replaces.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

import explorl.cycle.executor as executor_mod
import explorl.cycle.policy as policy_mod
import explorl.navigation.planner as planner_mod
import explorl.sim.coverage as coverage_mod
from explorl.core.config import OccupancyConfig
from explorl.core.types import CellState, Pose2
from explorl.decision.candidates import FrontierConfig, find_candidates
from explorl.navigation.costmap import CostmapConfig, build_costmap, window_margin_m
from explorl.navigation.planner import Planner
from explorl.sim.coverage import CoverageMeter, _Cells
from explorl.sim.episode import EpisodeConfig, EpisodeResult, run_episode
from explorl.slam.metrics import map_accuracy, truth_on_grid
from explorl.slam.occupancy import OccupancyGrid
from explorl.world.gridmap import GridMap, distance_below, known_window
from explorl.world.world import CLEARANCE_CAP_M, flood_fill

from ..worlds import two_rooms


def _partly_known_map(seed: int = 0) -> GridMap:
    """A 20 m x 16 m map, unknown but for a 6 m x 5 m explored patch with walls, boxes and an opening,
    off centre (so the window is much smaller than the map)."""
    rng = np.random.default_rng(seed)
    data = np.full((160, 200), CellState.UNKNOWN, dtype=np.int8)
    patch = np.zeros((50, 60), dtype=np.int8)
    patch[0, :] = patch[-1, :] = CellState.OCCUPIED
    patch[:, 0] = CellState.OCCUPIED
    patch[20:30, 0] = CellState.FREE  # an opening onto the unknown
    for _ in range(6):
        y, x = rng.integers(5, 45), rng.integers(5, 55)
        patch[y : y + 3, x : x + 4] = CellState.OCCUPIED
    patch[:, 45:] = CellState.UNKNOWN  # the patch's right part is not seen yet
    data[30:80, 20:80] = patch
    return GridMap(data, 0.1, (-3.0, -4.0, 0.0))


def test_a_window_converts_coordinates_bitwise_as_its_map() -> None:
    g = _partly_known_map()
    win = g.window(13, 21, 101, 97)
    ix, iy = np.meshgrid(np.arange(win.width), np.arange(win.height))
    wx, wy = win.cell_to_world(ix, iy)
    fx, fy = g.cell_to_world(ix + 13, iy + 21)
    assert np.array_equal(wx, fx) and np.array_equal(wy, fy)
    cx, cy = win.world_to_cell(fx, fy)
    assert np.array_equal(cx, ix) and np.array_equal(cy, iy)
    assert np.array_equal(win.data, g.data[21:97, 13:101])
    assert win.cell_index(float(fx[5, 7]), float(fy[5, 7])) == (7, 5)
    x0, _, _, y1 = g.bounds()
    assert win.bounds()[0] > x0 and win.bounds()[3] < y1


def test_known_window_holds_the_known_cells_the_points_and_the_margin() -> None:
    g = _partly_known_map()
    assert g.known_bounds() == (20, 30, 65, 80)
    robot = np.array([[5.0, 7.0]])  # off the known patch: the window must still hold it
    win = known_window(g, 1.0, robot)
    assert win.offset == (20 - 12, 30 - 12)  # a 1 m margin plus two cells of slack
    assert win.cell_index(5.0, 7.0) is not None
    known = np.count_nonzero(g.data != CellState.UNKNOWN)
    assert np.count_nonzero(win.data != CellState.UNKNOWN) == known
    assert win.height * win.width < 0.35 * g.height * g.width


def _decide(grid: GridMap, pose: Pose2, obstacles: np.ndarray) -> tuple[np.ndarray, list, Planner]:
    costmap = build_costmap(grid, obstacles, CostmapConfig())
    planner = Planner(costmap)
    assert planner.from_robot(pose.x, pose.y)
    cset = find_candidates(grid, pose, costmap, planner, "components", FrontierConfig())
    return costmap.cost, cset.candidates, planner


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_candidates_paths_and_costs_on_the_window_equal_the_whole_maps(seed: int) -> None:
    g = _partly_known_map(seed)
    pose = Pose2(-0.5, 1.0, 0.0)
    lidar = np.array([[-0.2, 0.1], [0.3, 1.9]])
    f = FrontierConfig()
    win = known_window(g, window_margin_m(CostmapConfig(), max(f.gain_radius_m, f.novelty_radius_m)),
                       np.vstack([[pose.x, pose.y], lidar]))  # fmt: skip
    assert win is not g
    full_cost, full, full_planner = _decide(g, pose, lidar)
    win_cost, part, win_planner = _decide(win, pose, lidar)
    ox, oy = win.offset
    assert np.array_equal(win_cost, full_cost[oy : oy + win.height, ox : ox + win.width])
    assert len(full) == len(part) > 0
    for a, b in zip(full, part, strict=True):
        assert np.array_equal(a.centroid, b.centroid) and np.array_equal(a.goal, b.goal)
        assert a.gain == b.gain and a.novelty == b.novelty and a.size == b.size
        assert np.array_equal(a.path, b.path) and a.path_length == b.path_length
    # every cell's distance inside the window is the whole map's (no path gains by leaving it)
    inside = full_planner.dist[oy : oy + win.height, ox : ox + win.width]
    assert np.array_equal(win_planner.dist, inside)
    # and A* replans agree too
    goal = (float(full[-1].goal[0]), float(full[-1].goal[1]))
    p_full = Planner(build_costmap(g, lidar)).plan((pose.x, pose.y), goal)
    p_win = Planner(build_costmap(win, lidar)).plan((pose.x, pose.y), goal)
    assert p_full is not None and p_win is not None and np.array_equal(p_full, p_win)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_dijkstra_that_stops_at_the_goals_gives_the_same_candidates(seed: int) -> None:
    g = _partly_known_map(seed)
    pose = Pose2(-0.5, 1.0, 0.0)
    lidar = np.array([[-0.2, 0.1], [0.3, 1.9]])
    _, full, full_planner = _decide(g, pose, lidar)
    costmap = build_costmap(g, lidar, CostmapConfig())
    planner = Planner(costmap)
    part = find_candidates(g, pose, costmap, planner, "components", FrontierConfig(), search=True).candidates
    assert len(full) == len(part) > 0
    for a, b in zip(full, part, strict=True):
        assert np.array_equal(a.goal, b.goal) and np.array_equal(a.path, b.path)
        assert a.path_length == b.path_length and a.gain == b.gain
    # it did stop early: the unknown beyond the farthest goal was left out, and what it settled is exact
    assert not planner.complete
    settled = np.isfinite(planner.dist)
    assert np.count_nonzero(settled) < 0.8 * np.count_nonzero(np.isfinite(full_planner.dist))
    far = max(c.path_length for c in part) / g.resolution
    nearer = full_planner.dist < far
    assert np.array_equal(planner.dist[nearer], full_planner.dist[nearer])


def test_a_dijkstra_to_an_unreachable_goal_runs_to_the_end() -> None:
    g = _partly_known_map()
    costmap = build_costmap(g, None, CostmapConfig())
    whole, part = Planner(costmap), Planner(costmap)
    assert whole.from_robot(-0.5, 1.0)
    iy, ix = np.nonzero(g.data == CellState.OCCUPIED)  # a wall cell: lethal, never reached
    walled = np.column_stack(g.cell_to_world(ix[:1], iy[:1]))
    assert costmap.value_at(*walled[0]) >= 254
    assert part.from_robot(-0.5, 1.0, np.vstack([[[0.0, 1.0]], walled]))
    assert part.complete and np.array_equal(part.dist, whole.dist)


def test_the_reach_share_after_a_search_that_stopped_is_the_whole_searchs() -> None:
    g = _partly_known_map()
    pose = Pose2(-0.5, 1.0, 0.0)
    costmap = build_costmap(g, None, CostmapConfig())
    stopped = Planner(costmap)
    find_candidates(g, pose, costmap, stopped, "components", FrontierConfig(), search=True)
    assert not stopped.complete
    whole = Planner(costmap)
    assert whole.from_robot(pose.x, pose.y)
    free = g.data == CellState.FREE
    expected = np.count_nonzero(np.isfinite(whole.dist) & free) / np.count_nonzero(free)
    assert 0.0 < expected < 1.0  # boxes and walls cut some free cells off
    assert policy_mod.reach_share(g, stopped, pose) == pytest.approx(expected, abs=0.0)
    # the policy keeps neither the window's map nor the planner between decisions
    policy = policy_mod.ExplorationPolicy(policy_mod.PolicyConfig(), clustering="components")
    policy.candidates(g, pose)
    assert policy._search is None and policy.reach_fraction is None  # not boxed in: not needed


def _assert_same_episode(x: EpisodeResult, y: EpisodeResult) -> None:
    """The same decisions, time, coverage, path and true trajectory."""
    a, b = x.metrics, y.metrics
    assert a.decisions == b.decisions > 3
    assert (a.exploration_time, a.coverage_free, a.path_length) == (
        b.exploration_time,
        b.coverage_free,
        b.path_length,
    )
    assert np.array_equal(x.true_trajectory, y.true_trajectory)


def test_an_episode_on_windows_equals_the_episode_on_the_whole_map(monkeypatch: pytest.MonkeyPatch) -> None:
    world = two_rooms()
    cfg = EpisodeConfig(world="two_rooms", budget_s=120.0, candidates="components")
    cut = []

    def counted(grid: GridMap, margin_m: float, points: np.ndarray | None = None) -> GridMap:
        win = known_window(grid, margin_m, points)
        cut.append(win.data.size / grid.data.size)
        return win

    monkeypatch.setattr(policy_mod, "known_window", counted)
    monkeypatch.setattr(executor_mod, "known_window", counted)
    windowed = run_episode(cfg, world=world)
    assert min(cut) < 0.6  # the decisions did run on windows
    whole = lambda grid, margin_m, points=None: grid  # noqa: E731
    monkeypatch.setattr(policy_mod, "known_window", whole)
    monkeypatch.setattr(executor_mod, "known_window", whole)
    _assert_same_episode(windowed, run_episode(cfg, world=two_rooms()))


def _classify_all(occ: OccupancyGrid) -> np.ndarray:
    c = occ.config
    out = np.full(occ.logodds.shape, CellState.UNKNOWN, dtype=np.int8)
    out[occ.logodds > c.occupied_above] = CellState.OCCUPIED
    out[occ.logodds < c.free_below] = CellState.FREE
    return out


def test_the_occupancy_grid_reclassifies_only_what_changed_and_knows_its_box() -> None:
    rng = np.random.default_rng(3)
    occ = OccupancyGrid((-20.0, -20.0, 20.0, 20.0), OccupancyConfig())
    angles = np.linspace(-0.8, 0.8, 64)
    maps = []
    for k in range(12):
        if k == 7:
            occ.reset()  # a rebuild: the map starts again from fewer scans
        pose = np.array([[rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-3, 3)]])
        ranges = rng.uniform(0.5, 4.0, (1, 64))
        occ.integrate(pose, angles, ranges, rng.random((1, 64)) < 0.7)
        g = occ.to_gridmap()
        maps.append(g)
        assert np.array_equal(g.data, _classify_all(occ))
        known = g.data != CellState.UNKNOWN
        x0, y0, x1, y1 = occ.known_box
        assert not known[:y0].any() and not known[y1:].any()
        assert not known[:, :x0].any() and not known[:, x1:].any()
        assert occ.known_area_m2() == pytest.approx(np.count_nonzero(known) * 0.01)
        assert g.known_bounds() is not None
    # a map handed out earlier keeps its cells
    assert not np.array_equal(maps[3].data, maps[-1].data)


def test_the_occupancy_map_is_updated_in_place_only_when_nobody_holds_it() -> None:
    rng = np.random.default_rng(4)
    occ = OccupancyGrid((-10.0, -10.0, 10.0, 10.0), OccupancyConfig())
    angles = np.linspace(-0.8, 0.8, 64)

    def scan() -> None:
        pose = np.array([[rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3)]])
        occ.integrate(pose, angles, rng.uniform(0.5, 4.0, (1, 64)), rng.random((1, 64)) < 0.7)

    scan()
    buf = occ.to_gridmap().data.ctypes.data  # dropped at once
    scan()
    g = occ.to_gridmap()
    assert g.data.ctypes.data == buf  # nobody held the last map: its cells were reclassified in place
    assert np.array_equal(g.data, _classify_all(occ))
    kept = g.data.copy()
    view = g.data[:, :120]  # a view of the cells (not the map) holds them too
    del g
    scan()
    g2 = occ.to_gridmap()
    assert g2.data.ctypes.data != buf and np.array_equal(g2.data, _classify_all(occ))
    assert np.array_equal(view, kept[:, :120])  # the held cells are as they were
    assert not np.array_equal(g2.data, kept)
    held = g2  # and so does the map itself
    scan()
    assert occ.to_gridmap().data.ctypes.data != held.data.ctypes.data


def test_the_coverage_meter_counts_as_a_whole_map_count() -> None:
    world = two_rooms()
    res = run_episode(EpisodeConfig(world="two_rooms", budget_s=40.0), world=world)
    grid = res.grid
    meter = CoverageMeter(world, GridMap.filled(grid.width, grid.height, grid.resolution, grid.origin))
    # brute force: every reference cell of the whole map
    free_ref, known_ref = meter._free_ref, meter._known_ref
    data = grid.data
    free = np.count_nonzero(data[free_ref.iy, free_ref.ix] == CellState.FREE) / meter.n_reference
    known = known_ref.weight[data[known_ref.iy, known_ref.ix] != CellState.UNKNOWN].sum() / meter.n_reachable
    got = meter.measure(grid)
    assert got == (free, known)
    assert 0.2 < got[0] < 1.0
    # the references are those of the per-truth-cell construction
    reach = world.reachable_free(0.0)
    assert known_ref.weight.sum() <= np.count_nonzero(reach) == meter.n_reachable


def test_the_meter_in_a_fitted_frame_scores_a_turned_but_complete_map_as_complete() -> None:
    """The truth drawn in a map frame turned 5 degrees about the start (a whole SLAM map whose heading
    is off) reads well short of complete by the start pose, the rule, and complete with the meter's
    frame put where the map's frame is."""
    from explorl.slam.metrics import truth_on_grid

    world = two_rooms()
    grid = run_episode(EpisodeConfig(world="two_rooms", budget_s=5.0), world=world).grid
    turned = world.spawn.compose(Pose2(0.0, 0.0, math.radians(5.0)))
    drawn = GridMap(truth_on_grid(world.truth, grid, turned), grid.resolution, grid.origin)
    by_start = CoverageMeter(world, grid).measure(drawn)[0]
    fitted = CoverageMeter(world, grid, frame=turned).measure(drawn)[0]
    assert fitted == 1.0
    assert by_start < 0.95
    assert CoverageMeter(world, grid, frame=world.spawn).measure(drawn)[0] == by_start


def test_distances_below_a_cap_are_the_whole_arrays() -> None:
    rng = np.random.default_rng(1)
    mask = ndimage.binary_dilation(rng.random((300, 170)) < 0.002, iterations=2) == 0
    full = ndimage.distance_transform_edt(mask) * 0.05
    capped = distance_below(mask, 0.05, 0.6, cells=4000)  # blocks of ~23 rows
    below = full < 0.6
    assert np.array_equal(capped[below], full[below])
    assert (capped[~below] == 0.6).all()
    assert np.array_equal(distance_below(mask, 0.05, 0.6, cells=4000, above=0.35), full > 0.35)


def test_the_clearance_tiles_are_the_whole_maps_below_the_cap() -> None:
    world = two_rooms()
    full = np.minimum(world.truth.clearance_m(), CLEARANCE_CAP_M)
    capped = world.truth.clearance_m(cap_m=0.3)
    assert np.array_equal(capped, np.minimum(world.truth.clearance_m(), 0.3))
    iy, ix = np.nonzero(np.ones_like(full, dtype=bool))
    pick = np.random.default_rng(0).choice(len(iy), 400, replace=False)
    x, y = world.truth.cell_to_world(ix[pick], iy[pick])
    got = np.array([world.clearance_at(float(a), float(b)) for a, b in zip(x, y, strict=True)])
    assert np.array_equal(got, full[iy[pick], ix[pick]])


@pytest.mark.parametrize("density", [0.3, 0.45, 0.6])
def test_the_flood_fill_is_ndimage_labels_component(density: float) -> None:
    rng = np.random.default_rng(int(density * 100))
    ok = rng.random((120, 230)) > density
    ys, xs = np.nonzero(ok)
    labels, _ = ndimage.label(ok)
    for k in range(0, len(ys), len(ys) // 7):
        assert np.array_equal(flood_fill(ok, int(xs[k]), int(ys[k])), labels == labels[ys[k], xs[k]])
    assert not flood_fill(ok, *np.argwhere(~ok)[0][::-1]).any()


def test_the_meters_row_updates_equal_a_full_count_through_scans_and_a_rebuild() -> None:
    from explorl.sim.slam_drive import slam_map_bounds

    world = two_rooms()
    occ = OccupancyGrid(slam_map_bounds(world, 1.0), OccupancyConfig())
    incremental = CoverageMeter(world, occ.to_gridmap())
    rng = np.random.default_rng(5)
    angles = np.linspace(-0.8, 0.8, 96)
    last: int | None = None
    partial = 0
    for k in range(40):
        if k == 25:
            occ.reset()
        pose = np.array([[rng.uniform(-0.5, 6.5), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)]])
        occ.integrate(pose, angles, rng.uniform(0.3, 1.2, (1, 96)), rng.random((1, 96)) < 0.6)
        if k % 3:
            continue  # the meter skips versions, as at 1 Hz against 2 Hz scans
        rows = None if last is None else occ.changed_rows(last)
        partial += rows is not None and rows[1] - rows[0] < occ.height // 2
        got = incremental.measure(occ.to_gridmap(), rows)
        last = occ.version
        fresh = CoverageMeter(world, occ.to_gridmap())
        assert got == fresh.measure(occ.to_gridmap())
    assert got[0] > 0.02 and partial >= 5  # most updates recounted a part of the rows
    occ2 = OccupancyGrid(slam_map_bounds(world, 1.0), OccupancyConfig())
    for _ in range(300):
        occ2.integrate(pose, angles, rng.uniform(0.3, 1.2, (1, 96)), rng.random((1, 96)) < 0.6)
    assert occ2.changed_rows(0) is None  # older than the log: every row
    assert occ2.changed_rows(occ2.version) == (0, 0)


def test_the_meters_compact_cells_are_the_nonzero_cells_row_major() -> None:
    rng = np.random.default_rng(4)
    weights = (rng.random((90, 130)) < 0.3) * rng.integers(1, 7, (90, 130)).astype(np.int32)
    weights[40] = 0  # an empty row
    cells = _Cells.from_dense(weights)
    iy, ix = np.nonzero(weights)
    assert np.array_equal(cells.iy, iy) and np.array_equal(cells.ix, ix)
    assert np.array_equal(cells.weight, weights[iy, ix])
    assert cells.ix.dtype == np.uint16 and cells.weight.dtype == np.uint8
    mask = rng.random((90, 130)) < 0.5
    assert cells.count_in(mask) == np.count_nonzero(mask[iy, ix])
    flags = _Cells.from_dense(weights > 3)
    assert flags.n == np.count_nonzero(weights > 3) and flags.weight.tolist() == [1]
    big = _Cells.from_dense(np.full((2, 3), 300, dtype=np.int32))
    assert big.weight.dtype == np.uint16 and big.weight.tolist() == [300] * 6


def test_map_accuracy_on_the_known_box_is_the_whole_maps() -> None:
    world = two_rooms()
    grid = run_episode(EpisodeConfig(world="two_rooms", budget_s=25.0), world=world).grid
    whole = GridMap(grid.data.copy(), grid.resolution, grid.origin)  # no known box: scanned
    ref = truth_on_grid(world.truth, whole, world.spawn)
    observed = whole.data != CellState.UNKNOWN
    est_free, est_occ = whole.data == CellState.FREE, whole.data == CellState.OCCUPIED
    ref_free, ref_occ = (ref == CellState.FREE) & observed, (ref == CellState.OCCUPIED) & observed
    acc = map_accuracy(whole, world.truth, world.spawn)
    assert acc.free_iou == np.count_nonzero(est_free & ref_free) / np.count_nonzero(est_free | ref_free)
    assert acc.occupied_iou == np.count_nonzero(est_occ & ref_occ) / np.count_nonzero(est_occ | ref_occ)
    agree = np.count_nonzero(est_free & ref_free) + np.count_nonzero(est_occ & ref_occ)
    assert acc.agreement == agree / np.count_nonzero(observed)
    assert whole.known_bounds() != (0, 0, whole.width, whole.height)  # the box is a real cut
    empty = map_accuracy(GridMap.filled(20, 10, 0.1, (0.0, 0.0, 0.0)), world.truth, world.spawn)
    assert empty.observed_m2 == 0.0 and np.isnan(empty.free_iou)


def _within_reach_by_labels(free: np.ndarray, grid: GridMap, inscribed_m: float) -> np.ndarray:
    """The meter's reach as it was built before: ndimage.label and a whole-map feature transform."""
    res = grid.resolution
    cspace = ndimage.distance_transform_edt(free) * res > inscribed_m
    labels, n = ndimage.label(cspace)
    if n == 0:
        return np.zeros_like(free)
    cx, cy = grid.cell_index(0.0, 0.0)
    lab = int(labels[cy, cx])
    if lab == 0:
        _, (iy, ix) = ndimage.distance_transform_edt(~cspace, return_indices=True)
        lab = int(labels[iy[cy, cx], ix[cy, cx]])
    return ~(ndimage.distance_transform_edt(labels != lab) * res > inscribed_m + res)


@pytest.mark.parametrize("start", [(2.0, 2.0), (0.25, 2.0)])
def test_the_meters_reach_is_the_labelled_components(start: tuple[float, float]) -> None:
    """Two rooms, one cut off by furniture: the part of the configuration space the start is in, from
    inside it and from the inscribed band along a wall (the nearest configuration-space cell's part)."""
    free = np.ones((60, 90), bool)
    free[0, :] = free[-1, :] = free[:, 0] = free[:, -1] = False
    free[:, 45] = False
    free[28:31, 45] = True  # a 0.3 m gap: too narrow for a 0.2 m radius
    free[10:14, 60:70] = False
    x0, y0 = -start[0], -start[1]
    grid = GridMap(np.where(free, CellState.FREE, CellState.OCCUPIED).astype(np.int8), 0.1, (x0, y0, 0.0))
    cx, cy = grid.cell_index(0.0, 0.0)
    in_band = ndimage.distance_transform_edt(free)[cy, cx] * 0.1 <= 0.2
    assert in_band == (start[0] < 1.0)
    got = coverage_mod._within_reach(free, grid, 0.2)
    assert np.array_equal(got, _within_reach_by_labels(free, grid, 0.2))
    assert got[:, :40].any() and not got[:, 50:].any()


def _cluttered_map(seed: int) -> GridMap:
    """A 24 m x 18 m map at 0.1 m: walls with gaps, boxes, unknown patches (the planner may cross them)."""
    rng = np.random.default_rng(seed)
    data = np.zeros((180, 240), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = CellState.OCCUPIED
    for x in rng.integers(20, 220, size=4):
        data[:, x] = CellState.OCCUPIED
        for y in rng.integers(5, 170, size=2):
            data[y : y + 8, x] = CellState.FREE  # a door
    for _ in range(40):
        y, x = rng.integers(2, 170), rng.integers(2, 230)
        data[y : y + rng.integers(1, 6), x : x + rng.integers(1, 6)] = CellState.OCCUPIED
    for _ in range(8):
        y, x = rng.integers(2, 160), rng.integers(2, 220)
        patch = data[y : y + 15, x : x + 15]
        patch[...] = np.where(patch == CellState.FREE, CellState.UNKNOWN, CellState.OCCUPIED)
    return GridMap(data, 0.1, (-3.0, -4.0, 0.3))


@pytest.mark.parametrize("seed", range(6))
def test_a_boxed_replan_is_the_whole_maps_replan_or_none(seed: int) -> None:
    """Issue 16: a replan on a box round the robot and the goal is the whole map's path bit for bit
    whenever it gives one, with the goal tolerance's Dijkstra too, and it gives one for many goals."""
    g = _cluttered_map(seed)
    rng = np.random.default_rng(100 + seed)
    cfg = CostmapConfig()
    whole = Planner(build_costmap(g, None, cfg), escape_m=0.3)
    free = np.argwhere(whole.costmap.cost < 200)
    near = np.argwhere((whole.costmap.cost >= 253) & (whole.costmap.cost < 254))  # inscribed goals
    shown = tolerance_shown = widened = 0
    for k in range(60):
        sy, sx = free[rng.integers(len(free))]
        pool = near if k % 4 == 0 else free
        gy, gx = pool[rng.integers(len(pool))]
        if k % 2:  # a goal a few metres away, as most replans are
            gy = int(np.clip(sy + rng.integers(-40, 41), 1, g.height - 2))
            gx = int(np.clip(sx + rng.integers(-40, 41), 1, g.width - 2))
        wx, wy = g.cell_to_world(sx, sy)
        start = (float(wx), float(wy))
        wx, wy = g.cell_to_world(gx, gy)
        goal = (float(wx), float(wy))
        for grow in (0.5, 2.0):
            boxed = planner_mod.plan_boxed(g, None, cfg, start, goal, 0.3, 0.5, grow=grow)
            full = whole.plan_near(start, goal, 0.5)
            if boxed.shown:
                assert full is not None and boxed.path is not None and np.array_equal(boxed.path, full)
                shown += 1
                tolerance_shown += whole.costmap.value_at(*goal) >= 253
            elif boxed.wider:  # a box with the margin it asked for
                wider = planner_mod.plan_boxed(g, None, cfg, start, goal, 0.3, 0.5, margin_cells=boxed.wider)
                if wider.shown:
                    assert full is not None and wider.path is not None and np.array_equal(wider.path, full)
                    widened += 1
    assert shown >= 30  # of 120 (37-52 over these seeds; half the goals are anywhere on the map)
    assert tolerance_shown >= 3  # and some of the inscribed goals, through the tolerance's Dijkstra
    assert widened >= 1  # and paths the boxes could not show, shown on the wider box they asked for


def _pocket_map(seed: int) -> tuple[GridMap, np.ndarray]:
    """The cluttered map with closed pockets (walled squares, their insides free or unknown, which the
    planner may cross, and no door), and the cells [N, 2] (row, column) of their insides."""
    g = _cluttered_map(seed)
    data = g.data.copy()
    rng = np.random.default_rng(50 + seed)
    inside = np.zeros(data.shape, dtype=bool)
    for _ in range(10):
        y, x = int(rng.integers(4, 150)), int(rng.integers(4, 210))
        n = int(rng.integers(9, 22))
        data[y : y + n, x : x + n] = CellState.OCCUPIED
        inner = CellState.FREE if rng.random() < 0.7 else CellState.UNKNOWN
        data[y + 1 : y + n - 1, x + 1 : x + n - 1] = inner
        inside[y : y + n, x : x + n] = False  # a pocket drawn over another's inside
        inside[y + 1 : y + n - 1, x + 1 : x + n - 1] = True
    return GridMap(data, g.resolution, g.origin), np.argwhere(inside)


@pytest.mark.parametrize("seed", range(4))
def test_a_boxed_replan_to_a_walled_off_goal_is_shown_to_have_no_path(seed: int) -> None:
    """Issue 16: a goal in a closed pocket (or on a cell no search enters) is shown to have no path
    from its box, without the whole map's search; every answer a box shows, a path or none, is the
    whole map's, for starts outside and inside the pockets and goals with the tolerance's Dijkstra."""
    g, pockets = _pocket_map(seed)
    rng = np.random.default_rng(200 + seed)
    cfg = CostmapConfig()
    whole = Planner(build_costmap(g, None, cfg), escape_m=0.3)
    free = np.argwhere(whole.costmap.cost < 200)
    near = np.argwhere((whole.costmap.cost >= 253) & (whole.costmap.cost < 254))
    walled = walled_open = paths = 0
    for k in range(80):
        gy, gx = (near, pockets, free)[k % 3][rng.integers(len((near, pockets, free)[k % 3]))]
        if k % 5 == 0:  # a start in a pocket
            sy, sx = pockets[rng.integers(len(pockets))]
        else:  # a start a few metres from the goal, as most replans are
            by_goal = free[np.abs(free - (gy, gx)).max(axis=1) <= 40]
            sy, sx = by_goal[rng.integers(len(by_goal))] if len(by_goal) else free[rng.integers(len(free))]
        start = tuple(float(v) for v in g.cell_to_world(sx, sy))
        goal = tuple(float(v) for v in g.cell_to_world(gx, gy))
        full = whole.plan_near(start, goal, 0.5)  # type: ignore[arg-type]
        for grow in (0.5, 2.0):
            boxed = planner_mod.plan_boxed(g, None, cfg, start, goal, 0.3, 0.5, grow=grow)  # type: ignore[arg-type]
            if not boxed.shown:
                continue
            if boxed.path is None:
                assert full is None
                walled += 1
                whole.from_robot(*start)  # the start's side open: it reaches most of the map
                walled_open += int(np.isfinite(whole.dist).sum()) > free.shape[0] // 2
            else:
                assert full is not None and np.array_equal(boxed.path, full)
                paths += 1
    assert walled >= 10 and walled_open >= 2 and paths >= 30  # 15-25, 3-24 and 42-53 over these seeds


def test_a_walled_off_proof_rests_only_on_the_cells_it_is_given() -> None:
    """The pocket proof answers True only from cells inside ``inner``: a pocket cut by ``inner``'s
    edge, or opened by a door, proves nothing; a goal no search enters proves no way at once."""
    from explorl.navigation.grid_search import _walled_off

    cost = np.zeros((20, 20), dtype=np.uint8)
    cost[5:13, 5:13] = 254
    cost[6:12, 6:12] = 0  # a closed pocket
    clearance = np.ones((20, 20))
    start, goal = 2 * 20 + 2, 8 * 20 + 8

    def walled(inner: tuple[int, int, int, int], c: np.ndarray = cost, target: int = goal) -> bool:
        targets = np.array([target], dtype=np.int64)
        return bool(_walled_off(c, start, 4.0, clearance, targets, np.array(inner, dtype=np.int64)))

    assert walled((0, 0, 20, 20)) and walled((6, 6, 12, 12))  # its inside is all it takes
    assert not walled((6, 6, 10, 12))  # a pocket that reaches past inner's edge proves nothing
    door = cost.copy()
    door[8, 5] = 0
    assert not walled((0, 0, 20, 20), door) and not walled((4, 4, 14, 14), door)
    assert walled((9, 9, 10, 10), target=5 * 20 + 8)  # a lethal goal: no search enters it
    assert not walled((0, 0, 20, 20), target=start)


def test_a_box_does_not_show_a_tolerance_cell_when_a_nearer_one_lies_past_its_edge() -> None:
    """A goal against the far side of a wall, its own cell inscribed: the cell of its tolerance
    nearest to it lies beyond the wall, reached only round the wall's end, outside every box; the
    box's answer (the near side of the wall) is not the whole map's, and the boxes must not show it."""
    data = np.zeros((100, 200), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = CellState.OCCUPIED
    data[1:90, 100] = CellState.OCCUPIED
    g = GridMap(data, 0.1, (0.0, 0.0, 0.0))
    cfg = CostmapConfig()
    whole = Planner(build_costmap(g, None, cfg), escape_m=0.3)
    start = tuple(float(v) for v in g.cell_to_world(96, 10))
    goal = tuple(float(v) for v in g.cell_to_world(101, 10))
    full = whole.plan_near(start, goal, 0.5)  # type: ignore[arg-type]
    assert full is not None and full[-1][0] > 10.0 and len(full) > 150  # round the wall
    for grow in (0.5, 2.0):
        boxed = planner_mod.plan_boxed(g, None, cfg, start, goal, 0.3, 0.5, grow=grow)  # type: ignore[arg-type]
        assert not boxed.shown or (boxed.path is not None and np.array_equal(boxed.path, full))


def test_the_box_bound_is_a_lower_bound_of_the_keys_outside_the_box() -> None:
    rng = np.random.default_rng(7)
    w, h = 60, 40
    yy, xx = np.mgrid[0:h, 0:w]
    for _ in range(50):
        x0, y0 = int(rng.integers(0, 30)), int(rng.integers(0, 20))
        box = (x0, y0, x0 + int(rng.integers(2, 30)), y0 + int(rng.integers(2, 20)))
        s = (int(rng.integers(box[0], box[2])), int(rng.integers(box[1], box[3])))
        goal = (int(rng.integers(box[0], box[2])), int(rng.integers(box[1], box[3])))
        out = ~((xx >= box[0]) & (xx < box[2]) & (yy >= box[1]) & (yy < box[3]))
        bound = planner_mod._outside_bound(s, goal, box, w, h)
        if not out.any():
            assert bound == math.inf
            continue
        keys = np.hypot(xx - s[0], yy - s[1]) + np.hypot(xx - goal[0], yy - goal[1])
        least = float(keys[out].min())
        assert bound <= least + 1e-9
        assert least - bound < 1.5  # and a tight one (the mirror point is off the cell lattice by < 1)


def test_a_replan_on_a_box_gives_the_episode_of_the_whole_known_map(monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = EpisodeConfig(world="two_rooms", budget_s=120.0, candidates="components")
    shown = []

    def counted(*args: object, **kwargs: object) -> planner_mod.BoxedPlan:
        box = planner_mod.plan_boxed(*args, **kwargs)  # type: ignore[arg-type]
        shown.append(box.shown)
        return box

    monkeypatch.setattr(executor_mod, "plan_boxed", counted)
    boxed = run_episode(cfg, world=two_rooms())
    assert sum(shown) >= 3  # replans were planned on boxes
    monkeypatch.setattr(executor_mod, "plan_boxed", lambda *a, **k: planner_mod.BoxedPlan(False, None, 0))
    _assert_same_episode(boxed, run_episode(cfg, world=two_rooms()))
