"""Fixtures for the ROS bridge: a small world as a map file, and ROS itself when it is installed.

Without ROS the tests that need it skip with a reason; with ``REQUIRE_ROS=1`` (CI) they fail.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from explorl.core.types import Pose2
from explorl.world.layout import Item, Layout
from explorl.world.map_io import save_map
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


@pytest.fixture(scope="session")
def small_map(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The two rooms as a map_server YAML (a world spec any command takes)."""
    folder = tmp_path_factory.mktemp("two_rooms")
    save_map(two_rooms().truth, folder / "map.yaml")
    return folder / "map.yaml"


def ros_available() -> str | None:
    """None when rospy and the messages import (from Debian's dist-packages), else the reason."""
    from explorl.ros.env import ros_import_error

    return ros_import_error()


@pytest.fixture(scope="session")
def ros() -> None:
    reason = ros_available()
    if reason is not None:
        if os.environ.get("REQUIRE_ROS") == "1":
            pytest.fail(f"REQUIRE_ROS=1 but ROS is not usable: {reason}")
        pytest.skip(f"ROS 1 not installed: {reason}")
