"""Packages import only downward, in the layer order of docs/architecture.md.

Every ``import explorl.X`` / ``from explorl.X import ...`` in ``src/explorl`` is read from the source
(function-level imports included), so a lazy import cannot hide an upward dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src" / "explorl"

LAYERS: list[tuple[str, ...]] = [
    ("core",),
    ("world", "robot", "store"),
    ("sensors",),
    ("slam", "viz"),
    ("frontiers", "navigation"),
    ("decision",),
    ("cycle",),
    ("sim",),
    ("rl",),
    ("experiments",),
    ("bench",),
    ("ros",),
    ("cli",),
]
"""lowest first; a package may import its own layer's packages and those below"""

RANK = {pkg: i for i, layer in enumerate(LAYERS) for pkg in layer}


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module))
    return [(ln, m) for ln, m in out if m == "explorl" or m.startswith("explorl.")]


def test_every_package_has_a_layer() -> None:
    pkgs = {p.name for p in SRC.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    pkgs |= {p.name for p in SRC.iterdir() if p.is_dir() and any(p.glob("*.py"))}
    pkgs.discard("__pycache__")
    assert pkgs - set(RANK) == set(), "add the new package to LAYERS and docs/architecture.md"


@pytest.mark.parametrize("path", sorted(SRC.rglob("*.py")), ids=lambda p: str(p.relative_to(SRC)))
def test_imports_go_downward(path: Path) -> None:
    rel = path.relative_to(SRC)
    if len(rel.parts) == 1:
        return  # the package root (explorl/__init__.py) sits above every layer
    own = rel.parts[0]
    bad = []
    for line, module in _imports(path):
        parts = module.split(".")
        if len(parts) < 2:
            if own != "cli":  # the command may read the root's __version__; nothing else may
                bad.append(f"line {line}: import of the package root {module}")
            continue
        target = parts[1]
        if target in RANK and RANK[target] > RANK[own]:
            bad.append(f"line {line}: {own} imports {module} (layer {target} is above)")
    assert not bad, "\n".join(bad)
