"""Visual landmarks: feature points on obstacle surfaces, with a per-surface texture density.

Surfaces are the free/solid cell faces of the ground truth, grouped into straight pieces of at most
``surface_length_m`` along one wall line and facing one way. Each surface draws a texture density
[features/m] (log-normal about ``density_per_m``); a fraction of surfaces, and every surface inside the
layout's low-texture regions, are nearly featureless, as real blank walls are. Landmarks sit
``offset_m`` in front of their face, so a landmark is seen exactly when the ray to it is unobstructed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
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
_DIR_X = np.array([dx for dx, _ in _DIRS], dtype=np.float64)
_DIR_Y = np.array([dy for _, dy in _DIRS], dtype=np.float64)


def _faces(truth: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """For each direction, the (iy, ix) of free cells (``truth == 0``) whose neighbour in that direction
    is solid (anything else, or outside the map), row-major as ``np.nonzero`` gives them. A scan of the
    truth in two passes (count, fill): no mask of the whole map (four were 256 MB on a 8,000-cell-square
    world)."""
    out = []
    for d, (dx, dy) in enumerate(_DIRS):
        n = _face_cells(truth, dx, dy, np.empty(0, np.int64), np.empty(0, np.int64))
        iy, ix = np.empty(n, np.int64), np.empty(n, np.int64)
        _face_cells(truth, dx, dy, iy, ix)
        out.append((d, iy, ix))
    return out


@nb.njit(cache=True, nogil=True)
def _face_cells(truth: np.ndarray, dx: int, dy: int, iy: np.ndarray, ix: np.ndarray) -> int:
    """Count the face cells of direction (dx, dy); fill ``iy``, ``ix`` too when they have room."""
    h, w = truth.shape
    fill = iy.shape[0] > 0
    n = 0
    for y in range(h):
        ny = y + dy
        for x in range(w):
            if truth[y, x] != 0:
                continue
            nx = x + dx
            if nx < 0 or ny < 0 or nx >= w or ny >= h or truth[ny, nx] != 0:
                if fill:
                    iy[n] = y
                    ix[n] = x
                n += 1
    return n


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
    tile = max(1, round(cfg.surface_length_m / res))
    faces = _faces(truth.data)
    d = np.concatenate([np.full(len(ix), k, dtype=np.int8) for k, _, ix in faces])
    fy = np.concatenate([iy for _, iy, _ in faces])
    fx = np.concatenate([ix for _, _, ix in faces])
    del faces
    # a surface = direction, wall line, tile along the wall (x-facing faces: line x, along y)
    x_facing = _DIR_X[d] != 0
    line, along = np.where(x_facing, fx, fy), np.where(x_facing, fy, fx)
    keys = (d.astype(np.int64) * 100003 + line) * 100003 + along // tile
    del line, along
    del x_facing
    surf_keys, surface = np.unique(keys, return_inverse=True)
    del keys
    n_surf = len(surf_keys)
    density = cfg.density_per_m * np.exp(cfg.density_sigma * rng.standard_normal(n_surf))
    density[rng.random(n_surf) < cfg.featureless_fraction] *= cfg.featureless_factor
    # low-texture regions: a surface is blank when most of its faces lie inside one
    if low_texture is not None and low_texture[fy, fx].any():
        low = low_texture[fy, fx]
        low_share = np.bincount(surface, weights=low.astype(np.float64), minlength=n_surf) / np.bincount(
            surface, minlength=n_surf
        )
        density[low_share > 0.5] *= cfg.featureless_factor
    counts = rng.poisson(density[surface] * res)
    idx = np.repeat(np.arange(len(surface)), counts)
    del counts
    # the landmarks' faces only: midpoint in grid units, outward normal, tangent offset within the face
    di, ly, lx = d[idx], fy[idx], fx[idx]
    del d, fy, fx
    dx, dy = _DIR_X[di], _DIR_Y[di]
    normals = np.column_stack([0.0 - dx, 0.0 - dy])  # +0.0 where dx or dy is 0, as -int(0) gave
    gxy = np.column_stack([lx + 0.5 + 0.5 * dx, ly + 0.5 + 0.5 * dy])
    del di, ly, lx, dx, dy
    tangent = np.abs(normals[:, ::-1])  # perpendicular to the normal, unit
    jitter = rng.uniform(-0.5, 0.5, size=len(idx))
    gpts = gxy + tangent * jitter[:, None] + normals * (cfg.offset_m / res)
    del gxy, tangent, jitter
    wx, wy = truth.grid_to_world(gpts[:, 0], gpts[:, 1])
    del gpts
    c, s = np.cos(truth.origin[2]), np.sin(truth.origin[2])
    n_world = np.column_stack([c * normals[:, 0] - s * normals[:, 1], s * normals[:, 0] + c * normals[:, 1]])
    return Landmarks(
        xy=np.column_stack([wx, wy]),
        normal=n_world,
        surface=surface[idx].astype(np.int32),
        surface_density=density,
    )
