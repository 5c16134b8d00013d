"""Shared fixtures: tiny worlds that build in milliseconds, and the optional ../shared reference maps."""

from __future__ import annotations

import os
from pathlib import Path

# isort: off
import explorl  # noqa: F401  (first: it pins numpy's and OpenBLAS's kernels before numpy loads)

# isort: on
import numpy as np
import pytest

from explorl.core.types import CellState
from explorl.world.gridmap import GridMap

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("EXPLORL_SHARED", REPO.parent / "shared"))
REFERENCE_MAPS = SHARED / "reference_maps"


@pytest.fixture
def reference_maps() -> Path:
    if not REFERENCE_MAPS.is_dir():
        pytest.skip(
            f"reference maps not at {REFERENCE_MAPS}: set EXPLORL_SHARED to the folder that holds "
            "reference_maps/<world>/map.yaml (README, 'Reference data')"
        )
    return REFERENCE_MAPS


@pytest.fixture
def dev_maps() -> Path:
    folder = SHARED / "dev_maps"
    if not folder.is_dir():
        pytest.skip(
            f"dev maps not at {folder}: set EXPLORL_SHARED to the folder that holds "
            "dev_maps/<map>/map.yaml (README, 'Reference data')"
        )
    return folder


@pytest.fixture
def box_grid() -> GridMap:
    """A 4 m x 3 m room at 0.05 m with a 0.5 m pillar, walls one cell thick."""
    data = np.full((60, 80), CellState.FREE, dtype=np.int8)
    data[0, :] = data[-1, :] = CellState.OCCUPIED
    data[:, 0] = data[:, -1] = CellState.OCCUPIED
    data[25:35, 50:60] = CellState.OCCUPIED
    return GridMap(data, 0.05, (-1.0, -1.5, 0.0))
