"""Seeded procedural world generators: ``house``, ``office``, ``bookstore``, ``maze``, ``floorplan``.

Each returns a :class:`Layout` whose spawn is (0, 0, 0) (shapes are shifted so), whose free space is one
connected piece, and whose robot configuration space (clearance >= ``robot_radius_m``) is connected
and contains the spawn: furniture that would cut a room off is dropped. Sizes are in metres.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from scipy import ndimage

from explorl.core.errors import ConfigError
from explorl.core.rng import make_rng
from explorl.core.types import CellState, Pose2
from explorl.world.gridmap import GridMap
from explorl.world.layout import Item, Layout, rasterise
from explorl.world.shapes import Circle, Rect, Shape, translate_shape
from explorl.world.world import flood_fill

WALL_M = 0.12
DOOR_M = 0.9


@dataclass(frozen=True)
class GeneratorParams:
    width_m: float = 12.0
    """outer width of the world [m]"""
    height_m: float = 9.0
    """outer height of the world [m]"""
    furniture: float = 1.0
    """furniture amount multiplier (0 = empty rooms)"""
    robot_radius_m: float = 0.15
    """robot radius used for the connectivity guarantee [m]"""
    resolution: float = 0.05
    """raster resolution used to check connectivity [m]"""

    def __post_init__(self) -> None:
        if self.width_m < 4 or self.height_m < 4:
            raise ConfigError("GeneratorParams: width_m and height_m must be >= 4")


DEFAULT_SIZES: dict[str, tuple[float, float]] = {
    "house": (12.0, 9.0),
    "office": (16.0, 10.0),
    "bookstore": (14.0, 12.0),
    "maze": (11.2, 8.4),
    "floorplan": (16.0, 12.0),
}
"""each generator's outer width and height [m] when no size is given (``GEN:SEED@WxH`` sets one)"""


# -- helpers --------------------------------------------------------------------------------------------
def _wall_with_doors(x0: float, y0: float, x1: float, y1: float, doors: list[float]) -> list[Rect]:
    """A straight wall from (x0, y0) to (x1, y1) (axis-aligned) with door gaps centred at ``doors``."""
    h = WALL_M / 2
    horizontal = abs(y1 - y0) < 1e-9
    a0, a1 = (x0, x1) if horizontal else (y0, y1)
    cuts = sorted(doors)
    pieces, start = [], a0
    for c in cuts:
        if c - DOOR_M / 2 > start:
            pieces.append((start, c - DOOR_M / 2))
        start = c + DOOR_M / 2
    if start < a1:
        pieces.append((start, a1))
    if horizontal:
        return [Rect(p, y0 - h, q, y0 + h) for p, q in pieces]
    return [Rect(x0 - h, p, x0 + h, q) for p, q in pieces]


def _free_one_piece(grid: GridMap) -> bool:
    """Whether the free cells of ``grid`` are one 4-connected region (and there are some)."""
    free = grid.data == CellState.FREE
    n_free = int(np.count_nonzero(free))
    if n_free == 0:
        return False
    first = int(np.argmax(free.ravel()))
    return int(np.count_nonzero(flood_fill(free, first % grid.width, first // grid.width))) == n_free


def _cspace_connected(layout: Layout, radius: float, resolution: float) -> bool:
    """Whether the free space is one 4-connected region and the robot's configuration space one region
    (crumbs of <= 0.05 m^2 aside) that holds the spawn."""
    grid = rasterise(layout, resolution)
    if not _free_one_piece(grid):
        return False
    cspace = grid.clearance_m(cap_m=radius + resolution, at_least=radius)  # exact: the cap is above it
    cell = grid.cell_index(layout.spawn.x, layout.spawn.y)
    if cell is None or not cspace[cell[1], cell[0]]:
        return False
    # no second configuration-space region larger than a crumb: nothing the robot could enter is cut off
    rest = cspace & ~flood_fill(cspace, cell[0], cell[1])
    if np.count_nonzero(rest) * resolution**2 <= 0.05:
        return True
    rows, cols = np.flatnonzero(rest.any(axis=1)), np.flatnonzero(rest.any(axis=0))
    labels, n = ndimage.label(rest[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1])
    sizes = np.bincount(labels.ravel(), minlength=n + 1)[1:] * resolution**2
    return not bool(sizes.max() > 0.05)


def _finish(
    name: str,
    floor: list[Shape],
    walls: list[Shape],
    furniture: list[Item],
    spawn_xy: tuple[float, float],
    params: GeneratorParams,
    low_texture: list[Shape] | None = None,
) -> Layout:
    """Shift so the spawn is the origin, then drop furniture until the configuration space is connected.
    A size other than the generator's default is part of the name (``house:7@18x12``)."""
    kind = name.split(":", 1)[0]
    if (params.width_m, params.height_m) != DEFAULT_SIZES.get(kind, (params.width_m, params.height_m)):
        name += f"@{params.width_m:g}x{params.height_m:g}"
    dx, dy = -spawn_xy[0], -spawn_xy[1]
    layout = Layout(
        name=name,
        floor=tuple(translate_shape(s, dx, dy) for s in floor),
        walls=tuple(translate_shape(s, dx, dy) for s in walls),
        obstacles=tuple(Item(it.name, translate_shape(it.shape, dx, dy)) for it in furniture),
        spawn=Pose2(0.0, 0.0, 0.0),
        low_texture=tuple(translate_shape(s, dx, dy) for s in (low_texture or [])),
    )
    items = list(layout.obstacles)
    while not _cspace_connected(layout, params.robot_radius_m, params.resolution):
        if not items:
            raise RuntimeError(f"generator {name}: structure without furniture is not connected")
        items.pop()
        layout = replace(layout, obstacles=tuple(items))
    return layout


def _furnish_room(
    rng: np.random.Generator, room: Rect, doors: list[tuple[float, float]], amount: float, tag: str
) -> list[Item]:
    """A few pieces against the walls of ``room`` plus maybe a round table, clear of the doors."""
    items: list[Item] = []
    w, h = room.xmax - room.xmin, room.ymax - room.ymin
    n = rng.poisson(1.5 * amount * min(1.0, w * h / 12.0))
    m = WALL_M / 2 + 0.02
    for k in range(int(n)):
        length = rng.uniform(0.6, min(2.0, 0.6 * max(w, h)))
        depth = rng.uniform(0.35, 0.8)
        side = int(rng.integers(4))
        if side in (0, 1):  # along the south / north wall
            if length > w - 2 * m:
                continue
            x0 = rng.uniform(room.xmin + m, room.xmax - m - length)
            y0 = room.ymin + m if side == 0 else room.ymax - m - depth
            shape: Shape = Rect(x0, y0, x0 + length, y0 + depth)
        else:
            if length > h - 2 * m:
                continue
            y0 = rng.uniform(room.ymin + m, room.ymax - m - length)
            x0 = room.xmin + m if side == 2 else room.xmax - m - depth
            shape = Rect(x0, y0, x0 + depth, y0 + length)
        bx0, by0, bx1, by1 = shape.bbox()
        if any(bx0 - 1.0 < px < bx1 + 1.0 and by0 - 1.0 < py < by1 + 1.0 for px, py in doors):
            continue
        items.append(Item(f"{tag}_piece{k}", shape))
    if w > 3.0 and h > 3.0 and rng.random() < 0.5 * amount:
        r = rng.uniform(0.25, 0.45)
        cx = rng.uniform(room.xmin + 1.2, room.xmax - 1.2)
        cy = rng.uniform(room.ymin + 1.2, room.ymax - 1.2)
        items.append(Item(f"{tag}_table", Circle(cx, cy, r)))
    return items


def _spawn_in(room: Rect, items: list[Item], rng: np.random.Generator) -> tuple[float, float]:
    """A spawn point in ``room`` at least 0.5 m from its furniture."""
    for _ in range(200):
        x = rng.uniform(room.xmin + 0.6, room.xmax - 0.6)
        y = rng.uniform(room.ymin + 0.6, room.ymax - 0.6)
        pts = np.array([[x, y]])
        if not any(bool(_grow(it.shape, 0.5).contains(pts[:, 0], pts[:, 1])[0]) for it in items):
            return round(x, 2), round(y, 2)
    return round((room.xmin + room.xmax) / 2, 2), round((room.ymin + room.ymax) / 2, 2)


def _grow(shape: Shape, d: float) -> Shape:
    if isinstance(shape, Rect):
        return Rect(shape.xmin - d, shape.ymin - d, shape.xmax + d, shape.ymax + d)
    if isinstance(shape, Circle):
        return Circle(shape.cx, shape.cy, shape.r + d)
    x0, y0, x1, y1 = shape.bbox()
    return Rect(x0 - d, y0 - d, x1 + d, y1 + d)


def _meets_door(c: float, vertical: bool, r: Rect, doors: list[tuple[float, float]]) -> bool:
    """Whether a wall at ``c`` across ``r`` would end in a door of one of the two walls it meets."""
    ends = (r.ymin, r.ymax) if vertical else (r.xmin, r.xmax)
    for dx, dy in doors:
        along, across = (dx, dy) if vertical else (dy, dx)
        if abs(c - along) <= DOOR_M and any(abs(across - e) < 0.1 for e in ends):
            return True
    return False


# -- house: binary space partition into rooms, one door per partition wall --------------------------------
def house(seed: int, params: GeneratorParams | None = None) -> Layout:
    p = params or GeneratorParams()
    rng = make_rng(seed, "generator", "house")
    outer = Rect(0.0, 0.0, p.width_m, p.height_m)
    rooms: list[Rect] = []
    walls: list[Shape] = []
    doors: list[tuple[float, float]] = []
    min_room = 2.6

    def split(r: Rect, depth: int) -> None:
        w, h = r.xmax - r.xmin, r.ymax - r.ymin
        can_v, can_h = w >= 2 * min_room, h >= 2 * min_room
        if depth > 4 or not (can_v or can_h) or (depth >= 2 and rng.random() < 0.3):
            rooms.append(r)
            return
        if can_v and can_h:
            vertical = (w >= h) if rng.random() < 0.8 else bool(rng.random() < 0.5)
        else:
            vertical = can_v
        # keep the new wall clear of doors already cut into the walls it meets
        lo, hi = (r.xmin, r.xmax) if vertical else (r.ymin, r.ymax)
        for _ in range(20):
            c = rng.uniform(lo + min_room, hi - min_room)
            if not _meets_door(c, vertical, r, doors):
                break
        else:
            rooms.append(r)
            return
        c = round(c, 2)
        if vertical:
            door = round(rng.uniform(r.ymin + 0.8, r.ymax - 0.8), 2)
            walls.extend(_wall_with_doors(c, r.ymin, c, r.ymax, [door]))
            doors.append((c, door))
            split(Rect(r.xmin, r.ymin, c, r.ymax), depth + 1)
            split(Rect(c, r.ymin, r.xmax, r.ymax), depth + 1)
        else:
            door = round(rng.uniform(r.xmin + 0.8, r.xmax - 0.8), 2)
            walls.extend(_wall_with_doors(r.xmin, c, r.xmax, c, [door]))
            doors.append((door, c))
            split(Rect(r.xmin, r.ymin, r.xmax, c), depth + 1)
            split(Rect(r.xmin, c, r.xmax, r.ymax), depth + 1)

    split(outer, 0)
    furniture: list[Item] = []
    for i, room in enumerate(rooms):
        furniture += _furnish_room(rng, room, doors, p.furniture, f"room{i}")
    start_room = rooms[int(rng.integers(len(rooms)))]
    spawn = _spawn_in(start_room, furniture, rng)
    return _finish(f"house:{seed}", [outer], walls, furniture, spawn, p)


# -- office: a corridor with rooms on both sides ---------------------------------------------------------
def office(seed: int, params: GeneratorParams | None = None) -> Layout:
    p = params or GeneratorParams(*DEFAULT_SIZES["office"])
    rng = make_rng(seed, "generator", "office")
    outer = Rect(0.0, 0.0, p.width_m, p.height_m)
    corridor_w = rng.uniform(1.6, 2.4)
    cy = rng.uniform(0.35, 0.65) * p.height_m
    c0, c1 = cy - corridor_w / 2, cy + corridor_w / 2
    walls: list[Shape] = []
    doors: list[tuple[float, float]] = []
    rooms: list[Rect] = []
    for y_wall, y_lo, y_hi in ((c0, 0.0, c0), (c1, c1, p.height_m)):
        if y_hi - y_lo < 2.0:
            continue
        xs = [0.0]
        while xs[-1] < p.width_m - 2.5:
            xs.append(min(p.width_m, xs[-1] + rng.uniform(2.5, 4.5)))
        if p.width_m - xs[-1] < 2.0:
            xs[-1] = p.width_m
        else:
            xs.append(p.width_m)
        wall_doors = []
        for a, b in itertools.pairwise(xs):
            rooms.append(Rect(a, y_lo, b, y_hi))
            d = round(rng.uniform(a + 0.7, b - 0.7), 2)
            wall_doors.append(d)
            doors.append((d, y_wall))
        walls.extend(_wall_with_doors(0.0, y_wall, p.width_m, y_wall, wall_doors))
        for x in xs[1:-1]:
            walls.append(Rect(x - WALL_M / 2, y_lo, x + WALL_M / 2, y_hi))
    furniture: list[Item] = []
    for i, room in enumerate(rooms):
        furniture += _furnish_room(rng, room, doors, p.furniture, f"office{i}")
    spawn = (round(rng.uniform(1.0, p.width_m - 1.0), 2), round(cy, 2))
    return _finish(f"office:{seed}", [outer], walls, furniture, spawn, p)


# -- bookstore: rows of shelves with aisles and cross-aisles ----------------------------------------------
def bookstore(seed: int, params: GeneratorParams | None = None) -> Layout:
    p = params or GeneratorParams(*DEFAULT_SIZES["bookstore"])
    rng = make_rng(seed, "generator", "bookstore")
    outer = Rect(0.0, 0.0, p.width_m, p.height_m)
    shelves: list[Item] = []
    aisle = rng.uniform(1.0, 1.5)
    depth = rng.uniform(0.5, 0.8)
    y = 1.5
    row = 0
    while y + depth < p.height_m - 1.5:
        x = 1.2
        seg = 0
        while x < p.width_m - 1.2:
            length = rng.uniform(2.0, 4.0)
            x_end = min(x + length, p.width_m - 1.2)
            if x_end - x > 0.8 and rng.random() > 0.1 * p.furniture:
                shelves.append(Item(f"shelf_r{row}_{seg}", Rect(x, y, x_end, y + depth)))
            x = x_end + rng.uniform(1.0, 1.6)  # cross-aisle
            seg += 1
        y += depth + aisle
        row += 1
    spawn = (round(p.width_m / 2, 2), 0.75)
    return _finish(f"bookstore:{seed}", [outer], [], shelves, spawn, p)


# -- maze: recursive backtracker on a cell grid, with a few extra openings for loops ----------------------
def maze(seed: int, params: GeneratorParams | None = None, cell_m: float = 1.4) -> Layout:
    p = params or GeneratorParams(*DEFAULT_SIZES["maze"])
    rng = make_rng(seed, "generator", "maze")
    nx, ny = max(2, int(p.width_m // cell_m)), max(2, int(p.height_m // cell_m))
    visited = np.zeros((ny, nx), dtype=bool)
    # open[y, x, 0] = wall east of cell open, open[y, x, 1] = wall north of cell open
    open_e = np.zeros((ny, nx), dtype=bool)
    open_n = np.zeros((ny, nx), dtype=bool)
    stack = [(0, 0)]
    visited[0, 0] = True
    while stack:
        cx, cy = stack[-1]
        nbrs = [
            (cx + dx, cy + dy)
            for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if 0 <= cx + dx < nx and 0 <= cy + dy < ny and not visited[cy + dy, cx + dx]
        ]
        if not nbrs:
            stack.pop()
            continue
        nx_, ny_ = nbrs[int(rng.integers(len(nbrs)))]
        if nx_ > cx:
            open_e[cy, cx] = True
        elif nx_ < cx:
            open_e[cy, nx_] = True
        elif ny_ > cy:
            open_n[cy, cx] = True
        else:
            open_n[ny_, cx] = True
        visited[ny_, nx_] = True
        stack.append((nx_, ny_))
    open_e |= rng.random(open_e.shape) < 0.08
    open_n |= rng.random(open_n.shape) < 0.08
    h = WALL_M / 2
    walls: list[Shape] = []
    for yy in range(ny):
        for xx in range(nx):
            x1, y1 = (xx + 1) * cell_m, (yy + 1) * cell_m
            if xx < nx - 1 and not open_e[yy, xx]:
                walls.append(Rect(x1 - h, yy * cell_m - h, x1 + h, y1 + h))
            if yy < ny - 1 and not open_n[yy, xx]:
                walls.append(Rect(xx * cell_m - h, y1 - h, x1 + h, y1 + h))
    outer = Rect(0.0, 0.0, nx * cell_m, ny * cell_m)
    spawn = (round(cell_m / 2, 2), round(cell_m / 2, 2))
    return _finish(f"maze:{seed}", [outer], walls, [], spawn, p)


def _floorplan(seed: int, params: GeneratorParams | None = None) -> Layout:
    """:func:`explorl.world.floorplan.floorplan`, in its own module, which builds on this one's helpers
    (so it is imported on first use)."""
    from explorl.world.floorplan import floorplan

    return floorplan(seed, params)


GENERATORS: dict[str, Callable[..., Layout]] = {
    "house": house,
    "office": office,
    "bookstore": bookstore,
    "maze": maze,
    "floorplan": _floorplan,
}


@functools.lru_cache(maxsize=64)
def generate(kind: str, seed: int, params: GeneratorParams | None = None) -> Layout:
    """The layout of generator ``kind`` at ``seed`` (and ``params``). Kept for the process's next 64
    distinct calls: a layout is immutable and the same for every call, and building one re-checks its
    configuration space (two distance transforms and flood fills of its raster, ~65 ms for 1,500 m^2),
    which every episode on a generated world repeated."""
    if kind not in GENERATORS:
        raise ConfigError(f"unknown generator {kind!r}; choose from {', '.join(GENERATORS)}")
    return GENERATORS[kind](seed, params)
