"""AWS RoboMaker small house world, as a vector layout [m].

Authored from the world's occupancy map (0.05 m, origin (-12.5, -12.5)): three wings - the west living
and dining room, the central kitchen and hall, the east lounge - joined by a doorway (y -2.75..0.55) and
a wide opening (y -4.35..1.95). Known extent x -9.35..9.50, y -5.75..5.55; ~158 m^2 free. The robot
spawns at (0, 0, 0) in the central hall. Furniture interiors are solid here (unknown in the map).
"""

from __future__ import annotations

from explorl.core.types import Pose2
from explorl.world.layout import Item, Layout
from explorl.world.shapes import Circle, Polygon, Rect

# rooms (union = floor before walls and furniture)
_FLOOR = (
    Rect(-9.30, -5.50, -2.55, 3.10),  # west wing: living + dining
    Rect(-2.55, -5.45, 4.65, 3.10),  # central hall and kitchen
    Rect(-2.30, 3.10, 4.65, 5.45),  # central hall, north part
    Rect(4.65, -5.45, 9.30, 3.10),  # east lounge
)

_WALLS = (
    # west wing: window bays on the west wall, two wall pillars on the north wall
    Rect(-9.30, -1.00, -9.15, -0.35),
    Rect(-9.30, 0.80, -9.15, 1.40),
    Rect(-8.10, 2.60, -7.35, 3.10),
    Rect(-4.80, 2.60, -4.00, 3.10),
    # west | central partition, doorway y -2.75 .. 0.55
    Rect(-2.70, -5.50, -2.40, -2.75),
    Rect(-2.70, 0.55, -2.40, 3.10),
    Rect(-2.55, 3.10, -2.30, 5.45),
    # central south wall recess (built-in cabinet)
    Rect(-0.40, -5.50, 2.05, -4.90),
    # central | east partition, opening y -4.35 .. 1.95
    Rect(4.60, 1.95, 4.95, 3.10),
    Rect(4.60, -5.50, 4.95, -4.35),
)


def _legs(points: tuple[tuple[float, float], ...], size: float = 0.1) -> tuple[Rect, ...]:
    h = size / 2
    return tuple(Rect(x - h, y - h, x + h, y + h) for x, y in points)


_OBSTACLES = (
    Item("dining_table", Rect(-7.20, 1.00, -5.10, 3.05)),
    Item("fridge", Rect(-3.45, 1.95, -2.80, 3.00)),
    Item("tv_bench", Rect(-8.40, -1.65, -3.85, -1.40)),
    Item("tv_bench_stand", Rect(-6.50, -1.70, -5.90, -1.40)),
    Item("round_table_sw", Circle(-6.95, -4.22, 0.34)),
    Item("rocking_chair", Polygon(((-8.35, -4.25), (-8.25, -4.15), (-7.90, -4.45), (-8.00, -4.55)))),
    Item("plant_pot_w", Circle(-8.70, 1.00, 0.15)),
    Item("kitchen_counter_s", Rect(-0.90, -3.15, 1.55, -2.10)),
    Item("kitchen_counter_w", Rect(-0.90, -2.10, 0.05, -0.75)),
    Item("kitchen_island", Rect(0.85, -2.10, 1.55, -1.70)),
    Item("stool_rail_s", Rect(1.45, -2.10, 2.20, -2.00)),
    Item("stool_rail_e", Rect(2.10, -2.10, 2.20, -1.35)),
    Item("stool_rail_n", Rect(1.45, -1.45, 2.20, -1.35)),
    Item("floor_lamp", Circle(2.35, -0.80, 0.15)),
    Item("storage_box_s", Rect(-2.30, -5.45, -1.70, -5.00)),
    Item("shoe_rack", Rect(2.80, -5.45, 3.35, -5.35)),
    Item("umbrella_stand", Rect(3.80, -5.35, 3.90, -5.00)),
    Item("coat_hook", Rect(4.70, -5.35, 4.75, -5.00)),
    Item("doormat_edge", Rect(4.20, -5.20, 4.40, -5.15)),
    Item("bin", Rect(-0.65, -5.15, -0.50, -5.10)),
    Item("round_table_ne", Circle(3.30, 4.23, 0.34)),
    Item("shelf_ne_1", Rect(2.30, 2.05, 2.75, 2.20)),
    Item("shelf_ne_2", Rect(2.30, 3.25, 2.75, 3.40)),
    Item("vase_ne", Rect(3.00, 3.10, 3.10, 3.25)),
    Item("bed_frame_post", Rect(3.70, 2.60, 3.80, 3.75)),
    Item("bed_frame_s", Rect(3.60, 2.60, 4.05, 2.75)),
    Item("bed_frame_n", Rect(3.60, 3.60, 4.05, 3.75)),
    Item("column_n_1", Rect(-1.25, 3.85, -1.10, 4.35)),
    Item("column_n_2", Rect(0.05, 3.85, 0.20, 4.35)),
    Item("plant_n", Rect(-0.60, 4.05, -0.50, 4.15)),
    Item("east_sideboard", Rect(8.35, -1.60, 9.15, -0.50)),
    Item("kitchenette_s", Rect(6.70, -5.45, 9.30, -4.80)),
    Item("kitchenette_e", Rect(8.65, -4.80, 9.30, -2.20)),
    Item("armchair_w", Rect(5.75, 0.70, 5.95, 1.20)),
    Item("armchair_e", Rect(7.15, 0.70, 7.30, 1.20)),
    # chair and table legs (lidar sees them, the robot must not)
    *(
        Item(f"leg_e_{i}", r)
        for i, r in enumerate(
            _legs(
                (
                    (6.05, 0.05),
                    (6.45, 0.10),
                    (6.90, 0.05),
                    (7.30, 0.05),
                    (6.05, 0.40),
                    (6.45, 0.40),
                    (6.90, 0.40),
                    (7.30, 0.40),
                    (5.85, 1.50),
                    (6.30, 1.50),
                    (6.80, 1.50),
                    (7.20, 1.50),
                    (5.85, 1.85),
                    (6.30, 1.85),
                    (6.80, 1.85),
                    (7.20, 1.80),
                )
            )
        )
    ),
    *(
        Item(f"leg_w_{i}", r)
        for i, r in enumerate(
            _legs(
                (
                    (-9.20, 1.55),
                    (-8.80, 1.55),
                    (-8.45, 1.70),
                    (-8.10, 1.70),
                    (-8.45, 2.15),
                    (-8.10, 2.15),
                    (-9.20, 2.60),
                    (-8.75, 2.60),
                )
            )
        )
    ),
)

# long painted walls with hardly any visual texture
_LOW_TEXTURE = (
    Rect(-9.40, -5.60, -2.40, -5.30),  # west wing south wall
    Rect(9.00, -2.30, 9.50, 3.20),  # east lounge east wall
    Rect(-2.75, 3.00, -2.20, 5.55),  # hall north-west wall
)

# a scripted loop through all three wings that returns to the start
_ROUTE = (
    (0.0, 0.0),
    (-1.8, -0.5),
    (-4.0, -0.6),
    (-8.8, -0.6),
    (-8.8, -3.0),
    (-3.5, -3.0),
    (-3.5, -0.6),
    (-1.8, -0.5),
    (-1.8, 4.8),
    (0.8, 4.8),
    (0.8, 1.0),
    (3.0, 0.5),
    (6.5, -1.0),
    (6.5, -3.5),
    (3.0, -3.5),
    (0.5, -4.0),
    (-1.8, -4.0),
    (-1.8, -0.5),
    (0.0, 0.0),
)


def aws_house() -> Layout:
    return Layout(
        name="aws_house",
        floor=_FLOOR,
        walls=_WALLS,
        obstacles=_OBSTACLES,
        spawn=Pose2(0.0, 0.0, 0.0),
        low_texture=_LOW_TEXTURE,
        route=_ROUTE,
    )
