"""The workspace's SQLite store of episodes and their decisions (``explorl-runs/explorl.db``).

One episode with all its decisions and candidates is written in one transaction, so an interrupted
run leaves the database as it was before that episode. Foreign keys cascade: deleting an episode
deletes its decisions and candidates.

A config is stored once per dataset: ``(dataset, config_hash)`` is UNIQUE, and :meth:`Store.add_episode`
checks inside its transaction, so a second writer of a finished config adds nothing (a failed
episode's row is replaced by the rerun's). A database written before the key existed is deduplicated
when it is opened (a finished row kept over a failed one, the first over later ones).
"""

from __future__ import annotations

import hashlib
import json
import math
import sqlite3
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from explorl.core.errors import ExplorlError

OPEN_RETRY_S = 10.0
"""how long opening a store locked by another process's first open is retried [s]"""

SCHEMA = """
CREATE TABLE IF NOT EXISTS episodes (
    id INTEGER PRIMARY KEY,
    dataset TEXT,
    world TEXT NOT NULL,
    seed INTEGER,
    selector TEXT NOT NULL,
    config_hash TEXT,
    config_json TEXT,
    created REAL,
    exploration_time REAL,
    completed INTEGER,
    metrics_json TEXT
);
CREATE TABLE IF NOT EXISTS decisions (
    id INTEGER PRIMARY KEY,
    episode_id INTEGER NOT NULL REFERENCES episodes(id) ON DELETE CASCADE,
    k INTEGER NOT NULL,
    t REAL,
    x REAL, y REAL, qx REAL, qy REAL, qz REAL, qw REAL,
    chosen INTEGER,
    outcome TEXT,
    travel_s REAL,
    new_area_m2 REAL
);
CREATE TABLE IF NOT EXISTS candidates (
    decision_id INTEGER NOT NULL REFERENCES decisions(id) ON DELETE CASCADE,
    idx INTEGER NOT NULL,
    x REAL, y REAL, utility REAL, gain REAL, novelty REAL, path_length REAL,
    PRIMARY KEY (decision_id, idx)
);
CREATE INDEX IF NOT EXISTS decisions_by_episode ON decisions(episode_id, k);
CREATE INDEX IF NOT EXISTS episodes_by_dataset ON episodes(dataset);
"""
UNIQUE_CONFIG = """
CREATE UNIQUE INDEX IF NOT EXISTS episodes_unique_config ON episodes(dataset, config_hash)
WHERE dataset IS NOT NULL AND config_hash IS NOT NULL;
"""


@dataclass(frozen=True)
class CandidateRow:
    x: float
    y: float
    utility: float | None = None
    gain: float | None = None
    novelty: float | None = None
    path_length: float | None = None


@dataclass(frozen=True)
class DecisionRow:
    t: float
    x: float
    y: float
    yaw: float
    candidates: tuple[CandidateRow, ...]
    chosen: int | None
    outcome: str | None = None
    """'reached' | 'aborted' | 'cancelled' | 'replaced' | 'unfinished' | None (imported)"""
    travel_s: float | None = None
    new_area_m2: float | None = None
    quat: tuple[float, float, float, float] | None = None
    """the recorded orientation (qx, qy, qz, qw) as read (an imported CSV, the store); None: from yaw"""

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        """(qx, qy, qz, qw): the recorded one if any, else that of the planar heading."""
        if self.quat is not None:
            return self.quat
        return 0.0, 0.0, math.sin(self.yaw / 2), math.cos(self.yaw / 2)

    @property
    def best(self) -> int | None:
        """Index of the highest-utility candidate (None without utilities)."""
        us = [c.utility for c in self.candidates]
        if not us or any(u is None for u in us):
            return None
        return max(range(len(us)), key=lambda i: us[i])  # type: ignore[arg-type,return-value]


@dataclass(frozen=True)
class EpisodeRow:
    id: int
    dataset: str | None
    world: str
    seed: int | None
    selector: str
    config_hash: str | None
    exploration_time: float | None
    completed: bool | None
    metrics: dict[str, Any] = field(default_factory=dict)


def config_hash(config: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()[:16]


class Store:
    """A SQLite file; open with ``Store(path)`` (created if missing), close with ``close()``."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = self._open()
        self.already_stored = 0
        """episodes :meth:`add_episode` did not write because their config was stored already"""
        self.deduplicated = self._unique_configs()
        """duplicate rows removed when this database was opened (written before the UNIQUE key)"""

    def _open(self) -> sqlite3.Connection:
        """Connect, switch to WAL and create the schema. Two processes opening a new store at once can
        find it locked while the other switches the journal mode, which SQLite reports at once instead
        of waiting: the open is retried for up to ``OPEN_RETRY_S`` before it is refused."""
        deadline = time.monotonic() + OPEN_RETRY_S
        while True:
            db = None
            try:
                db = sqlite3.connect(str(self.path), isolation_level=None)
                db.execute("PRAGMA foreign_keys = ON")
                db.execute("PRAGMA journal_mode = WAL")
                db.executescript(SCHEMA)
                return db
            except sqlite3.DatabaseError as exc:
                if db is not None:
                    db.close()
                if not isinstance(exc, sqlite3.OperationalError):
                    raise ExplorlError(f"{self.path}: not an explorl database ({exc})") from exc
                if "locked" in str(exc) and time.monotonic() < deadline:
                    time.sleep(0.05)
                    continue
                # read-only, locked for longer, no space, cannot open
                raise ExplorlError(f"{self.path}: cannot use the store ({exc})") from exc

    def _unique_configs(self) -> int:
        try:
            self._db.executescript(UNIQUE_CONFIG)
            return 0
        except sqlite3.IntegrityError:
            pass
        with self.transaction() as db:
            rows = db.execute(
                "SELECT id, dataset, config_hash, metrics_json FROM episodes"
                " WHERE dataset IS NOT NULL AND config_hash IS NOT NULL ORDER BY id"
            ).fetchall()
            keep: dict[tuple[str, str], tuple[int, bool]] = {}
            drop: list[int] = []
            for rid, ds, h, mj in rows:
                ok = not (mj and json.loads(mj).get("failed"))
                if (ds, h) not in keep:
                    keep[(ds, h)] = (rid, ok)
                elif ok and not keep[(ds, h)][1]:
                    drop.append(keep[(ds, h)][0])
                    keep[(ds, h)] = (rid, ok)
                else:
                    drop.append(rid)
            db.executemany("DELETE FROM episodes WHERE id = ?", [(i,) for i in drop])
            db.execute(UNIQUE_CONFIG.strip().rstrip(";"))
        return len(drop)

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield self._db
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    def add_episode(
        self,
        *,
        world: str,
        selector: str,
        decisions: list[DecisionRow],
        seed: int | None = None,
        dataset: str | None = None,
        config: dict[str, Any] | None = None,
        metrics: dict[str, Any] | None = None,
    ) -> int:
        """Write an episode with all its decisions in one transaction; returns its id.

        With a ``dataset`` and a ``config``, a config already stored there is not written again: a
        finished one returns the stored id (and counts in ``already_stored``), a failed one is
        replaced."""
        m = metrics or {}
        key = config_hash(config) if config else None
        with self.transaction() as db:
            if dataset is not None and key is not None:
                old = db.execute(
                    "SELECT id, metrics_json FROM episodes WHERE dataset = ? AND config_hash = ?",
                    (dataset, key),
                ).fetchone()
                if old is not None:
                    if not (old[1] and json.loads(old[1]).get("failed")):
                        self.already_stored += 1
                        return int(old[0])
                    db.execute("DELETE FROM episodes WHERE id = ?", (old[0],))
            cur = db.execute(
                "INSERT INTO episodes (dataset, world, seed, selector, config_hash, config_json, created,"
                " exploration_time, completed, metrics_json) VALUES (?,?,?,?,?,?,?,?,?,?)",
                (
                    dataset,
                    world,
                    seed,
                    selector,
                    key,
                    json.dumps(config, default=str) if config else None,
                    time.time(),
                    m.get("exploration_time"),
                    None if "completed" not in m else int(bool(m["completed"])),
                    json.dumps({k: v for k, v in m.items() if k != "config"}, default=str) if m else None,
                ),
            )
            ep = int(cur.lastrowid or 0)
            for k, d in enumerate(decisions):
                qx, qy, qz, qw = d.quaternion
                cur = db.execute(
                    "INSERT INTO decisions (episode_id, k, t, x, y, qx, qy, qz, qw, chosen, outcome,"
                    " travel_s, new_area_m2) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)",
                    (ep, k, d.t, d.x, d.y, qx, qy, qz, qw, d.chosen, d.outcome, d.travel_s, d.new_area_m2),
                )
                did = int(cur.lastrowid or 0)
                db.executemany(
                    "INSERT INTO candidates (decision_id, idx, x, y, utility, gain, novelty, path_length)"
                    " VALUES (?,?,?,?,?,?,?,?)",
                    [
                        (did, i, c.x, c.y, c.utility, c.gain, c.novelty, c.path_length)
                        for i, c in enumerate(d.candidates)
                    ],
                )
        return ep

    def episodes(self, dataset: str | None = None) -> list[EpisodeRow]:
        q = "SELECT id, dataset, world, seed, selector, config_hash, exploration_time, completed,"
        q += " metrics_json FROM episodes"
        q += (" WHERE dataset = ?" if dataset is not None else "") + " ORDER BY id"
        rows = self._db.execute(q, (dataset,) if dataset is not None else ()).fetchall()
        return [
            EpisodeRow(
                r[0],
                r[1],
                r[2],
                r[3],
                r[4],
                r[5],
                r[6],
                None if r[7] is None else bool(r[7]),
                json.loads(r[8]) if r[8] else {},
            )
            for r in rows
        ]

    def decisions(self, episode_id: int) -> list[DecisionRow]:
        rows = self._db.execute(
            "SELECT id, t, x, y, qx, qy, qz, qw, chosen, outcome, travel_s, new_area_m2 FROM decisions"
            " WHERE episode_id = ? ORDER BY k",
            (episode_id,),
        ).fetchall()
        out = []
        for did, t, x, y, qx, qy, qz, qw, chosen, outcome, travel, area in rows:
            cands = self._db.execute(
                "SELECT x, y, utility, gain, novelty, path_length FROM candidates WHERE decision_id = ?"
                " ORDER BY idx",
                (did,),
            ).fetchall()
            out.append(
                DecisionRow(
                    t,
                    x,
                    y,
                    2.0 * math.atan2(qz, qw),
                    tuple(CandidateRow(*c) for c in cands),
                    chosen,
                    outcome,
                    travel,
                    area,
                    (qx, qy, qz, qw),
                )
            )
        return out

    def datasets(self) -> dict[str, int]:
        rows = self._db.execute(
            "SELECT dataset, COUNT(*) FROM episodes WHERE dataset IS NOT NULL"
            " GROUP BY dataset ORDER BY dataset"
        ).fetchall()
        return {r[0]: int(r[1]) for r in rows}

    def delete_dataset(self, dataset: str) -> int:
        with self.transaction() as db:
            return int(db.execute("DELETE FROM episodes WHERE dataset = ?", (dataset,)).rowcount)

    def finished_hashes(self, dataset: str) -> set[str]:
        """Config hashes of the dataset's episodes that ran to their end (failed ones excluded)."""
        rows = self._db.execute(
            "SELECT config_hash, metrics_json FROM episodes WHERE dataset = ? AND config_hash IS NOT NULL",
            (dataset,),
        ).fetchall()
        return {r[0] for r in rows if not (r[1] and json.loads(r[1]).get("failed"))}

    def delete_failed(self, dataset: str) -> int:
        """Drop the dataset's failed episodes (before they are run again); returns how many."""
        q = "SELECT id, metrics_json FROM episodes WHERE dataset = ?"
        rows = self._db.execute(q, (dataset,)).fetchall()
        ids = [r[0] for r in rows if r[1] and json.loads(r[1]).get("failed")]
        with self.transaction() as db:
            db.executemany("DELETE FROM episodes WHERE id = ?", [(i,) for i in ids])
        return len(ids)
