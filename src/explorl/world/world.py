"""A ground-truth world: occupancy grid (free/solid), landmarks, spawn pose."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
from scipy import ndimage

from explorl.core.errors import ExplorlError, MapFormatError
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

    @cached_property
    def solid(self) -> np.ndarray:
        """uint8 [H, W] mask of solid cells, for ray casting."""
        return self.truth.solid_mask()

    @cached_property
    def clearance(self) -> np.ndarray:
        """Distance from each cell centre to the nearest solid cell's boundary [m] (0 in solid cells)."""
        return self.truth.clearance_m()

    def clearance_at(self, x: float, y: float) -> float:
        """Clearance of the cell holding (x, y) [m]; 0 outside the map."""
        cell = self.truth.cell_index(x, y)
        return 0.0 if cell is None else float(self.clearance[cell[1], cell[0]])

    def reachable_free(self, robot_radius_m: float = 0.0) -> np.ndarray:
        """Free cells connected to the spawn (4-connectivity) through cells with clearance >= radius.

        With ``robot_radius_m = 0`` this is the free space reachable from the start; a positive radius
        gives the robot's configuration space.
        """
        ok = self.clearance >= robot_radius_m if robot_radius_m > 0 else self.truth.data == CellState.FREE
        labels, _ = ndimage.label(ok)
        ix, iy = self.truth.world_to_cell(self.spawn.x, self.spawn.y)
        lab = labels[int(iy), int(ix)] if bool(self.truth.in_bounds(ix, iy)) else 0
        if lab == 0:
            return np.zeros_like(ok)
        return labels == lab

    def free_area_m2(self) -> float:
        return self.truth.free_area_m2()


def validate_world(world: World, source: str | Path) -> None:
    """Raise MapFormatError when the world has no free cell or its spawn is not in free space."""
    if not world.truth.free.any():
        raise MapFormatError(source, "image", "the map has no free cell")
    if world.truth.value_at(world.spawn.x, world.spawn.y) != CellState.FREE:
        raise MapFormatError(
            source, "start", f"start pose ({world.spawn.x:.2f}, {world.spawn.y:.2f}) is outside free space"
        )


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
    return world


def world_from_map_file(
    path: str | Path,
    seed: int = 0,
    spawn: Pose2 | None = None,
    landmark_config: LandmarkConfig | None = None,
    name: str | None = None,
) -> World:
    """A world from any map_server YAML; unknown cells are solid; spawn defaults to (0, 0, 0)."""
    path = Path(path)
    grid, _ = load_map(path)
    truth = as_ground_truth(grid)
    world = World(
        name=name or (path.parent.name if path.stem == "map" and path.parent.name else path.stem),
        truth=truth,
        landmarks=place_landmarks(truth, seed, landmark_config),
        spawn=spawn or Pose2(0.0, 0.0, 0.0),
        source=str(path),
    )
    validate_world(world, path)
    return world


def require_free(world: World, pose: Pose2, what: str = "pose") -> None:
    if world.truth.value_at(pose.x, pose.y) != CellState.FREE:
        raise ExplorlError(f"{world.name}: {what} ({pose.x:.2f}, {pose.y:.2f}) is not in free space")
