"""A ground-truth world: occupancy grid (free/solid), landmarks, spawn pose."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numba as nb
import numpy as np
from scipy import ndimage

from explorl.core.config import RobotConfig
from explorl.core.errors import ExplorlError, MapFormatError
from explorl.core.memory import trim
from explorl.core.types import CellState, Pose2
from explorl.world.gridmap import GridMap
from explorl.world.landmarks import LandmarkConfig, Landmarks, place_landmarks
from explorl.world.layout import Layout, low_texture_mask, rasterise
from explorl.world.map_io import as_ground_truth, load_map


@dataclass(eq=False)
class World:
    name: str
    truth: GridMap
    """ground truth: 0 free, 100 solid (unknown cells of an imported map are solid)"""
    landmarks: Landmarks
    spawn: Pose2 = field(default_factory=lambda: Pose2(0.0, 0.0, 0.0))
    layout: Layout | None = None
    source: str = ""
    """where the world came from (builtin name, generator spec or file path)"""
    start_source: str = "world"
    """'world' (a layout's spawn), 'default' (:func:`default_start` of a map file) or 'given'"""
    _clearance_tiles: dict[tuple[int, int], np.ndarray] = field(default_factory=dict, repr=False)

    @cached_property
    def solid(self) -> np.ndarray:
        """uint8 [H, W], nonzero at solid cells (anything not free), for ray casting: the truth's own bytes
        viewed as uint8 (free is 0 in both), not a copy of them (64 MB on a 8,000-cell-square world)."""
        return np.ascontiguousarray(self.truth.data).view(np.uint8)

    @cached_property
    def clearance(self) -> np.ndarray:
        """Distance from each cell centre to the nearest solid cell's boundary [m] (0 in solid cells)."""
        return self.truth.clearance_m()

    def clearance_at(self, x: float, y: float) -> float:
        """Clearance of the cell holding (x, y) [m], as :attr:`clearance` up to ``CLEARANCE_CAP_M``
        (more reads as the cap); 0 outside the map. Computed per tile of the truth on first use (the
        robot's collision test), so a big world does not hold a float per cell of the whole map."""
        cell = self.truth.cell_index(x, y)
        if cell is None:
            return 0.0
        ix, iy = cell
        key = (ix // CLEARANCE_TILE, iy // CLEARANCE_TILE)
        tile = self._clearance_tiles.get(key)
        if tile is None:
            if not self.has_solid:  # no solid cell anywhere: scipy's EDT of it, as :attr:`clearance`
                return float(min(self.clearance[iy, ix], CLEARANCE_CAP_M))
            tile = self._clearance_tiles[key] = _clearance_tile(self.truth, *key)
        return float(tile[iy - key[1] * CLEARANCE_TILE, ix - key[0] * CLEARANCE_TILE])

    @cached_property
    def has_solid(self) -> bool:
        """whether any cell of the truth is not free"""
        return bool((self.truth.data != CellState.FREE).any())

    def reachable_free(self, robot_radius_m: float = 0.0) -> np.ndarray:
        """Free cells connected to the spawn (4-connectivity) through cells with clearance >= radius.

        With ``robot_radius_m = 0`` this is the free space reachable from the start; a positive radius
        gives the robot's configuration space.
        """
        cell = self.truth.cell_index(self.spawn.x, self.spawn.y)
        if cell is None:
            return np.zeros(self.truth.data.shape, dtype=np.bool_)
        if robot_radius_m > 0:
            return flood_fill(self.clearance >= robot_radius_m, cell[0], cell[1])
        return flood_fill(self.truth.data, cell[0], cell[1], value=CellState.FREE)

    def free_area_m2(self) -> float:
        return self.truth.free_area_m2()

    def reachable_area_m2(self) -> float:
        """Free space reachable from the spawn [m^2] (the budget rule's and coverage's reference)."""
        return float(np.count_nonzero(self.reachable_free(0.0))) * self.truth.resolution**2

    def with_start(self, pose: Pose2) -> World:
        """The same world with another start (checked against the robot radius)."""
        from dataclasses import replace

        w = replace(self, spawn=pose, start_source="given")
        check_start(w, pose)
        return w


@nb.njit(cache=True, nogil=True)
def _fill(cells: np.ndarray, value: int, sx: int, sy: int, out: np.ndarray) -> None:
    h, w = cells.shape
    stack = np.empty(4096, dtype=np.int64)
    stack[0] = sy * w + sx
    n = 1
    while n > 0:
        n -= 1
        y = stack[n] // w
        x = stack[n] - y * w
        if out[y, x] or cells[y, x] != value:
            continue
        xl = x
        while xl > 0 and cells[y, xl - 1] == value and not out[y, xl - 1]:
            xl -= 1
        xr = x
        while xr < w - 1 and cells[y, xr + 1] == value and not out[y, xr + 1]:
            xr += 1
        for i in range(xl, xr + 1):
            out[y, i] = True
        for ny in (y - 1, y + 1):
            if ny < 0 or ny >= h:
                continue
            inside = False
            for i in range(xl, xr + 1):
                open_ = cells[ny, i] == value and not out[ny, i]
                if open_ and not inside:
                    if n == stack.shape[0]:
                        grown = np.empty(2 * n, dtype=np.int64)
                        grown[:n] = stack
                        stack = grown
                    stack[n] = ny * w + i
                    n += 1
                inside = open_


def flood_fill(ok: np.ndarray, x: int, y: int, value: int | None = None) -> np.ndarray:
    """The 4-connected part of ``ok`` holding cell (x, y) (``ndimage.label``'s component of it, in a
    bool array and a small stack of row spans instead of a label per cell). With ``value``, the part of
    the cells equal to it (``ok`` an integer grid, e.g. the truth's free cells: no mask of the whole
    map)."""
    out = np.zeros(ok.shape, dtype=np.bool_)
    if value is None:
        ok = np.ascontiguousarray(ok, dtype=np.bool_)
        if ok[y, x]:
            _fill(ok.view(np.uint8), 1, int(x), int(y), out)
    elif ok[y, x] == value:
        _fill(np.ascontiguousarray(ok), int(value), int(x), int(y), out)
    return out


CLEARANCE_TILE = 128
"""cells per side of a tile of :meth:`World.clearance_at`"""
CLEARANCE_CAP_M = 1.0
""":meth:`World.clearance_at` is exact below this and reads this above it [m] (a tile is computed with
this much of the truth around it)"""


def _clearance_tile(truth: GridMap, tx: int, ty: int) -> np.ndarray:
    """Clearance [m] of tile (tx, ty) (float64 [T, T], edge tiles smaller), capped at CLEARANCE_CAP_M:
    the capped clearance of the tile plus a halo of the cap, so every value below the cap is the whole
    map's."""
    t, halo = CLEARANCE_TILE, int(np.ceil(CLEARANCE_CAP_M / truth.resolution)) + 1
    x0, y0 = tx * t, ty * t
    x1, y1 = min(x0 + t, truth.width), min(y0 + t, truth.height)
    wx0, wy0 = max(x0 - halo, 0), max(y0 - halo, 0)
    win = truth.window(wx0, wy0, x1 + halo, y1 + halo)
    return win.clearance_m(cap_m=CLEARANCE_CAP_M)[y0 - wy0 : y1 - wy0, x0 - wx0 : x1 - wx0]


START_MARGIN_M = 0.1
"""the default start keeps this much more than the robot radius from every solid cell [m]"""
START_ROOM_M = (1.0, 0.5)
"""clearances [m] the default start asks for, in turn, when the map's origin is not a free place to
start: the first that some cell of the robot's main free space has"""


def default_start(
    truth: GridMap,
    robot_radius_m: float | None = None,
    margin_m: float = START_MARGIN_M,
    cells: int = 1 << 20,
) -> Pose2:
    """The start a map file gets when none is given; yaw 0. Deterministic; raises MapFormatError when
    no cell has the robot radius + ``margin_m`` of clearance.

    The robot's main free space is the largest connected region of cells with clearance >= robot radius
    + ``margin_m`` (not a closet or a speck outside the walls). When the map's origin lies in it with
    at least the last of :data:`START_ROOM_M` (0.5 m) of clearance (where a map built by a robot has the
    robot's start, away from the walls), the start is the cell nearest the origin. Otherwise (a drawn
    floor plan whose origin is in a wall or outside, or an origin against a wall) it is the cell of
    the main free space nearest the origin with at least :data:`START_ROOM_M` of clearance (1 m, else
    0.5 m, else the least): the cell nearest the origin with only the least clearance lies against a
    wall, where the camera's first landmarks are a hand's breadth away and hold the map's heading
    poorly (on eb_loop_with_corridor the whole map then ended 2-5 degrees turned in 7 of 10 runs). The
    region is searched ``cells`` at a time (a whole-map clearance and coordinate arrays were GBs on a
    4,000 x 4,000-cell map)."""
    r = (robot_radius_m if robot_radius_m is not None else RobotConfig().radius_m) + margin_m
    ok = _clearance_at_least(truth, r)
    labels, n = ndimage.label(ok)
    del ok
    if n == 0:
        raise MapFormatError("map", "start", f"no free cell has {r:.2f} m of clearance for the robot")
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    main = int(np.argmax(sizes))
    origin = truth.cell_index(0.0, 0.0)
    if (
        origin is None
        or labels[origin[1], origin[0]] != main
        or not _clearance_at_cell(truth, origin[0], origin[1], START_ROOM_M[-1])
    ):
        for room in START_ROOM_M:
            if room <= r:
                break
            roomy = _clearance_at_least(truth, room)
            roomy &= labels == main
            if roomy.any():
                return _nearest_origin(truth, roomy, cells)
            del roomy
    return _nearest_origin(truth, labels == main, cells)


def _clearance_at_least(truth: GridMap, r: float) -> np.ndarray:
    """bool [H, W]: clearance >= ``r``, in bounded memory."""
    if (truth.data != CellState.FREE).any():
        return truth.clearance_m(cap_m=r + truth.resolution, at_least=r)  # exact: the cap lies above r
    return truth.clearance_m() >= r  # no solid cell: scipy's EDT of it, as World.clearance reads it


def _clearance_at_cell(truth: GridMap, ix: int, iy: int, r: float) -> bool:
    """Whether cell (ix, iy) has clearance >= ``r``: the capped clearance of a window around it with a
    halo of the cap (exact, as :func:`_clearance_at_least` of the whole map reads it)."""
    h = int(np.ceil((r + truth.resolution) / truth.resolution)) + 2
    win = truth.window(ix - h, iy - h, ix + h + 1, iy + h + 1)
    return bool(_clearance_at_least(win, r)[iy - max(iy - h, 0), ix - max(ix - h, 0)])


def _nearest_origin(truth: GridMap, mask: np.ndarray, cells: int) -> Pose2:
    """The cell of ``mask`` (not empty) nearest the map frame's origin, yaw 0: in row-major order, block
    by block, the first with the least hypot(x, y) + 1e-9 x (its rank in that order), as np.argmin over
    all of them at once."""
    best, offset = (math.inf, 0.0, 0.0), 0
    for r0, r1 in truth.row_blocks(cells):  # ``cells`` per block
        iy, ix = np.nonzero(mask[r0:r1])
        if not len(ix):
            continue
        x, y = truth.cell_to_world(ix, iy + r0)
        v = np.hypot(x, y) + 1e-9 * (offset + np.arange(len(x)))
        k = int(np.argmin(v))
        if v[k] < best[0]:
            best = (float(v[k]), float(x[k]), float(y[k]))
        offset += len(x)
    return Pose2(best[1], best[2], 0.0)


def check_start(
    world: World, pose: Pose2, robot_radius_m: float | None = None, source: str | Path = ""
) -> None:
    """Raise MapFormatError when the robot's footprint at ``pose`` touches a solid cell."""
    r = robot_radius_m if robot_radius_m is not None else RobotConfig().radius_m
    clear = world.clearance_at(pose.x, pose.y)
    if world.truth.value_at(pose.x, pose.y) != CellState.FREE or clear < r:
        raise MapFormatError(
            source or world.name,
            "start",
            f"start pose ({pose.x:.2f}, {pose.y:.2f}) has {clear:.2f} m of clearance, "
            f"the robot needs {r:.2f} m",
        )


def validate_world(world: World, source: str | Path) -> None:
    """Raise MapFormatError when the world has no free cell or the robot does not fit at its spawn."""
    if not world.truth.free.any():
        raise MapFormatError(source, "image", "the map has no free cell")
    check_start(world, world.spawn, source=source)


def world_from_layout(
    layout: Layout, seed: int = 0, resolution: float = 0.05, landmark_config: LandmarkConfig | None = None
) -> World:
    truth = rasterise(layout, resolution)
    low = low_texture_mask(layout, truth) if layout.low_texture else None
    world = World(
        name=layout.name,
        truth=truth,
        landmarks=place_landmarks(truth, seed, landmark_config, low),
        spawn=layout.spawn,
        layout=layout,
        source=layout.name,
    )
    validate_world(world, layout.name)
    trim()  # the raster's blocks, masks and checks freed what a big world's cells cost several times over
    return world


def world_from_map_file(
    path: str | Path,
    seed: int = 0,
    spawn: Pose2 | None = None,
    landmark_config: LandmarkConfig | None = None,
    name: str | None = None,
) -> World:
    """A world from any map_server YAML; unknown cells are solid; without ``spawn`` the start is
    :func:`default_start` (``world.start_source`` says which)."""
    path = Path(path)
    grid, _ = load_map(path)
    truth = as_ground_truth(grid)
    if spawn is None:
        try:
            spawn, how = default_start(truth), "default"
        except MapFormatError as exc:
            raise MapFormatError(path, "start", exc.detail) from None
    else:
        how = "given"
    world = World(
        name=name or (path.parent.name if path.stem == "map" and path.parent.name else path.stem),
        truth=truth,
        landmarks=place_landmarks(truth, seed, landmark_config),
        spawn=spawn,
        source=str(path),
        start_source=how,
    )
    validate_world(world, path)
    return world


def require_free(world: World, pose: Pose2, what: str = "pose") -> None:
    if world.truth.value_at(pose.x, pose.y) != CellState.FREE:
        raise ExplorlError(f"{world.name}: {what} ({pose.x:.2f}, {pose.y:.2f}) is not in free space")
