"""Shared types, configuration, seeding and errors (numpy only)."""

from explorl.core.errors import ConfigError, ExplorlError, MapFormatError
from explorl.core.rng import make_rng, spawn_seeds
from explorl.core.types import CellState, Pose2

__all__ = [
    "CellState",
    "ConfigError",
    "ExplorlError",
    "MapFormatError",
    "Pose2",
    "make_rng",
    "spawn_seeds",
]
