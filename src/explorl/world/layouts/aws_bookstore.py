"""AWS RoboMaker bookstore world, as a vector layout [m].

Authored from the world's occupancy map (0.05 m, origin (-10, -10)). The store is built about 2° off
the map axes, so its shapes are written in a "store frame" and rotated by ``STORE_YAW_RAD`` about the
spawn. An L-shaped sales floor (the north-east corner is outside the store) with a D-shaped display
desk, book shelves forming narrow aisles, and two café areas of tables and chairs. Known extent
x -8.00..7.55, y -7.35..7.50; ~155 m^2 free. The robot spawns at (0, 0, 0) in the middle aisle.
"""

from __future__ import annotations

import math

from explorl.core.types import Pose2
from explorl.world.layout import Item, Layout
from explorl.world.shapes import Circle, Polygon, Rect, Shape, rotate_shape

STORE_YAW_RAD = math.radians(-2.0)
"""rotation of the store frame in the world frame [rad]"""

_FLOOR_STORE: tuple[Shape, ...] = (
    Polygon(
        (
            (-7.72, -6.50),
            (-6.00, -6.70),
            (7.10, -6.72),
            (7.10, 2.35),
            (2.22, 2.35),
            (2.22, 7.12),
            (-7.72, 7.12),
        )
    ),
)

_SHELVES_STORE: tuple[tuple[str, Shape], ...] = (
    ("display_desk_round", Circle(1.32, 5.07, 1.43)),
    ("display_desk_back", Rect(1.32, 3.64, 1.92, 6.50)),
    ("shelf_n_1", Rect(0.47, 0.49, 3.76, 1.33)),
    ("shelf_n_2", Rect(-4.30, 0.52, -0.69, 1.22)),
    ("shelf_n_3", Rect(-4.30, 2.74, -0.71, 3.58)),
    ("shelf_long_w", Rect(-6.85, -5.60, -6.01, -2.13)),
    ("shelf_long_c", Rect(-1.30, -5.72, -0.46, -2.22)),
    ("shelf_s_1", Rect(-3.12, -5.39, -2.45, -3.86)),
    ("shelf_s_2", Rect(0.87, -5.47, 1.57, -3.95)),
    ("shelf_m_1", Rect(-3.07, -2.14, -2.34, -0.60)),
    ("shelf_m_2", Rect(0.90, -2.16, 1.55, -0.62)),
    ("table_display_1", Rect(-5.23, -5.08, -4.32, -4.13)),
    ("table_display_2", Rect(2.28, -5.19, 3.22, -4.23)),
    ("table_display_3", Rect(-5.15, -1.62, -4.21, -0.71)),
    ("table_display_4", Rect(2.26, -1.71, 3.10, -0.80)),
    ("cashier_desk", Rect(5.18, -5.66, 5.99, -4.76)),
)


def _cafe(cx: float, cy: float, dx: float, dy: float, tag: str) -> list[tuple[str, Shape]]:
    """A table post with four two-legged chairs around it (store frame)."""
    items: list[tuple[str, Shape]] = [(f"cafe_{tag}_table", Rect(cx - 0.1, cy - 0.1, cx + 0.1, cy + 0.1))]
    for i, (sx, sy) in enumerate(((-1, -1), (1, -1), (-1, 1), (1, 1))):
        for j, off in enumerate((-0.17, 0.17)):
            lx, ly = cx + sx * dx + off, cy + sy * dy
            items.append((f"cafe_{tag}_chair{i}_leg{j}", Rect(lx - 0.05, ly - 0.05, lx + 0.05, ly + 0.05)))
    return items


_CAFES_STORE = [
    *_cafe(5.44, -3.89, 1.0, 0.7, "e1"),
    *_cafe(5.38, -2.33, 1.0, 0.7, "e2"),
    *_cafe(5.35, -0.71, 1.0, 0.7, "e3"),
    *_cafe(-5.54, 1.11, 0.7, 0.7, "w1"),
    *_cafe(-5.59, 2.61, 0.7, 0.7, "w2"),
    *_cafe(-5.60, 4.19, 0.7, 0.7, "w3"),
]

_LOW_TEXTURE_STORE: tuple[Shape, ...] = (
    Rect(-7.90, 6.90, 2.40, 7.30),  # north wall
    Rect(2.00, 2.20, 2.40, 7.30),  # wall behind the display desk
)

_ROUTE_STORE = (
    (0.0, 0.0),
    (0.2, -6.1),
    (-7.2, -6.1),
    (-7.2, 6.5),
    (-1.0, 6.7),
    (-0.3, 4.0),
    (-0.3, 2.0),
    (6.5, 1.9),
    (4.1, 1.9),
    (4.1, 0.3),
    (3.6, -0.3),
    (3.6, -6.1),
    (0.2, -6.1),
    (0.2, 0.0),
    (0.0, 0.0),
)


def _to_world(shape: Shape) -> Shape:
    return rotate_shape(shape, STORE_YAW_RAD)


def aws_bookstore() -> Layout:
    c, s = math.cos(STORE_YAW_RAD), math.sin(STORE_YAW_RAD)
    return Layout(
        name="aws_bookstore",
        floor=tuple(_to_world(sh) for sh in _FLOOR_STORE),
        obstacles=tuple(Item(name, _to_world(sh)) for name, sh in (*_SHELVES_STORE, *_CAFES_STORE)),
        spawn=Pose2(0.0, 0.0, 0.0),
        low_texture=tuple(_to_world(sh) for sh in _LOW_TEXTURE_STORE),
        route=tuple((round(c * x - s * y, 4), round(s * x + c * y, 4)) for x, y in _ROUTE_STORE),
    )
