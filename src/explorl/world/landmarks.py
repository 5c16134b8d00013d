"""Visual landmarks: feature points on obstacle surfaces, with a per-surface texture density.

Surfaces are the free/solid cell faces of the ground truth, grouped into straight pieces of at most
``surface_length_m`` along one wall line and facing one way. Each surface draws a texture density
[features/m] (log-normal about ``density_per_m``); a fraction of surfaces, and every surface inside the
layout's low-texture regions, are nearly featureless, as real blank walls are. Landmarks sit
``offset_m`` in front of their face, so a landmark is seen exactly when the ray to it is unobstructed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from explorl.core.errors import ConfigError
from explorl.core.rng import make_rng
from explorl.world.gridmap import GridMap


@dataclass(frozen=True)
class LandmarkConfig:
    density_per_m: float = 10.0
    """median texture density of a surface [landmarks per metre of surface]"""
    density_sigma: float = 0.5
    """log-normal spread of the per-surface density"""
    featureless_fraction: float = 0.1
    """share of surfaces that are nearly featureless"""
    featureless_factor: float = 0.04
    """density multiplier of featureless surfaces (and low-texture regions)"""
    surface_length_m: float = 1.5
    """longest straight piece of wall that shares one texture [m]"""
    offset_m: float = 0.01
    """distance of a landmark in front of its surface [m]"""

    def __post_init__(self) -> None:
        if self.density_per_m < 0 or self.surface_length_m <= 0 or not 0 <= self.featureless_fraction <= 1:
            raise ConfigError(
                "LandmarkConfig: densities must be >= 0, surface_length_m > 0, fraction in [0, 1]"
            )


@dataclass(frozen=True, eq=False)
class Landmarks:
    """Landmark positions ``xy`` [N, 2] [m], outward ``normal`` [N, 2], ``surface`` id [N]."""

    xy: np.ndarray
    normal: np.ndarray
    surface: np.ndarray
    surface_density: np.ndarray
    """texture density of each surface [1/m], indexed by surface id"""

    def __len__(self) -> int:
        return int(self.xy.shape[0])


# face directions: (dx, dy) from the free cell to its solid neighbour
_DIRS = ((1, 0), (-1, 0), (0, 1), (0, -1))


def _faces(solid: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """For each direction, the (iy, ix) of free cells whose neighbour in that direction is solid."""
    h, w = solid.shape
    padded = np.ones((h + 2, w + 2), dtype=bool)  # outside the map is solid
    padded[1:-1, 1:-1] = solid
    free = ~solid
    out = []
    for d, (dx, dy) in enumerate(_DIRS):
        neighbour = padded[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w]
        iy, ix = np.nonzero(free & neighbour)
        out.append((d, iy, ix))
    return out


def place_landmarks(
    truth: GridMap,
    seed: int,
    config: LandmarkConfig | None = None,
    low_texture: np.ndarray | None = None,
) -> Landmarks:
    """Seeded landmarks along every obstacle boundary of ``truth`` (vectorised)."""
    cfg = config or LandmarkConfig()
    rng = make_rng(seed, "landmarks")
    res = truth.resolution
    solid = truth.data != 0
    tile = max(1, round(cfg.surface_length_m / res))
    xy_parts, n_parts, key_parts, low_parts = [], [], [], []
    for d, iy, ix in _faces(solid):
        dx, dy = _DIRS[d]
        # face midpoint in grid units, tangent offset drawn within the face
        gx = ix + 0.5 + 0.5 * dx
        gy = iy + 0.5 + 0.5 * dy
        # a surface = direction, wall line, tile along the wall
        line = ix if dx != 0 else iy
        along = iy if dx != 0 else ix
        key = (d * 100003 + line) * 100003 + along // tile
        xy_parts.append(np.column_stack([gx, gy]))
        n_parts.append(np.tile(np.array([-dx, -dy], dtype=np.float64), (len(ix), 1)))
        key_parts.append(key)
        low_parts.append(low_texture[iy, ix] if low_texture is not None else np.zeros(len(ix), dtype=bool))
    gxy = np.concatenate(xy_parts)
    normals = np.concatenate(n_parts)
    keys = np.concatenate(key_parts)
    low = np.concatenate(low_parts)
    surf_keys, surface = np.unique(keys, return_inverse=True)
    n_surf = len(surf_keys)
    density = cfg.density_per_m * np.exp(cfg.density_sigma * rng.standard_normal(n_surf))
    density[rng.random(n_surf) < cfg.featureless_fraction] *= cfg.featureless_factor
    # low-texture regions: a surface is blank when most of its faces lie inside one
    if low.any():
        low_share = np.bincount(surface, weights=low.astype(np.float64), minlength=n_surf) / np.bincount(
            surface, minlength=n_surf
        )
        density[low_share > 0.5] *= cfg.featureless_factor
    counts = rng.poisson(density[surface] * res)
    idx = np.repeat(np.arange(len(surface)), counts)
    tangent = np.abs(normals[idx][:, ::-1])  # perpendicular to the normal, unit
    jitter = rng.uniform(-0.5, 0.5, size=len(idx))
    gpts = gxy[idx] + tangent * jitter[:, None] + normals[idx] * (cfg.offset_m / res)
    wx, wy = truth.grid_to_world(gpts[:, 0], gpts[:, 1])
    c, s = np.cos(truth.origin[2]), np.sin(truth.origin[2])
    n_world = np.column_stack(
        [c * normals[idx, 0] - s * normals[idx, 1], s * normals[idx, 0] + c * normals[idx, 1]]
    )
    return Landmarks(
        xy=np.column_stack([wx, wy]),
        normal=n_world,
        surface=surface[idx].astype(np.int32),
        surface_density=density,
    )
