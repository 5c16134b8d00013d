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
