"""Vector shapes in metres, rasterised by cell centre (vectorised numpy, no loops over cells)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Rect:
    """Axis-aligned rectangle [m]."""

    xmin: float
    ymin: float
    xmax: float
    ymax: float

    def contains(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return (x >= self.xmin) & (x < self.xmax) & (y >= self.ymin) & (y < self.ymax)

    def bbox(self) -> tuple[float, float, float, float]:
        return self.xmin, self.ymin, self.xmax, self.ymax

    def area(self) -> float:
        return (self.xmax - self.xmin) * (self.ymax - self.ymin)


@dataclass(frozen=True, slots=True)
class Circle:
    """Disc of radius ``r`` [m] centred on (cx, cy)."""

    cx: float
    cy: float
    r: float

    def contains(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return (x - self.cx) ** 2 + (y - self.cy) ** 2 < self.r * self.r

    def bbox(self) -> tuple[float, float, float, float]:
        return self.cx - self.r, self.cy - self.r, self.cx + self.r, self.cy + self.r

    def area(self) -> float:
        return math.pi * self.r * self.r


@dataclass(frozen=True, slots=True)
class Polygon:
    """Simple polygon given by its vertices [(x, y), ...] [m] (even-odd rule)."""

    points: tuple[tuple[float, float], ...]

    def contains(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        inside = np.zeros(np.broadcast(x, y).shape, dtype=bool)
        pts = self.points
        n = len(pts)
        for i in range(n):  # loop over edges, vectorised over cells
            x1, y1 = pts[i]
            x2, y2 = pts[(i + 1) % n]
            if y1 == y2:
                continue
            crosses = (y1 > y) != (y2 > y)
            x_at = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            inside ^= crosses & (x < x_at)
        return inside

    def bbox(self) -> tuple[float, float, float, float]:
        xs = [p[0] for p in self.points]
        ys = [p[1] for p in self.points]
        return min(xs), min(ys), max(xs), max(ys)

    def area(self) -> float:
        pts = self.points
        return 0.5 * abs(
            sum(
                pts[i][0] * pts[(i + 1) % len(pts)][1] - pts[(i + 1) % len(pts)][0] * pts[i][1]
                for i in range(len(pts))
            )
        )


Shape = Rect | Circle | Polygon


def rotated_rect(cx: float, cy: float, length: float, width: float, angle_rad: float) -> Polygon:
    """A ``length`` x ``width`` rectangle centred on (cx, cy), its length along ``angle_rad``."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    hl, hw = length / 2, width / 2
    corners = [(-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw)]
    return Polygon(tuple((cx + c * u - s * v, cy + s * u + c * v) for u, v in corners))


def translate_shape(shape: Shape, dx: float, dy: float) -> Shape:
    """Shift a shape by (dx, dy) [m]."""
    if isinstance(shape, Rect):
        return Rect(shape.xmin + dx, shape.ymin + dy, shape.xmax + dx, shape.ymax + dy)
    if isinstance(shape, Circle):
        return Circle(shape.cx + dx, shape.cy + dy, shape.r)
    return Polygon(tuple((x + dx, y + dy) for x, y in shape.points))


def rotate_shape(shape: Shape, angle_rad: float, about: tuple[float, float] = (0.0, 0.0)) -> Shape:
    """Rotate a shape about a point (rectangles become polygons)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    ax, ay = about

    def rot(px: float, py: float) -> tuple[float, float]:
        dx, dy = px - ax, py - ay
        return ax + c * dx - s * dy, ay + s * dx + c * dy

    if angle_rad == 0.0:
        return shape
    if isinstance(shape, Circle):
        cx, cy = rot(shape.cx, shape.cy)
        return Circle(cx, cy, shape.r)
    if isinstance(shape, Rect):
        pts: tuple[tuple[float, float], ...] = (
            (shape.xmin, shape.ymin),
            (shape.xmax, shape.ymin),
            (shape.xmax, shape.ymax),
            (shape.xmin, shape.ymax),
        )
    else:
        pts = shape.points
    return Polygon(tuple(rot(px, py) for px, py in pts))


def union_mask(shapes: list[Shape] | tuple[Shape, ...], x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Cells (by centre coordinates x, y) covered by any of ``shapes``; each shape tests only its bbox."""
    mask = np.zeros(x.shape, dtype=bool)
    if x.ndim != 2 or not shapes:
        for sh in shapes:
            mask |= sh.contains(x, y)
        return mask
    # x varies along columns, y along rows (axis-aligned grid): restrict each test to the bbox window
    xs = x[0, :]
    ys = y[:, 0]
    for sh in shapes:
        x0, y0, x1, y1 = sh.bbox()
        c0, c1 = np.searchsorted(xs, x0), np.searchsorted(xs, x1, side="right")
        r0, r1 = np.searchsorted(ys, y0), np.searchsorted(ys, y1, side="right")
        if c0 >= c1 or r0 >= r1:
            continue
        mask[r0:r1, c0:c1] |= sh.contains(x[r0:r1, c0:c1], y[r0:r1, c0:c1])
    return mask
