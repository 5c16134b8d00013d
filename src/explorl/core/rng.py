"""Seeding: every random stream in explorl derives from an explicit integer seed.

Streams are named so that adding a consumer never shifts another consumer's numbers:
``make_rng(seed, "landmarks")`` and ``make_rng(seed, "odometry")`` are independent and stable.
"""

from __future__ import annotations

import zlib

import numpy as np


def _stream_key(name: str) -> int:
    return zlib.crc32(name.encode("utf-8"))


def make_rng(seed: int, *streams: str) -> np.random.Generator:
    """A numpy Generator for ``seed`` and an optional path of stream names."""
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    entropy = [int(seed), *(_stream_key(s) for s in streams)]
    return np.random.default_rng(np.random.SeedSequence(entropy))


def spawn_seeds(seed: int, n: int, stream: str = "spawn") -> list[int]:
    """``n`` independent 32-bit seeds derived from ``seed`` (e.g. one per episode)."""
    rng = make_rng(seed, stream)
    return [int(s) for s in rng.integers(0, 2**31 - 1, size=n)]
