"""Small worlds shared by the tests."""

from __future__ import annotations

from explorl.core.types import Pose2
from explorl.world.layout import Item, Layout
from explorl.world.shapes import Rect
from explorl.world.world import World, world_from_layout


def two_rooms() -> World:
    """Two 4 m x 4 m rooms joined by a 1 m door, a table in the second; the start at (0, 0)."""
    layout = Layout(
        name="two_rooms",
        floor=(Rect(-1.0, -2.0, 7.0, 2.0),),
        walls=(Rect(2.9, -2.0, 3.1, -0.5), Rect(2.9, 0.5, 3.1, 2.0)),
        obstacles=(Item("table", Rect(4.5, -0.5, 5.5, 0.5)),),
        spawn=Pose2(0.0, 0.0, 0.0),
    )
    return world_from_layout(layout, seed=0)


def halls_and_corridor() -> World:
    """Two 5 m x 5 m halls joined by a 6 m corridor, 1.2 m wide: the corridor's far half is seen last,
    its frontier next to goals visited before (the blacklisted-disc case of the stop rule)."""
    layout = Layout(
        name="halls_and_corridor",
        floor=(
            Rect(-1.0, -2.5, 4.0, 2.5),
            Rect(4.0, -0.6, 10.0, 0.6),
            Rect(9.0, 0.6, 10.0, 5.0),
            Rect(6.0, 5.0, 11.0, 9.0),
            Rect(6.4, -2.6, 7.2, -0.6),
        ),
        spawn=Pose2(0.0, 0.0, 0.0),
    )
    return world_from_layout(layout, seed=0)


def narrow_door(width_m: float = 0.45) -> World:
    """Two 4 m x 4 m rooms joined by a door ``width_m`` wide (the robot is 0.30 m across; its
    inscribed zone, radius plus padding, needs 0.40 m): a doorway the planner must get through."""
    half = width_m / 2
    layout = Layout(
        name=f"narrow_door_{width_m:.2f}",
        floor=(Rect(-1.0, -2.0, 7.0, 2.0),),
        walls=(Rect(2.9, -2.0, 3.1, -half), Rect(2.9, half, 3.1, 2.0)),
        spawn=Pose2(0.0, 0.0, 0.0),
    )
    return world_from_layout(layout, seed=0)
