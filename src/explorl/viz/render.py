"""Render occupancy grids and overlays as RGB images, in the look of RViz (north up).

Pixel (0, 0) is the top-left corner: image row r shows grid row ``H - 1 - r // scale``.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from explorl.core.fileio import atomic_write_bytes
from explorl.core.types import Pose2
from explorl.sensors.scans import Scan
from explorl.world.gridmap import GridMap
from explorl.world.world import World

FREE_RGB = (254, 254, 254)
OCCUPIED_RGB = (20, 20, 20)
UNKNOWN_RGB = (150, 150, 160)


MAX_PIXELS = 1 << 23
"""a picture of a grid holds at most this many pixels (8.4 M: ~25 MB of RGB)"""
CROP_PAD_CELLS = 10
"""cells of unknown kept around the known part when a big grid's picture is cropped to it"""


class Canvas:
    """An image of a grid with a world -> pixel transform.

    A picture of more than ``max_pixels`` at ``scale`` shows only the known part of the grid (plus
    ``CROP_PAD_CELLS``), then a smaller scale, and past scale 1 blocks of k x k cells per pixel
    (occupied if any is, else free if any is, else unknown): a 4,000 x 4,000-cell map at scale 3 was a
    12,000-pixel-square image of 1.3 GB transient."""

    def __init__(self, grid: GridMap, scale: int = 4, max_pixels: int = MAX_PIXELS):
        if grid.width * grid.height * scale * scale > max_pixels:
            box = grid.known_bounds()
            if box is not None:
                x0, y0, x1, y1 = box
                p = CROP_PAD_CELLS
                grid = grid.window(x0 - p, y0 - p, x1 + p, y1 + p)
        cells = grid.width * grid.height
        while scale > 1 and cells * scale * scale > max_pixels:
            scale -= 1
        step = 1
        while cells > max_pixels * step * step:
            step += 1
        data = grid.data if step == 1 else _block_reduce(grid.data, step)
        self.grid = grid
        self.scale: float = scale if step == 1 else 1.0 / step
        self._height_cells = data.shape[0] * step
        """grid rows the image spans (a reduced grid is padded up to a multiple of the block)"""
        rgb = np.empty((*data.shape, 3), dtype=np.uint8)
        rgb[:] = UNKNOWN_RGB
        rgb[data == 0] = FREE_RGB
        rgb[data == 100] = OCCUPIED_RGB
        band = (data > 0) & (data < 100)
        if band.any():
            shade = (254 - data[band].astype(np.int32) * 2.3).clip(0, 254).astype(np.uint8)
            rgb[band] = shade[:, None]
        img = np.flipud(rgb)
        if step == 1 and scale > 1:
            img = img.repeat(scale, axis=0).repeat(scale, axis=1)
        self.image = Image.fromarray(np.ascontiguousarray(img), mode="RGB")
        self.draw = ImageDraw.Draw(self.image)

    def to_px(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        gx, gy = self.grid.world_to_grid(x, y)
        return gx * self.scale, (self._height_cells - gy) * self.scale


def _block_reduce(data: np.ndarray, k: int) -> np.ndarray:
    """One cell per k x k block (the grid padded with unknown up to a multiple of k): occupied if any
    cell is, else free if any is, else unknown; in bands of block rows (bounded memory)."""
    h, w = data.shape
    hb, wb = -(-h // k), -(-w // k)
    out = np.empty((hb, wb), dtype=np.int8)
    band_rows = max(1, (1 << 20) // (w * k))
    for r0 in range(0, hb, band_rows):
        r1 = min(r0 + band_rows, hb)
        block = np.full(((r1 - r0) * k, wb * k), -1, dtype=np.int8)
        src = data[r0 * k : min(r1 * k, h)]
        block[: len(src), :w] = src
        cells = block.reshape(r1 - r0, k, wb, k)
        occ = (cells == 100).any(axis=(1, 3))
        free = (cells == 0).any(axis=(1, 3))
        out[r0:r1] = np.where(occ, 100, np.where(free, 0, -1))
    return out


def render_grid(grid: GridMap, scale: int = 4) -> Canvas:
    return Canvas(grid, scale)


def draw_points(canvas: Canvas, xy: np.ndarray, color: tuple[int, int, int], r: float = 1.5) -> None:
    if len(xy) == 0:
        return
    px, py = canvas.to_px(xy[:, 0], xy[:, 1])
    for u, v in zip(px.tolist(), py.tolist(), strict=True):
        canvas.draw.ellipse([u - r, v - r, u + r, v + r], fill=color)


def draw_robot(
    canvas: Canvas, pose: Pose2, radius_m: float = 0.15, color: tuple[int, int, int] = (30, 90, 230)
) -> None:
    u, v = canvas.to_px(pose.x, pose.y)
    r = radius_m / canvas.grid.resolution * canvas.scale
    canvas.draw.ellipse([float(u) - r, float(v) - r, float(u) + r, float(v) + r], outline=color, width=2)
    hx, hy = canvas.to_px(pose.x + 2 * radius_m * np.cos(pose.yaw), pose.y + 2 * radius_m * np.sin(pose.yaw))
    canvas.draw.line([float(u), float(v), float(hx), float(hy)], fill=color, width=2)


def draw_scan(
    canvas: Canvas, scan: Scan, color: tuple[int, int, int] = (230, 60, 40), rays: bool = False
) -> None:
    ends = scan.endpoints()
    if rays:
        u, v = canvas.to_px(scan.pose.x, scan.pose.y)
        pu, pv = canvas.to_px(ends[:, 0], ends[:, 1])
        faint = tuple(int(0.4 * c + 0.6 * 255) for c in color)
        for a, b in zip(pu.tolist(), pv.tolist(), strict=True):
            canvas.draw.line([float(u), float(v), a, b], fill=faint, width=1)
    draw_points(canvas, ends[scan.hit], color, r=1.2)


def draw_path(
    canvas: Canvas, xy: np.ndarray, color: tuple[int, int, int] = (40, 170, 60), width: int = 2
) -> None:
    if len(xy) < 2:
        return
    pu, pv = canvas.to_px(xy[:, 0], xy[:, 1])
    canvas.draw.line(list(zip(pu.tolist(), pv.tolist(), strict=True)), fill=color, width=width)


def render_world(world: World, scale: int = 4, landmarks: bool = True) -> Image.Image:
    """The ground truth with its landmarks (coloured by surface texture density) and the spawn pose."""
    canvas = Canvas(world.truth, scale)
    if landmarks and len(world.landmarks):
        dens = world.landmarks.surface_density[world.landmarks.surface]
        rich = dens >= np.median(world.landmarks.surface_density)
        draw_points(canvas, world.landmarks.xy[rich], (240, 150, 20), r=1.0)
        draw_points(canvas, world.landmarks.xy[~rich], (200, 60, 200), r=1.0)
    draw_robot(canvas, world.spawn)
    return canvas.image


def save_png(image: Image.Image, path: str | Path) -> Path:
    buf = io.BytesIO()
    image.save(buf, format="PNG")
    return atomic_write_bytes(path, buf.getvalue())


def save_gif(frames: list[Image.Image], path: str | Path, frame_ms: int = 100) -> Path:
    buf = io.BytesIO()
    frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:], duration=frame_ms, loop=0)
    return atomic_write_bytes(path, buf.getvalue())


def render_pose_graph(
    grid: GridMap,
    keyframes: np.ndarray,
    edges: list[tuple[int, int, float, str]],
    truth: np.ndarray | None = None,
    odometry: np.ndarray | None = None,
    scale: int = 4,
) -> Image.Image:
    """An estimated map with its keyframes and pose-graph edges (map frame).

    ``edges`` = (i, j, weight, kind); covisibility edges are shaded by log D-opt weight (light = weak,
    dark blue = strong), odometry edges are orange. ``truth``/``odometry``: keyframe poses to overlay
    as green / magenta paths.
    """
    canvas = Canvas(grid, scale)
    covis = [(i, j, w) for i, j, w, kind in edges if kind == "covisibility" and w > 0]
    if covis:
        logw = np.log([w for _, _, w in covis])
        lo, hi = float(logw.min()), float(logw.max())
        for (i, j, _), lw in zip(covis, logw.tolist(), strict=True):
            f = 0.0 if hi <= lo else (lw - lo) / (hi - lo)
            color = (int(200 - 170 * f), int(210 - 150 * f), int(250 - 60 * f))
            u, v = canvas.to_px(keyframes[[i, j], 0], keyframes[[i, j], 1])
            canvas.draw.line([float(u[0]), float(v[0]), float(u[1]), float(v[1])], fill=color, width=1)
    if truth is not None:
        draw_path(canvas, truth[:, :2], (40, 170, 60), width=2)
    if odometry is not None:
        draw_path(canvas, odometry[:, :2], (200, 80, 200), width=1)
    for i, j, _, kind in edges:
        if kind == "odometry":
            u, v = canvas.to_px(keyframes[[i, j], 0], keyframes[[i, j], 1])
            canvas.draw.line(
                [float(u[0]), float(v[0]), float(u[1]), float(v[1])], fill=(240, 140, 20), width=2
            )
    draw_points(canvas, keyframes[:, :2], (20, 60, 200), r=1.8)
    return canvas.image


def render_exploration_frame(
    grid: GridMap,
    pose: Pose2,
    *,
    frontier_xy: np.ndarray | None = None,
    centroids: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    path: np.ndarray | None = None,
    keyframes: np.ndarray | None = None,
    trail: np.ndarray | None = None,
    scale: int = 3,
    caption: str = "",
) -> Image.Image:
    """One frame in the RViz style of the original: the estimated map, frontier points (red), centroids
    (green), the chosen goal (magenta) and its global path (blue), keyframes (small dark blue dots), the
    trail and the robot (all in the map frame)."""
    canvas = Canvas(grid, scale)
    if trail is not None:
        draw_path(canvas, trail[:, :2], (150, 190, 240), width=1)
    if keyframes is not None and len(keyframes):
        draw_points(canvas, keyframes[:, :2], (30, 40, 140), r=1.0)
    if frontier_xy is not None and len(frontier_xy):
        draw_points(canvas, frontier_xy, (230, 40, 40), r=0.8)
    if path is not None and len(path) > 1:
        draw_path(canvas, path, (40, 90, 230), width=2)
    if centroids is not None and len(centroids):
        draw_points(canvas, centroids, (20, 180, 40), r=3.0)
    if goal is not None:
        draw_points(canvas, np.asarray(goal).reshape(1, 2), (220, 30, 220), r=4.5)
    draw_robot(canvas, pose)
    if caption:
        canvas.draw.rectangle([0, 0, 8 * len(caption) + 8, 14], fill=(255, 255, 255))
        canvas.draw.text((4, 1), caption, fill=(0, 0, 0))
    return canvas.image
