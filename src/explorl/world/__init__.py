"""Worlds: occupancy grids, map_server I/O, built-in layouts, generators, landmarks."""

from explorl.world.gridmap import GridMap
from explorl.world.landmarks import LandmarkConfig, Landmarks, place_landmarks
from explorl.world.layout import Item, Layout, rasterise
from explorl.world.map_io import MapMetadata, as_ground_truth, load_map, save_map
from explorl.world.registry import load_world
from explorl.world.world import World, world_from_layout, world_from_map_file

__all__ = [
    "GridMap",
    "Item",
    "LandmarkConfig",
    "Landmarks",
    "Layout",
    "MapMetadata",
    "World",
    "as_ground_truth",
    "load_map",
    "load_world",
    "place_landmarks",
    "rasterise",
    "save_map",
    "world_from_layout",
    "world_from_map_file",
]
