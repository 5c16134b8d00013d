"""ROS map_server I/O: ``map.yaml`` + PGM/PNG image, read and written the way map_server does.

Loading follows map_server's image_loader: pixel channels are averaged (alpha excluded), optionally
negated, ``occ = (255 - avg) / 255``; ``occ > occupied_thresh`` -> 100, ``occ < free_thresh`` -> 0,
otherwise -1 in ``trinary`` mode or ``1 + 98 * ratio`` in ``scale`` mode (``raw`` keeps the value).
Image row 0 is the top of the map (largest y). Saving writes the map_saver convention (254 free,
0 occupied, 205 unknown) and, for scale values, the grey level that loads back to the same value, so
save -> load is exact.
"""

from __future__ import annotations

import io
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError

from explorl.core.errors import MapFormatError
from explorl.core.fileio import atomic_write_bytes
from explorl.core.types import CellState
from explorl.world.gridmap import GridMap

MODES = ("trinary", "scale", "raw")


@dataclass(frozen=True)
class MapMetadata:
    """The fields of a map_server YAML file."""

    image: str
    resolution: float
    origin: tuple[float, float, float]
    negate: bool = False
    occupied_thresh: float = 0.65
    free_thresh: float = 0.196
    mode: str = "trinary"

    def to_yaml_dict(self) -> dict[str, Any]:
        return {
            "image": self.image,
            "resolution": self.resolution,
            "origin": list(self.origin),
            "negate": int(self.negate),
            "occupied_thresh": self.occupied_thresh,
            "free_thresh": self.free_thresh,
            "mode": self.mode,
        }


# -- helpers -------------------------------------------------------------------------------------------
def _number(path: Path, doc: dict[str, Any], key: str, default: float | None = None) -> float:
    if key not in doc:
        if default is None:
            raise MapFormatError(path, key, "missing")
        return default
    value = doc[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise MapFormatError(path, key, f"must be a number, got {value!r}")
    return float(value)


def parse_map_yaml(path: str | Path) -> MapMetadata:
    """Read and validate a map_server YAML file (no image access)."""
    path = Path(path)
    if not path.is_file():
        raise MapFormatError(path, "file", "not found")
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise MapFormatError(path, "yaml", f"unreadable YAML ({first})") from None
    except RecursionError:
        raise MapFormatError(path, "yaml", "unreadable YAML (nested too deeply)") from None
    if not isinstance(doc, dict):
        raise MapFormatError(path, "yaml", "expected a mapping of map_server fields")
    image = doc.get("image")
    if not isinstance(image, str) or not image:
        raise MapFormatError(path, "image", "missing or not a file name")
    resolution = _number(path, doc, "resolution")
    if resolution <= 0:
        raise MapFormatError(path, "resolution", f"must be > 0, got {resolution}")
    origin = doc.get("origin")
    if not isinstance(origin, list | tuple) or len(origin) != 3:
        raise MapFormatError(path, "origin", f"must be [x, y, yaw] (3 numbers), got {origin!r}")
    if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in origin):
        raise MapFormatError(path, "origin", f"must hold finite numbers, got {origin!r}")
    for key in ("negate", "occupied_thresh", "free_thresh"):  # map_server refuses a map without them
        if key not in doc:
            raise MapFormatError(path, key, "missing (map_server requires it)")
    negate = doc.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise MapFormatError(path, "negate", f"must be 0 or 1, got {negate!r}")
    occ = _number(path, doc, "occupied_thresh", 0.65)
    free = _number(path, doc, "free_thresh", 0.196)
    if not 0.0 <= free < occ <= 1.0:
        raise MapFormatError(
            path, "free_thresh", f"need 0 <= free_thresh ({free}) < occupied_thresh ({occ}) <= 1"
        )
    mode = doc.get("mode", "trinary")
    if mode not in MODES:
        raise MapFormatError(path, "mode", f"must be one of {', '.join(MODES)}, got {mode!r}")
    return MapMetadata(
        image=image,
        resolution=resolution,
        origin=(float(origin[0]), float(origin[1]), float(origin[2])),
        negate=bool(negate),
        occupied_thresh=occ,
        free_thresh=free,
        mode=str(mode),
    )


def _gray_to_value_table(meta: MapMetadata) -> np.ndarray:
    """The cell value map_server assigns to each grey level 0..255 (opaque pixels) [256] int16."""
    avg = np.arange(256, dtype=np.int64)
    if meta.negate:
        avg = 255 - avg
    if meta.mode == "raw":
        return avg.astype(np.int16)
    occ = (255 - avg) / 255.0
    out = np.full(256, int(CellState.UNKNOWN), dtype=np.int16)
    out[occ > meta.occupied_thresh] = CellState.OCCUPIED
    out[occ < meta.free_thresh] = CellState.FREE
    if meta.mode == "scale":
        mid = (occ <= meta.occupied_thresh) & (occ >= meta.free_thresh)
        ratio = (occ[mid] - meta.free_thresh) / (meta.occupied_thresh - meta.free_thresh)
        out[mid] = (1 + 98 * ratio).astype(np.int16)  # C++ double -> int8 assignment truncates
    return out


def image_to_grid(pixels: np.ndarray, meta: MapMetadata) -> np.ndarray:
    """map_server's conversion of image pixels [rows, cols(, ch)] to cell values [H, W] (row 0 = bottom)."""
    if pixels.ndim == 2:
        avg = pixels.astype(np.int64)
        alpha_ok = np.ones(pixels.shape, dtype=bool)
    else:
        channels = pixels.shape[2]
        has_alpha = channels in (2, 4)
        n_avg = channels - 1 if (has_alpha and meta.mode != "raw") else channels
        avg = pixels[:, :, :n_avg].astype(np.int64).sum(axis=2) // n_avg
        alpha_ok = pixels[:, :, -1] == 255 if has_alpha else np.ones(avg.shape, dtype=bool)
    values = _gray_to_value_table(meta)[avg]
    if meta.mode == "scale":
        # a translucent pixel in the scale band is unknown
        band = (values > 0) & (values < 100)
        values = np.where(band & ~alpha_ok, int(CellState.UNKNOWN), values)
    return np.flipud(values).astype(np.int8)


def load_map(path: str | Path) -> tuple[GridMap, MapMetadata]:
    """Load a map_server YAML + image as a GridMap (cell values as map_server publishes them)."""
    path = Path(path)
    meta = parse_map_yaml(path)
    image_path = (path.parent / meta.image) if not os.path.isabs(meta.image) else Path(meta.image)
    if not image_path.is_file():
        raise MapFormatError(path, "image", f"image file not found: {image_path}")
    try:
        with Image.open(image_path) as opened:
            opened.load()
            im: Image.Image = opened
            if im.mode not in ("L", "LA", "RGB", "RGBA"):
                im = im.convert("RGBA" if "A" in im.getbands() else "L")
            pixels = np.asarray(im)
    except (UnidentifiedImageError, OSError, ValueError) as exc:
        raise MapFormatError(path, "image", f"cannot read {image_path.name}: {exc}") from None
    if pixels.size == 0 or pixels.shape[0] == 0 or pixels.shape[1] == 0:
        raise MapFormatError(path, "image", f"{image_path.name} is empty")
    grid = GridMap(image_to_grid(pixels, meta), meta.resolution, meta.origin)
    return grid, meta


def as_ground_truth(grid: GridMap) -> GridMap:
    """A world grid holds only free and occupied cells: unknown (and scale) cells become solid."""
    data = np.where(grid.data == CellState.FREE, CellState.FREE, CellState.OCCUPIED).astype(np.int8)
    return GridMap(data, grid.resolution, grid.origin)


# -- saving --------------------------------------------------------------------------------------------
def _value_to_gray(values: np.ndarray, meta: MapMetadata) -> np.ndarray:
    """Grey levels that load back to ``values`` under ``meta`` (exact where representable).

    In scale mode an opaque pixel is never unknown: unknown cells get the grey of the middle band and
    are made transparent by the caller.
    """
    table = _gray_to_value_table(meta)
    if meta.mode == "scale":
        values = np.where(values == CellState.UNKNOWN, 50, values)
    lookup = np.full(256, -1, dtype=np.int16)  # value + 128 -> grey
    preferred = {int(CellState.FREE): 254, int(CellState.OCCUPIED): 0, int(CellState.UNKNOWN): 205}
    for gray in range(256):
        v = int(table[gray])
        if -128 <= v <= 127 and lookup[v + 128] < 0:
            lookup[v + 128] = gray
    for v, gray in preferred.items():
        if meta.mode != "raw" and table[gray] == v:
            lookup[v + 128] = gray
    # indexed by the int8 cells' own bytes (v & 0xFF): no wider copy of a big map
    values = np.ascontiguousarray(values, dtype=np.int8)
    index = values.view(np.uint8)
    by_byte = np.roll(lookup, -128)  # lookup[v + 128] at position v & 0xFF
    unwritable = by_byte < 0
    if unwritable[index].any():
        bad = sorted({int(v) for v in np.unique(values[unwritable[index]])})
        raise MapFormatError(
            meta.image,
            "mode",
            f"cell values {bad[:8]} cannot be written in mode {meta.mode} with thresholds "
            f"{meta.free_thresh} / {meta.occupied_thresh}",
        )
    return np.maximum(by_byte, 0).astype(np.uint8)[index]


def encode_pgm(gray: np.ndarray, resolution: float) -> bytes:
    """A binary PGM (P5) as map_saver writes it."""
    h, w = gray.shape
    header = f"P5\n# CREATOR: explorl {resolution:.3f} m/pix\n{w} {h}\n255\n".encode("ascii")
    return header + np.ascontiguousarray(gray, dtype=np.uint8).tobytes()


def save_map(
    grid: GridMap,
    yaml_path: str | Path,
    *,
    image_format: str = "pgm",
    mode: str | None = None,
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.196,
) -> Path:
    """Write ``grid`` as map_server YAML + image beside it (atomically). Returns the YAML path.

    ``mode`` defaults to ``trinary`` when the grid holds only -1/0/100, else ``scale``.
    """
    yaml_path = Path(yaml_path)
    if image_format not in ("pgm", "png"):
        raise MapFormatError(yaml_path, "image", f"format must be pgm or png, got {image_format!r}")
    values = [CellState.UNKNOWN, CellState.FREE, CellState.OCCUPIED]  # in blocks: a big map's isin is GBs
    trinary_only = all(np.isin(grid.data[r0:r1], values).all() for r0, r1 in grid.row_blocks())
    mode = mode or ("trinary" if trinary_only else "scale")
    transparent = np.flipud(grid.data == CellState.UNKNOWN) if mode == "scale" else None
    if transparent is not None and transparent.any():
        image_format = "png"  # unknown needs an alpha channel in scale mode; PGM has none
    image_name = yaml_path.with_suffix(f".{image_format}").name
    meta = MapMetadata(
        image=image_name,
        resolution=grid.resolution,
        origin=grid.origin,
        negate=False,
        occupied_thresh=occupied_thresh,
        free_thresh=free_thresh,
        mode=mode,
    )
    gray = np.flipud(_value_to_gray(grid.data, meta))
    if image_format == "pgm":
        payload = encode_pgm(gray, grid.resolution)
    else:
        buf = io.BytesIO()
        if transparent is not None and transparent.any():
            alpha = np.where(transparent, 0, 255).astype(np.uint8)
            Image.fromarray(np.ascontiguousarray(np.stack([gray, alpha], axis=-1)), mode="LA").save(
                buf, format="PNG"
            )
        else:
            Image.fromarray(np.ascontiguousarray(gray), mode="L").save(buf, format="PNG")
        payload = buf.getvalue()
    atomic_write_bytes(yaml_path.parent / image_name, payload)
    text = yaml.safe_dump(meta.to_yaml_dict(), sort_keys=False)
    atomic_write_bytes(yaml_path, text.encode("utf-8"))
    return yaml_path
