"""Fixtures for the ROS bridge: a small world as a map file, and ROS itself when it is installed.

Without ROS the tests that need it skip with a reason; with ``REQUIRE_ROS=1`` (CI) they fail.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from explorl.world.map_io import save_map

from ..worlds import two_rooms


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
        from explorl.ros.env import INSTALL_HINT

        pytest.skip(f"ROS 1 not installed ({reason}); {INSTALL_HINT}")
