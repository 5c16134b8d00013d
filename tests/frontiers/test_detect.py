"""Frontier detection, clustering, gain and novelty on hand-made grids."""

from __future__ import annotations

import math

import numpy as np
import pytest

from explorl.core.types import CellState
from explorl.frontiers import (
    connected_frontiers,
    frontier_components,
    frontier_mask,
    frontier_points,
    information_gain,
    mean_shift,
    novelty,
)
from explorl.world.gridmap import GridMap


def _grid(data: np.ndarray, res: float = 0.1) -> GridMap:
    return GridMap(data.astype(np.int8), res, (0.0, 0.0, 0.0))


def test_frontier_cells_are_unknown_cells_next_to_free_ones() -> None:
    d = np.full((5, 6), CellState.UNKNOWN)
    d[1:4, 1:3] = CellState.FREE
    d[2, 3] = CellState.OCCUPIED
    mask = frontier_mask(_grid(d))
    expected = np.zeros_like(mask)
    expected[0, 1:3] = expected[4, 1:3] = True  # above and below the free block
    expected[1:4, 0] = True  # left of it
    expected[1, 3] = expected[3, 3] = True  # right of it, except the occupied cell
    np.testing.assert_array_equal(mask, expected)
    # diagonal neighbours do not count
    assert not mask[0, 0] and not mask[0, 3]


def test_frontier_points_are_cell_centres() -> None:
    d = np.full((3, 3), CellState.UNKNOWN)
    d[1, 1] = CellState.FREE
    pts = frontier_points(_grid(d))
    assert sorted(map(tuple, np.round(pts, 6))) == [(0.05, 0.15), (0.15, 0.05), (0.15, 0.25), (0.25, 0.15)]


def test_mean_shift_finds_separated_blobs() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal([0.0, 0.0], 0.2, size=(60, 2))
    b = rng.normal([5.0, 1.0], 0.2, size=(40, 2))
    clusters = mean_shift(np.vstack([a, b]), bandwidth=1.5)
    assert len(clusters) == 2
    by_size = sorted(clusters, key=lambda c: -c.size)
    assert [c.size for c in by_size] == [60, 40]
    np.testing.assert_allclose(by_size[0].centre, a.mean(0), atol=0.05)
    np.testing.assert_allclose(by_size[1].centre, b.mean(0), atol=0.05)
    assert mean_shift(np.zeros((0, 2)), 1.5) == []
    one = mean_shift(np.array([[2.0, 3.0]]), 1.5)
    assert len(one) == 1 and np.allclose(one[0].centre, [2.0, 3.0]) and one[0].size == 1


def test_mean_shift_merges_a_line_shorter_than_the_bandwidth() -> None:
    line = np.column_stack([np.linspace(0, 1.0, 11), np.zeros(11)])
    clusters = mean_shift(line, bandwidth=1.5)
    assert len(clusters) == 1
    np.testing.assert_allclose(clusters[0].centre, [0.5, 0.0], atol=1e-9)


def test_mean_shift_keeps_the_seeds_a_python_merge_keeps() -> None:
    """Converged seeds merge most points first; a seed within the bandwidth of a kept one goes."""
    from explorl.frontiers.detect import _merge_seeds

    rng = np.random.default_rng(5)
    seeds = rng.uniform(0, 20, size=(400, 2))
    counts = rng.integers(0, 30, size=400)
    order = np.argsort(-counts, kind="stable")
    expected: list[int] = []
    for i in order:
        if counts[i] and all(((seeds[i] - seeds[j]) ** 2).sum() > 1.5**2 for j in expected):
            expected.append(int(i))
    got = _merge_seeds(seeds, order, counts, 1.5**2)
    assert 30 < len(expected) < 300
    assert got.tolist() == expected


def _mean_shift_by_hand(points: np.ndarray, bandwidth: float, max_iter: int = 50) -> list[tuple]:
    """scikit-learn's flat mean-shift as plain Python over every point (the sums in the points' order),
    with numpy's row-wise unique for the seeds and its argmin for the owners: (centre, size, members)."""
    bw2 = bandwidth * bandwidth
    seeds = np.unique(np.round(points / bandwidth), axis=0) * bandwidth
    counts, rows = [], points.tolist()
    for s in seeds:
        cx, cy, cnt = float(s[0]), float(s[1]), 0
        for _ in range(max_iter):
            sx = sy = 0.0
            cnt = 0
            for x, y in rows:
                if (x - cx) * (x - cx) + (y - cy) * (y - cy) <= bw2:
                    sx, sy, cnt = sx + x, sy + y, cnt + 1
            if cnt == 0:
                break
            nx, ny = sx / cnt, sy / cnt
            moved = abs(nx - cx) + abs(ny - cy)
            cx, cy = nx, ny
            if moved < 1e-3 * bandwidth:
                break
        s[:] = cx, cy
        counts.append(cnt)
    kept: list[int] = []
    for i in np.argsort(-np.array(counts), kind="stable"):
        if counts[i] and all(((seeds[i] - seeds[j]) ** 2).sum() > bw2 for j in kept):
            kept.append(int(i))
    cs = seeds[kept]
    owner = np.argmin(((points[:, None, :] - cs[None, :, :]) ** 2).sum(-1), axis=1)
    return [
        (cs[k], int((owner == k).sum()), points[owner == k]) for k in range(len(cs)) if (owner == k).any()
    ]


@pytest.mark.parametrize("order", ["raster", "shuffled", "turned"])
def test_mean_shift_is_the_scan_over_every_point_bit_for_bit(order: str) -> None:
    """The frontier of a cluttered map (raster order: y never decreases, so each mean reads only the
    rows within the bandwidth), the same points shuffled and the points of a turned map (neither
    sorted: every point is read): the same centres, sizes and members, bit for bit."""
    rng = np.random.default_rng(11)
    d = rng.choice(
        np.array([CellState.UNKNOWN, CellState.FREE, CellState.OCCUPIED]), (90, 110), p=[0.6, 0.3, 0.1]
    )
    yaw = 0.3 if order == "turned" else 0.0
    pts = frontier_points(GridMap(d.astype(np.int8), 0.1, (-4.0, -2.5, yaw)))
    if order == "shuffled":
        pts = pts[rng.permutation(len(pts))]
    assert len(pts) > 300 and bool(np.all(np.diff(pts[:, 1]) >= 0)) == (order == "raster")
    got = mean_shift(pts, 1.5)
    want = _mean_shift_by_hand(pts, 1.5)
    assert len(got) == len(want) > 10
    for c, (centre, size, members) in zip(got, want, strict=True):
        assert np.array_equal(c.centre, centre) and c.size == size and np.array_equal(c.members, members)


def test_connected_components_split_separate_frontiers() -> None:
    d = np.full((10, 20), CellState.UNKNOWN)
    d[:, 5] = CellState.FREE  # two free columns: frontiers on both sides of each
    d[:, 15] = CellState.FREE
    d[:, 10] = CellState.OCCUPIED
    clusters = connected_frontiers(_grid(d))
    assert sorted(c.size for c in clusters) == [10, 10, 10, 10]
    assert connected_frontiers(_grid(d), min_cells=11) == []
    for c in clusters:
        assert d[int(c.centre[1] / 0.1), int(c.centre[0] / 0.1)] == CellState.UNKNOWN


def test_connected_components_match_a_per_group_scan_on_a_cluttered_map() -> None:
    """Many groups of every size: each has the cells, in raster order, and the centre (the cell nearest
    the group's mean, the first on a tie) that a scan of the labels per group gives."""
    from scipy import ndimage

    rng = np.random.default_rng(3)
    d = rng.choice(
        np.array([CellState.UNKNOWN, CellState.FREE, CellState.OCCUPIED]), size=(120, 150), p=[0.5, 0.3, 0.2]
    )
    g = _grid(d)
    labels, n = ndimage.label(frontier_mask(g), structure=np.ones((3, 3), dtype=bool))
    assert n > 150
    iy, ix = np.nonzero(labels)
    lab = labels[iy, ix] - 1
    xs, ys = g.cell_to_world(ix, iy)
    sizes = np.bincount(lab)
    mx, my = np.bincount(lab, weights=xs) / sizes, np.bincount(lab, weights=ys) / sizes  # the same sums
    expected = []
    for k in range(n):
        sel = np.nonzero(lab == k)[0]
        x, y = xs[sel], ys[sel]
        if len(x) < 3:
            continue
        j = int(np.argmin((x - mx[k]) ** 2 + (y - my[k]) ** 2))
        expected.append((x[j], y[j], len(x), np.column_stack([x, y])))
    got = connected_frontiers(g, min_cells=3)
    assert len(got) == len(expected) > 50
    for c, (cx, cy, size, members) in zip(got, expected, strict=True):
        assert c.size == size
        np.testing.assert_allclose(c.centre, [cx, cy], atol=1e-12)
        np.testing.assert_array_equal(c.members, members)


@pytest.mark.parametrize("shape", [(1, 1), (1, 30), (30, 1), (47, 61), (120, 90)])
def test_frontier_components_are_ndimage_labels_and_frontier_points(shape: tuple[int, int]) -> None:
    """The compiled pass numbers the 8-connected groups as ``scipy.ndimage.label`` does (in the order
    the raster scan first meets them), and its points are :func:`frontier_points`, bit for bit."""
    from scipy import ndimage

    rng = np.random.default_rng(shape[0] * 1000 + shape[1])
    for trial in range(5):
        p_unknown = 0.3 + 0.1 * trial
        d = rng.choice(
            np.array([CellState.UNKNOWN, CellState.FREE, CellState.OCCUPIED]),
            size=shape,
            p=[p_unknown, (1 - p_unknown) * 0.7, (1 - p_unknown) * 0.3],
        )
        g = GridMap(d.astype(np.int8), 0.1, (-1.3, 2.2, 0.4 * trial))
        clusters, pts = frontier_components(g, min_cells=1)
        assert np.array_equal(pts, frontier_points(g))
        labels, n = ndimage.label(frontier_mask(g), structure=np.ones((3, 3), dtype=bool))
        assert len(clusters) == n
        iy, ix = np.nonzero(labels)
        x, y = g.cell_to_world(ix, iy)
        for k, c in enumerate(clusters):
            sel = labels[iy, ix] == k + 1
            assert c.size == int(sel.sum())
            assert np.array_equal(c.members, np.column_stack([x[sel], y[sel]]))


def test_information_gain_counts_unknown_area_in_a_disc() -> None:
    unknown = _grid(np.full((50, 50), CellState.UNKNOWN))
    free = _grid(np.full((50, 50), CellState.FREE))
    p = np.array([[2.5, 2.5]])
    gain = information_gain(unknown, p, radius_m=1.0)[0]
    assert gain == pytest.approx(math.pi, rel=0.03)  # the disc's area
    assert information_gain(free, p)[0] == 0.0
    # half known, half unknown: about half the disc
    d = np.full((50, 50), CellState.UNKNOWN)
    d[:, :25] = CellState.FREE
    assert information_gain(_grid(d), p)[0] == pytest.approx(math.pi / 2, rel=0.1)
    # a point near the map edge only counts cells on the map
    assert information_gain(unknown, np.array([[0.05, 0.05]]))[0] < gain / 3


def test_novelty_is_the_unknown_fraction() -> None:
    d = np.full((40, 40), CellState.FREE)
    d[:, 20:] = CellState.UNKNOWN
    g = _grid(d)
    vals = novelty(g, np.array([[1.0, 2.0], [3.0, 2.0], [2.0, 2.0]]), radius_m=0.5)
    assert vals[0] == 0.0 and vals[1] == 1.0
    assert 0.4 < vals[2] < 0.6


def test_disc_counts_are_the_brute_force_counts_on_random_maps() -> None:
    """``count_in_disc`` reads only the discs' cells: the counts of a brute-force pass over every cell
    of the map, for discs inside, across the edges and outside a map with an origin and a window."""
    from explorl.frontiers.detect import count_in_disc

    rng = np.random.default_rng(3)
    values = [CellState.UNKNOWN, CellState.FREE, CellState.OCCUPIED]
    for _ in range(20):
        h, w = (int(v) for v in rng.integers(5, 60, 2))
        data = rng.choice(values, size=(h, w)).astype(np.int8)
        g = GridMap(data, 0.05, (float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)), 0.0))
        if rng.random() < 0.5:
            g = g.window(1, 1, w - 1, h - 1)
        lo = np.array(g.origin[:2]) - 0.5
        pts = lo + rng.uniform(0.0, 4.0, (15, 2))
        r = float(rng.uniform(0.05, 1.2))
        rc2 = (r / g.resolution) ** 2
        oy, ox = np.mgrid[-30:31, -30:31]
        yy, xx = np.mgrid[0 : g.height, 0 : g.width]
        cx, cy = g.world_to_cell(pts[:, 0], pts[:, 1])
        for value in (CellState.UNKNOWN, CellState.FREE):
            got, total = count_in_disc(g, pts, r, value)
            near = [(xx - x) ** 2 + (yy - y) ** 2 <= rc2 for x, y in zip(cx, cy, strict=True)]
            assert got.tolist() == [int(((g.data == value) & m).sum()) for m in near]
            assert total == int((ox**2 + oy**2 <= rc2).sum())
