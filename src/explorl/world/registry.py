"""Resolve a world spec to a :class:`World`.

Specs: a built-in name (``aws_house``, ``aws_bookstore``), a generator with a seed (``house:7``,
``office:3``, ``bookstore:0``, ``maze:12``) and optionally an outer size in metres (``house:7@16x12``;
default :data:`explorl.world.generators.DEFAULT_SIZES`), a map_server YAML path
(``path/to/map.yaml``), or the name of a map registered with ``explorl maps import`` in the workspace
(``<workspace>/maps.json``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from explorl.core.errors import ExplorlError
from explorl.core.fileio import atomic_write_text, check_name
from explorl.core.types import Pose2
from explorl.world.generators import GENERATORS, GeneratorParams, generate
from explorl.world.layouts import BUILTIN_LAYOUTS
from explorl.world.world import World, world_from_layout, world_from_map_file

REGISTRY_FILE = "maps.json"


@dataclass(frozen=True)
class RegisteredMap:
    name: str
    path: str
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _registry_path(workspace: Path) -> Path:
    return Path(workspace) / REGISTRY_FILE


def read_registry(workspace: str | Path) -> dict[str, RegisteredMap]:
    path = _registry_path(Path(workspace))
    if not path.exists():
        return {}
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        return {
            k: RegisteredMap(k, v["path"], tuple(v.get("start", (0.0, 0.0, 0.0)))) for k, v in doc.items()
        }
    except (json.JSONDecodeError, KeyError, TypeError, AttributeError) as exc:
        raise ExplorlError(f"{path}: unreadable map registry ({exc})") from None


def register_map(workspace: str | Path, entry: RegisteredMap) -> None:
    """Add or replace a map in the workspace registry (atomic write)."""
    workspace = Path(workspace)
    check_name(entry.name, "map name")
    reg = read_registry(workspace)
    if entry.name in BUILTIN_LAYOUTS or entry.name in GENERATORS:
        raise ExplorlError(f"map name {entry.name!r} is reserved for a built-in world or generator")
    reg[entry.name] = entry
    payload = {k: {"path": v.path, "start": list(v.start)} for k, v in sorted(reg.items())}
    atomic_write_text(_registry_path(workspace), json.dumps(payload, indent=2))


def builtin_names() -> list[str]:
    return list(BUILTIN_LAYOUTS)


def load_world(
    spec: str,
    seed: int = 0,
    resolution: float = 0.05,
    workspace: str | Path | None = None,
    start: Pose2 | None = None,
) -> World:
    """The world named by ``spec`` (see the module docstring); landmarks seeded by ``seed``."""
    if spec in BUILTIN_LAYOUTS:
        return world_from_layout(BUILTIN_LAYOUTS[spec](), seed=seed, resolution=resolution)
    if ":" in spec and spec.split(":", 1)[0] in GENERATORS:
        kind, _, seed_text = spec.partition(":")
        seed_text, at, size_text = seed_text.partition("@")
        try:
            gen_seed = int(seed_text)
        except ValueError:
            raise ExplorlError(f"world {spec!r}: generator seed must be an integer, e.g. {kind}:7") from None
        if gen_seed < 0:
            raise ExplorlError(f"world {spec!r}: generator seed must be >= 0")
        params = None
        if at:
            try:
                w, h = (float(v) for v in size_text.lower().split("x"))
                params = GeneratorParams(width_m=w, height_m=h)
            except ValueError:
                raise ExplorlError(
                    f"world {spec!r}: size must be WIDTHxHEIGHT in metres, e.g. {kind}:7@16x12"
                ) from None
            except ExplorlError as exc:
                raise ExplorlError(f"world {spec!r}: {exc}") from None
        return world_from_layout(generate(kind, gen_seed, params), seed=seed, resolution=resolution)
    if spec.endswith((".yaml", ".yml")):
        return world_from_map_file(spec, seed=seed, spawn=start)
    if workspace is not None:
        reg = read_registry(workspace)
        if spec in reg:
            entry = reg[spec]
            return world_from_map_file(
                entry.path, seed=seed, spawn=start or Pose2.from_array(entry.start), name=entry.name
            )
    choices = ", ".join([*BUILTIN_LAYOUTS, *(f"{g}:SEED" for g in GENERATORS), "FILE.yaml"])
    raise ExplorlError(f"unknown world {spec!r}; use one of {choices} or a name from 'explorl maps list'")
