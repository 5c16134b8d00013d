"""The ExplORB-SLAM-RL training-data files, read and written exactly as the original.

One file per run, one row per decision with at least two centroids, semicolon-separated, no header,
five Python-literal lists::

    [x,y];[qx,qy,qz,qw];[[cx,cy] x10, padded with [0.0,0.0]];[[u] x10, padded with [0]];[bx,by]

(robot position, orientation quaternion, centroids, their utilities, the chosen best centroid). Files
live in ``<env>/<N>/<NN>-<4 hex>.csv`` with N the number of runs in the set.
"""

from __future__ import annotations

import ast
import hashlib
import logging
import math
from pathlib import Path

from explorl.core.errors import ExplorlError
from explorl.core.fileio import atomic_write_text
from explorl.store.db import CandidateRow, DecisionRow, Store

SLOTS = 10
log = logging.getLogger(__name__)


class DatasetFormatError(ExplorlError):
    """``<file>:<line>: <problem>``"""


def _floats(value: object, n: int, what: str, where: str) -> list[float]:
    if not isinstance(value, list | tuple) or len(value) != n:
        raise DatasetFormatError(f"{where}: {what} must be a list of {n} numbers, got {value!r}")
    try:
        out = [float(v) for v in value]
    except (TypeError, ValueError):
        raise DatasetFormatError(f"{where}: {what} must hold numbers, got {value!r}") from None
    if not all(math.isfinite(v) for v in out):
        raise DatasetFormatError(f"{where}: {what} must be finite, got {value!r}")
    return out


def parse_row(line: str, where: str) -> DecisionRow:
    parts = line.strip().split(";")
    if len(parts) != 5:
        raise DatasetFormatError(f"{where}: expected 5 ';'-separated lists, got {len(parts)}")
    try:
        pos, quat, cents, utils, best = (ast.literal_eval(p.strip()) for p in parts)
    except (ValueError, SyntaxError) as exc:
        raise DatasetFormatError(f"{where}: not a Python literal list ({exc.__class__.__name__})") from None
    x, y = _floats(pos, 2, "position", where)
    qx, qy, qz, qw = _floats(quat, 4, "quaternion", where)
    if not isinstance(cents, list) or not isinstance(utils, list) or len(cents) != len(utils):
        raise DatasetFormatError(f"{where}: centroids and utilities must be lists of the same length")
    if len(cents) != SLOTS:
        raise DatasetFormatError(f"{where}: expected {SLOTS} centroid slots, got {len(cents)}")
    bx, by = _floats(best, 2, "best centroid", where)
    cands = []
    for c, u in zip(cents, utils, strict=True):
        cx, cy = _floats(c, 2, "centroid", where)
        (uu,) = _floats(u, 1, "utility", where)
        if cx == 0.0 and cy == 0.0:
            continue  # a padding slot
        cands.append(CandidateRow(cx, cy, uu))
    if not cands:
        raise DatasetFormatError(f"{where}: no centroid besides padding")
    chosen = min(range(len(cands)), key=lambda i: (cands[i].x - bx) ** 2 + (cands[i].y - by) ** 2)
    if math.hypot(cands[chosen].x - bx, cands[chosen].y - by) > 1e-6:
        raise DatasetFormatError(f"{where}: the best centroid [{bx}, {by}] is not one of the centroids")
    yaw = 2.0 * math.atan2(qz, qw)
    return DecisionRow(0.0, x, y, yaw, tuple(cands), chosen, quat=(qx, qy, qz, qw))


def read_file(path: str | Path) -> list[DecisionRow]:
    path = Path(path)
    rows = []
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise DatasetFormatError(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise DatasetFormatError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    for n, line in enumerate(text.splitlines(), start=1):
        if line.strip():
            rows.append(parse_row(line, f"{path}:{n}"))
    return rows


def _fmt(v: float) -> str:
    return repr(float(v))


def format_row(d: DecisionRow, where: str = "", quiet: bool = False) -> str | None:
    """The original line for a decision, or None when it has fewer than two candidates. More than
    ten candidates keep the ten with the highest utility (a warning, unless ``quiet``: the caller
    counts them)."""
    cands = list(d.candidates)
    if len(cands) < 2 or d.chosen is None:
        return None
    chosen = cands[d.chosen]
    if len(cands) > SLOTS:
        if not quiet:
            log.warning("%s%d centroids: keeping the %d with the highest utility", where, len(cands), SLOTS)
        cands = sorted(cands, key=lambda c: -(c.utility or 0.0))[:SLOTS]
        if chosen not in cands:
            cands[-1] = chosen
    qx, qy, qz, qw = d.quaternion
    pad = SLOTS - len(cands)
    cents = [f"[{_fmt(c.x)}, {_fmt(c.y)}]" for c in cands] + ["[0.0, 0.0]"] * pad
    utils = [f"[{_fmt(c.utility if c.utility is not None else 0.0)}]" for c in cands] + ["[0]"] * pad
    return ";".join(
        [
            f"[{_fmt(d.x)}, {_fmt(d.y)}]",
            f"[{_fmt(qx)}, {_fmt(qy)}, {_fmt(qz)}, {_fmt(qw)}]",
            "[" + ", ".join(cents) + "]",
            "[" + ", ".join(utils) + "]",
            f"[{_fmt(chosen.x)}, {_fmt(chosen.y)}]",
        ]
    )


def write_file(path: str | Path, decisions: list[DecisionRow]) -> int:
    """Write one run; returns the number of rows (decisions with >= 2 candidates). Decisions with
    more than ten candidates are cut to the ten best (one warning per file, with the count)."""
    lines = [r for d in decisions if (r := format_row(d, quiet=True)) is not None]
    cut = truncated_decisions(decisions)
    if cut:
        log.info("%s: %d decisions had more than %d centroids; kept the %d best", path, cut, SLOTS, SLOTS)
    atomic_write_text(path, "".join(line + "\n" for line in lines))
    return len(lines)


def truncated_decisions(decisions: list[DecisionRow]) -> int:
    """Decisions the original layout cuts to ten centroids."""
    return sum(1 for d in decisions if len(d.candidates) > SLOTS and d.chosen is not None)


def import_folder(store: Store, root: str | Path) -> dict[str, tuple[int, int]]:
    """Import ``root`` = ``.../<env>``: each ``<N>/`` subfolder becomes dataset ``<env>/<N>``, each file an
    episode. Returns {dataset: (files added, files stored already)}. Everything is parsed before
    anything is written; a file is identified by its name and sha256, so importing twice adds nothing."""
    root = Path(root)
    if not root.is_dir():
        raise DatasetFormatError(f"{root}: not a folder")
    env = root.name
    parsed: dict[str, list[tuple[Path, list[DecisionRow]]]] = {}
    for sub in sorted(p for p in root.iterdir() if p.is_dir()):
        files = sorted(sub.glob("*.csv"))
        if files:
            parsed[f"{env}/{sub.name}"] = [(f, read_file(f)) for f in files]
    if not parsed:
        raise DatasetFormatError(
            f"{root}: no <N>/*.csv files (expected the original train_data/<env> layout)"
        )
    out: dict[str, tuple[int, int]] = {}
    for name, runs in parsed.items():
        before = store.already_stored
        for f, rows in runs:
            digest = hashlib.sha256(f.read_bytes()).hexdigest()
            store.add_episode(
                world=env,
                selector="original",
                decisions=rows,
                dataset=name,
                config={"file": f.name, "sha256": digest},
            )
        again = store.already_stored - before
        out[name] = (len(runs) - again, again)
    return out


def export_dataset(store: Store, dataset: str, out_root: str | Path) -> list[Path]:
    """Write dataset ``<env>/<N>`` (or any name) in the original layout under ``out_root``."""
    eps = store.episodes(dataset)
    if not eps:
        raise DatasetFormatError(f"dataset {dataset!r}: not in {store.path}")
    # the original's <env>/<N>/: 'aws_house/20' goes to OUT/aws_house/20/; any other name keeps every
    # part ('experiment/NAME' goes to OUT/experiment/NAME/<N>/)
    parts = dataset.split("/")
    base = parts[:-1] if len(parts) > 1 and parts[-1] == str(len(eps)) else parts
    folder = Path(out_root).joinpath(*base) / str(len(eps))
    paths = []
    for k, ep in enumerate(eps):
        decisions = store.decisions(ep.id)
        tag = hashlib.sha1(f"{dataset}:{ep.id}".encode()).hexdigest()[:4]
        p = folder / f"{k:02d}-{tag}.csv"
        write_file(p, decisions)
        paths.append(p)
    return paths
