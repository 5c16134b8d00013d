"""Log-odds occupancy mapping: single scans by hand, the per-scan vote, rebuilds, and map accuracy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from explorl.core.config import OccupancyConfig, SlamConfig
from explorl.core.types import CellState, Pose2, compose_poses
from explorl.sensors.scans import DepthCamera, Scan
from explorl.sim.episode import EpisodeConfig, run_episode
from explorl.sim.slam_drive import run_slam_drive
from explorl.slam import occupancy as occupancy_module
from explorl.slam.keyframe_scans import KeyframeScans, beam_displacement
from explorl.slam.metrics import map_accuracy, truth_on_grid
from explorl.slam.occupancy import OccupancyGrid, ScanVotes
from explorl.world.gridmap import GridMap
from explorl.world.registry import load_world


def _grid(res: float = 0.1) -> OccupancyGrid:
    return OccupancyGrid((-2.0, -2.0, 2.0, 2.0), OccupancyConfig(resolution_m=res))


def test_one_beam_frees_the_cells_it_passes_and_marks_the_cell_it_ends_in() -> None:
    g = _grid()
    g.integrate(np.array([[0.05, 0.05, 0.0]]), np.array([0.0]), np.array([[1.0]]), np.array([[True]]))
    m = g.to_gridmap()
    ix, iy = m.world_to_cell(np.array([0.05, 0.55, 1.0, 1.05, 1.5]), np.array([0.05] * 5))
    assert [int(v) for v in m.data[iy, ix]] == [0, 0, 100, 100, -1]
    # one free observation of a cell is enough to call it free, one hit to call it occupied
    assert np.count_nonzero(m.data == CellState.FREE) == 10
    assert np.count_nonzero(m.data == CellState.OCCUPIED) == 1


def test_a_beam_without_return_frees_up_to_its_range() -> None:
    g = _grid()
    g.integrate(
        np.array([[0.05, 0.05, math.pi / 2]]), np.array([0.0]), np.array([[1.0]]), np.array([[False]])
    )
    m = g.to_gridmap()
    assert np.count_nonzero(m.data == CellState.OCCUPIED) == 0
    assert np.count_nonzero(m.data == CellState.FREE) == 11


def test_a_few_short_beams_do_not_mark_a_free_cell_the_other_beams_pass() -> None:
    """Per-scan vote: 1 of 9 parallel-ish beams ends short of the wall; the cell it ends in stays free."""
    g = _grid()
    angles = np.linspace(-0.02, 0.02, 9)
    ranges = np.full((1, 9), 1.0)
    ranges[0, 4] = 0.92  # ends in the cell before the wall
    g.integrate(np.array([[0.05, 0.05, 0.0]]), angles, ranges, np.ones((1, 9), dtype=bool))
    m = g.to_gridmap()
    ix, iy = m.world_to_cell(np.array([0.95, 1.05]), np.array([0.05, 0.05]))
    assert [int(v) for v in m.data[iy, ix]] == [0, 100]


def test_log_odds_are_clamped() -> None:
    g = _grid()
    for _ in range(50):
        g.integrate(np.array([[0.05, 0.05, 0.0]]), np.array([0.0]), np.array([[1.0]]), np.array([[True]]))
    assert g.logodds.max() == pytest.approx(g.config.log_odds_max)
    assert g.logodds.min() == pytest.approx(g.config.log_odds_min)


def test_single_scan_in_a_box_room_matches_the_room(box_grid: GridMap) -> None:
    cam = DepthCamera(box_grid, box_grid.solid_mask())
    pose = Pose2(0.0, 0.0, 0.0)  # facing the pillar at x = 1.5..2.0
    scan = cam.scan(pose)
    g = OccupancyGrid((-1.0, -1.5, 3.0, 1.5), OccupancyConfig(resolution_m=0.05))
    g.integrate(pose.as_array()[None], scan.angles, scan.ranges[None], scan.hit[None])
    acc = map_accuracy(g.to_gridmap(), box_grid, Pose2(0.0, 0.0, 0.0))
    assert acc.free_iou > 0.97 and acc.occupied_iou > 0.9
    # the pillar face is seen, the cells behind it are not
    m = g.to_gridmap()
    assert m.value_at(1.52, 0.0) == CellState.OCCUPIED
    assert m.value_at(1.8, 0.0) == CellState.UNKNOWN
    assert m.value_at(1.0, 0.0) == CellState.FREE


def test_truth_on_grid_resamples_through_the_start_pose(box_grid: GridMap) -> None:
    """A map frame rotated by 90° and shifted: the resampled truth is the room seen from there."""
    start = Pose2(0.5, 0.0, math.pi / 2)
    grid = GridMap.filled(40, 80, 0.05, (-1.5, -1.5, 0.0))
    ref = truth_on_grid(box_grid, grid, start)
    # map point (mx, my) is world (0.5 - my, mx); the pillar spans x 1.5..2.0, y -0.25..0.25
    ix, iy = grid.world_to_cell(0.0, -1.25)  # world (1.75, 0.0): inside the pillar
    assert ref[int(iy), int(ix)] == CellState.OCCUPIED
    ix, iy = grid.world_to_cell(0.0, 0.5)  # world (0.0, 0.0): free
    assert ref[int(iy), int(ix)] == CellState.FREE


def test_rebuild_with_unchanged_poses_reproduces_the_incremental_map() -> None:
    world = load_world("aws_house")
    _, slam, _ = run_slam_drive(world, duration_s=60.0, config=SlamConfig(perfect=True))
    incremental = slam.occupancy.logodds.copy()
    slam.rebuild_map(whole=True)
    np.testing.assert_array_equal(slam.occupancy.logodds, incremental)


def _scans(k: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``k`` depth-camera-like scans along a winding route through a 24 m square (random ranges)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, k)
    poses = np.column_stack([8 * np.cos(6 * t), 8 * np.sin(4 * t), rng.uniform(-3, 3, k)])
    return poses, np.linspace(-0.78, 0.78, 64), rng.uniform(0.3, 4.0, (k, 64)), rng.random((k, 64)) < 0.7


def test_the_known_area_kept_as_cells_are_classified_is_the_maps_count() -> None:
    """``OccupancyGrid.known_area_m2`` (a count kept by the classification) equals the count over the
    map, bit for bit, through scans, reads of the map between them (a handed-out map is copied),
    rebuilds that move scans (cells turn unknown again) and resets."""
    poses, angles, ranges, hits = _scans(120, 5)
    rng = np.random.default_rng(6)
    occ = OccupancyGrid((-12.0, -12.0, 12.0, 12.0), OccupancyConfig())
    at, boxes, kept, seen = np.zeros((0, 3)), np.zeros((0, 4), np.int64), [], set()
    for k in range(0, 120, 8):
        part = slice(k, k + 8)
        boxes = np.vstack([boxes, occ.integrate(poses[part], angles, ranges[part], hits[part])])
        at = np.vstack([at, poses[k : k + 8]])
        if k % 24 == 0:
            kept.append(occ.to_gridmap())  # held elsewhere: the next classification works on a copy
        if k % 32 == 16:  # a loop closure moves a few scans: some cells they marked turn unknown
            new = at.copy()
            new[rng.random(len(at)) < 0.2] += rng.normal(0.0, 0.5, 3)
            occ.rebuild(new, angles, ranges[: len(at)], hits[: len(at)], at, boxes)
        grid = occ.to_gridmap()
        whole = float(np.count_nonzero(grid.data != CellState.UNKNOWN)) * grid.resolution**2
        assert occ.known_area_m2() == grid.known_area_m2() == whole
        seen.add(whole)
    assert len(seen) > 5 and kept[0].known_area_m2() < occ.known_area_m2()
    occ.reset()
    assert occ.known_area_m2() == 0.0 == occ.to_gridmap().known_area_m2()


@pytest.mark.parametrize("keep", [False, True], ids=["traced", "with kept votes"])
@pytest.mark.parametrize(
    "which", ["none", "one", "a few here and there", "the newest fifth", "most (a whole rebuild)"]
)
def test_a_rebuild_where_some_scans_moved_equals_integrating_them_all_afresh(which: str, keep: bool) -> None:
    """Bit for bit, whether the scans that did not move are traced again or cast their kept votes."""
    poses, angles, ranges, hits = _scans(300, 3)
    rng = np.random.default_rng(4)
    moved = {
        "none": np.zeros(300, bool),
        "one": np.arange(300) == 150,
        "a few here and there": rng.random(300) < 0.03,
        "the newest fifth": np.arange(300) >= 240,
        "most (a whole rebuild)": rng.random(300) < 0.8,
    }[which]
    new = poses.copy()
    new[moved] += rng.normal(0.0, 0.05, (int(moved.sum()), 3))
    cfg = OccupancyConfig()
    a = OccupancyGrid((-12.0, -12.0, 12.0, 12.0), cfg)
    votes = ScanVotes() if keep else None
    boxes = a.integrate(poses, angles, ranges, hits, votes)
    before = a.to_gridmap().data.copy()
    version = a.version
    at = poses.copy()
    n = a.rebuild(new, angles, ranges, hits, at, boxes, votes)

    b = OccupancyGrid((-12.0, -12.0, 12.0, 12.0), cfg)
    fresh_boxes = b.integrate(new, angles, ranges, hits)
    np.testing.assert_array_equal(a.logodds, b.logodds)
    np.testing.assert_array_equal(a.to_gridmap().data, b.to_gridmap().data)
    assert a.known_box == b.known_box
    np.testing.assert_array_equal(boxes, fresh_boxes)
    np.testing.assert_array_equal(at, new)
    # only the part the moved scans meet was re-integrated, and the change log covers what changed
    if which == "none":
        assert n == 0 and a.version == version
    elif which == "most (a whole rebuild)" and not keep:
        assert n == 300
    elif which == "most (a whole rebuild)":  # kept votes make a part cheaper than the whole
        assert moved.sum() <= n <= 300
    else:
        assert moved.sum() <= n < 300
    if votes is not None:  # the votes kept are the fresh scans' votes
        fresh_votes = ScanVotes()
        OccupancyGrid((-12.0, -12.0, 12.0, 12.0), cfg).integrate(new, angles, ranges, hits, fresh_votes)
        assert len(votes) == 300
        for s in range(300):
            (_, c, kx), (_, fc, fkx) = votes.meta[s], fresh_votes.meta[s]
            assert c == fc >= 0 and kx == fkx
            np.testing.assert_array_equal(np.sort(votes.votes(s)), np.sort(fresh_votes.votes(s)))
    rows = np.flatnonzero((a.to_gridmap().data != before).any(axis=1))
    span = a.changed_rows(version)
    assert span is not None
    assert len(rows) == 0 or (span[0] <= rows[0] and rows[-1] < span[1])


def test_rebuild_after_rebuild_with_kept_votes_holds_the_map_and_drops_the_votes_left_behind() -> None:
    """Eight loop closures in a row, each moving a random part of the scans (the votes of a moved
    scan are kept anew where it now is): after each the map is that of every scan integrated afresh,
    and the votes left behind are dropped once they pass a quarter of the live ones."""
    poses, angles, ranges, hits = _scans(200, 8)
    rng = np.random.default_rng(9)
    cfg = OccupancyConfig()
    occ, votes = OccupancyGrid((-12.0, -12.0, 12.0, 12.0), cfg), ScanVotes()
    boxes, at = occ.integrate(poses, angles, ranges, hits, votes), poses.copy()
    used, shrank = [votes.used], False
    for _ in range(8):
        new = at.copy()
        move = rng.random(200) < rng.uniform(0.05, 0.7)
        new[move] += rng.normal(0.0, 0.1, (int(move.sum()), 3))
        occ.rebuild(new, angles, ranges, hits, at, boxes, votes)
        fresh = OccupancyGrid((-12.0, -12.0, 12.0, 12.0), cfg)
        fresh.integrate(new, angles, ranges, hits)
        np.testing.assert_array_equal(occ.logodds, fresh.logodds)
        np.testing.assert_array_equal(at, new)
        assert votes.used <= votes.live + votes.live // 4 + (1 << 16)
        assert votes.capacity <= votes.used + votes.used // 4 + (1 << 16)  # grown and shrunk in place
        shrank |= votes.used < used[-1]
        used.append(votes.used)
    assert shrank, used  # the compaction ran
    for s in range(200):  # and every scan keeps the votes a fresh integration casts
        fresh_votes = ScanVotes()
        OccupancyGrid((-12.0, -12.0, 12.0, 12.0), cfg).integrate(
            new[s : s + 1], angles, ranges[s : s + 1], hits[s : s + 1], fresh_votes
        )
        np.testing.assert_array_equal(np.sort(votes.votes(s)), np.sort(fresh_votes.votes(0)))


def test_votes_kept_in_one_call_of_many_scans_equal_those_kept_scan_by_scan(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """``integrate`` of many scans with ``votes`` makes room at the votes a scan so far: after ten
    short scans, 200 long ones overrun it, the kernel stops where the room runs out and is called
    again from there; the map and every scan's votes are those of integrating one scan at a time."""
    poses, angles, ranges, hits = _scans(210, 12)
    ranges[:10] *= 0.1
    cfg = OccupancyConfig()
    calls: list[int] = []
    kernel = occupancy_module.integrate_scans

    def spy(*args: object) -> tuple[int, int, int]:
        out = kernel(*args)
        calls.append(out[2])
        return out

    a, va = OccupancyGrid((-12.0, -12.0, 12.0, 12.0), cfg), ScanVotes()
    a.integrate(poses[:10], angles, ranges[:10], hits[:10], va)
    monkeypatch.setattr(occupancy_module, "integrate_scans", spy)
    a.integrate(poses[10:], angles, ranges[10:], hits[10:], va)
    monkeypatch.undo()
    assert len(calls) > 1 and sum(calls) == 200, calls  # it stopped and went on
    b, vb = OccupancyGrid((-12.0, -12.0, 12.0, 12.0), cfg), ScanVotes()
    for k in range(210):
        b.integrate(poses[k : k + 1], angles, ranges[k : k + 1], hits[k : k + 1], vb)
    np.testing.assert_array_equal(a.logodds, b.logodds)
    assert len(va) == len(vb) == 210 and va.used == vb.used
    for k in range(210):
        np.testing.assert_array_equal(va.votes(k), vb.votes(k))
    assert va.capacity <= va.used + va.used // 8 + (1 << 16)  # the room left over given back


@pytest.mark.parametrize("keep", [False, True])
def test_one_scan_at_a_time_by_its_own_path_equals_integrate(keep: bool) -> None:
    """``integrate_scan`` (the per-depth-scan path, its bookkeeping in the kernel) gives what
    ``integrate`` of the same scan gives: cells, scan state, boxes, kept votes, the known box, the
    change log and the classified map, across short scans then long ones (its scratch grows), at 2 cm
    cells too (scans too big to pack), and with the stamps passing their limit."""
    poses, angles, ranges, hits = _scans(120, 13)
    ranges[:15] *= 0.1
    for res in (0.1, 0.02):
        cfg = OccupancyConfig(resolution_m=res)
        a, b = OccupancyGrid((-12.0, -12.0, 12.0, 12.0), cfg), OccupancyGrid((-12.0, -12.0, 12.0, 12.0), cfg)
        va, vb = (ScanVotes(), ScanVotes()) if keep else (None, None)
        a._next_stamp = b._next_stamp = occupancy_module._STAMP_LIMIT - 60
        for k in range(120):
            box_a = a.integrate(poses[k : k + 1], angles, ranges[k : k + 1], hits[k : k + 1], va)[0]
            box_b = b.integrate_scan(poses[k], angles, ranges[k], hits[k], vb)
            np.testing.assert_array_equal(box_a, box_b)
            if k % 40 == 0:
                np.testing.assert_array_equal(a.to_gridmap().data, b.to_gridmap().data)
        np.testing.assert_array_equal(a.logodds, b.logodds)
        np.testing.assert_array_equal(a._state, b._state)
        assert a._next_stamp == b._next_stamp < 100  # both cleared the state at the limit
        assert a.known_box == b.known_box and a.changed_rows(50) == b.changed_rows(50)
        assert a.version == b.version and a._changes == b._changes
        np.testing.assert_array_equal(a.to_gridmap().data, b.to_gridmap().data)
        if va is not None and vb is not None:
            assert len(va) == len(vb) == 120 and va.used == vb.used
            np.testing.assert_array_equal(va.meta, vb.meta)
            for k in range(120):
                np.testing.assert_array_equal(va.votes(k), vb.votes(k))
            if res == 0.02:
                assert np.any(vb.meta[:, 1] == -1)  # some scans too big to pack
    with pytest.raises(ValueError, match="beams a scan"):
        a.integrate_scan(poses[0], np.zeros(1 << 16), np.ones(1 << 16), np.ones(1 << 16, bool))


def test_scans_whose_votes_do_not_fit_16_bits_are_traced_in_a_rebuild() -> None:
    """At 2 cm cells a 4 m beam's box is ~400 cells a side, too big to pack a vote in 16 bits: those
    scans keep no votes (count -1), and a rebuild traces them, with the same map."""
    poses, angles, ranges, hits = _scans(60, 10)
    ranges[::2] *= 0.15  # every other scan within 0.6 m: its box fits
    cfg = OccupancyConfig(resolution_m=0.02)
    occ, votes = OccupancyGrid((-12.0, -12.0, 12.0, 12.0), cfg), ScanVotes()
    boxes = occ.integrate(poses, angles, ranges, hits, votes)
    counts = votes.meta[:, 1]
    assert np.any(counts == -1) and np.any(counts > 0)  # both kinds (short scans still fit)
    new = poses.copy()
    new[::9] += 0.05
    at = poses.copy()
    occ.rebuild(new, angles, ranges, hits, at, boxes, votes)
    fresh = OccupancyGrid((-12.0, -12.0, 12.0, 12.0), cfg)
    fresh.integrate(new, angles, ranges, hits)
    np.testing.assert_array_equal(occ.logodds, fresh.logodds)


def test_a_rebuild_with_votes_of_other_scans_is_refused() -> None:
    poses, angles, ranges, hits = _scans(20, 11)
    occ, votes = OccupancyGrid((-12.0, -12.0, 12.0, 12.0), OccupancyConfig()), ScanVotes()
    boxes = occ.integrate(poses[:10], angles, ranges[:10], hits[:10], votes)
    boxes = np.vstack([boxes, occ.integrate(poses[10:], angles, ranges[10:], hits[10:])])
    with pytest.raises(ValueError, match="votes of 10 scans for 20 scans"):
        occ.rebuild(poses + 0.1, angles, ranges, hits, poses.copy(), boxes, votes)


@pytest.mark.slow
@pytest.mark.parametrize("tolerance", [0.0, OccupancyConfig().rebuild_tolerance_m])
def test_a_slam_rebuilt_in_parts_holds_the_map_of_every_scan_at_its_estimate(
    monkeypatch: pytest.MonkeyPatch, tolerance: float
) -> None:
    """The SLAM's bookkeeping of where each scan is in the map: an episode on a generated house big
    enough that its loop closures move only a part of the map (so rebuilds re-integrate a part), and
    one more rebuild at its end, give the map of all its scans integrated afresh where the map has
    them: at their estimates (tolerance 0), or each within the tolerance of its estimate."""
    parts: list[tuple[int, int]] = []
    rebuild = OccupancyGrid.rebuild

    def spy(self: OccupancyGrid, poses: np.ndarray, *args: np.ndarray) -> int:
        n = rebuild(self, poses, *args)
        parts.append((n, len(poses)))
        return n

    monkeypatch.setattr(OccupancyGrid, "rebuild", spy)
    slam_cfg = SlamConfig(occupancy=OccupancyConfig(rebuild_tolerance_m=tolerance))
    cfg = EpisodeConfig(world="house:1@30x20", selector="nearest", seed=0, budget_s=1300.0, slam=slam_cfg)
    res = run_episode(cfg)
    assert any(0 < n < k for n, k in parts), parts
    slam = res.slam
    slam.refresh()
    slam.rebuild_map()
    scans = slam.scans
    assert scans.angles is not None and scans.ranges is not None and scans.hits is not None
    estimates = slam.scan_poses()
    shift = beam_displacement(scans.at.view, estimates, scans.ranges.view)
    assert shift.max() <= tolerance
    if tolerance > 0:  # some scans stayed where they were: the tolerance did something
        assert np.count_nonzero((shift > 0) & (shift <= tolerance)) > 0
    fresh = OccupancyGrid(_bounds(slam.occupancy), slam.occupancy.config)
    fresh.integrate(scans.at.view, scans.angles, scans.ranges.view, scans.hits.view)
    np.testing.assert_array_equal(slam.occupancy.logodds, fresh.logodds)
    assert slam.occupancy.known_box == fresh.known_box


def test_a_rebuild_leaves_scans_that_moved_within_the_tolerance_where_they_are() -> None:
    """KeyframeScans.rebuild with a tolerance: scans whose beams moved by at most it stay put, the
    others go to their keyframe's estimate, and the map is that of every scan where it now is."""
    poses, angles, ranges, hits = _scans(120, 5)
    keyframes = poses[::4].copy()  # four scans a keyframe: scan i hangs on keyframe i // 4
    cfg = OccupancyConfig(rebuild_tolerance_m=0.05)
    occ = OccupancyGrid((-12.0, -12.0, 12.0, 12.0), cfg)
    store = KeyframeScans()
    for i in range(len(poses)):
        k = i // 4
        rel = Pose2.from_array(keyframes[k]).between(Pose2.from_array(poses[i])).as_array()
        at = compose_poses(keyframes[k : k + 1], rel[None])[0]  # where the store's poses() puts it
        store.add(occ, k, rel, at, Scan(Pose2.from_array(at), angles, ranges[i], hits[i], 4.0))
    assert store.ranges is not None and store.hits is not None
    rng = np.random.default_rng(6)
    moved = keyframes.copy()
    moved[:, :2] += rng.normal(0.0, 0.03, (len(keyframes), 2))
    moved[:, 2] += rng.normal(0.0, 0.01, len(keyframes))
    before = store.at.view.copy()
    estimates = store.poses(moved)
    shift = beam_displacement(before, estimates, store.ranges.view)
    assert 0 < np.count_nonzero(shift <= 0.05) < len(shift)  # the draw moved some within it, some not

    assert store.rebuild(occ, moved, tolerance_m=0.05)
    at = store.at.view
    stay = shift <= 0.05
    np.testing.assert_array_equal(at[stay], before[stay])
    np.testing.assert_array_equal(at[~stay], estimates[~stay])
    assert beam_displacement(at, estimates, store.ranges.view).max() <= 0.05
    fresh = OccupancyGrid((-12.0, -12.0, 12.0, 12.0), cfg)
    fresh.integrate(at, angles, store.ranges.view, store.hits.view)
    np.testing.assert_array_equal(occ.logodds, fresh.logodds)
    # tolerance 0 (and a whole rebuild): every scan at its estimate
    assert store.rebuild(occ, moved, tolerance_m=0.0)
    np.testing.assert_array_equal(store.at.view, estimates)
    exact = OccupancyGrid((-12.0, -12.0, 12.0, 12.0), cfg)
    exact.integrate(estimates, angles, store.ranges.view, store.hits.view)
    np.testing.assert_array_equal(occ.logodds, exact.logodds)


def test_beam_displacement_bounds_how_far_every_point_of_a_beam_moves() -> None:
    rng = np.random.default_rng(7)
    n, b = 500, 16
    a = np.column_stack([rng.uniform(-5, 5, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    d = np.column_stack([rng.normal(0, 0.05, (n, 2)), rng.normal(0, 0.05, n)])
    d[::7, 2] += 2 * np.pi  # a turn across the wrap counts as the small turn it is
    c = a + d
    angles = rng.uniform(-0.8, 0.8, b)
    ranges = rng.uniform(0.2, 4.0, (n, b))
    bound = beam_displacement(a, c, ranges)
    for frac in (0.0, 0.5, 1.0):  # the sensor, a point half-way along each beam, the beam's end
        r = frac * ranges
        pa = a[:, None, :2] + r[..., None] * np.stack(
            [np.cos(a[:, None, 2] + angles), np.sin(a[:, None, 2] + angles)], axis=-1
        )
        pc = c[:, None, :2] + r[..., None] * np.stack(
            [np.cos(c[:, None, 2] + angles), np.sin(c[:, None, 2] + angles)], axis=-1
        )
        assert np.all(np.hypot(*(pc - pa).transpose(2, 0, 1)).max(axis=1) <= bound + 1e-12)
    # and it is tight for a pure translation
    t = a.copy()
    t[:, 0] += 0.04
    np.testing.assert_allclose(beam_displacement(a, t, ranges), 0.04)


def _bounds(grid: OccupancyGrid) -> tuple[float, float, float, float]:
    """Bounds that give ``grid``'s cells."""
    x0, y0 = grid.origin
    return (x0, y0, x0 + grid.width * grid.resolution, y0 + grid.height * grid.resolution)


def test_map_from_perfect_poses_matches_ground_truth() -> None:
    """The issue's check: IoU of free and of occupied cells over the observed area >= 0.95."""
    world = load_world("aws_house")
    report, _, _ = run_slam_drive(
        world, duration_s=320.0, config=SlamConfig(perfect=True), repeat_route=False
    )
    assert report.map.observed_m2 > 100.0
    assert report.map.free_iou >= 0.95
    assert report.map.occupied_iou >= 0.95


def test_stamps_that_would_overflow_clear_the_scan_state_without_changing_the_map() -> None:
    import explorl.slam.occupancy as occ_mod

    rng = np.random.default_rng(5)
    poses = np.column_stack([rng.uniform(-0.5, 0.5, (30, 2)), rng.uniform(-3, 3, 30)])
    angles = np.linspace(-0.8, 0.8, 40)
    ranges = rng.uniform(0.3, 1.8, (30, 40))
    hits = rng.random((30, 40)) < 0.7
    a, b = _grid(), _grid()
    a.integrate(poses[:10], angles, ranges[:10], hits[:10])
    b.integrate(poses[:10], angles, ranges[:10], hits[:10])
    b._next_stamp = occ_mod._STAMP_LIMIT - 5  # the next batch would pass the limit
    for k in range(10, 30, 4):
        a.integrate(poses[k : k + 4], angles, ranges[k : k + 4], hits[k : k + 4])
        b.integrate(poses[k : k + 4], angles, ranges[k : k + 4], hits[k : k + 4])
    assert np.array_equal(a.logodds, b.logodds) and b._next_stamp < 100
    with pytest.raises(ValueError, match="beams a scan"):
        a.integrate(poses[:1], np.zeros(1 << 16), np.ones((1, 1 << 16)), np.ones((1, 1 << 16), bool))
