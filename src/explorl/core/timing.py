"""Wall time per stage for ``explorl bench profile``: off (a no-op) unless a profile is being taken.

    with collecting() as times:       # the profile of everything run inside
        ...
        with stage("clustering"):     # anywhere below; costs one dict lookup when off
            ...

Stages are coarse (a few per decision, never inside a hot loop), so the timing itself costs nothing
measurable; nested stages are each counted in full (the profile subtracts where it nests them).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

_active: dict[str, float] | None = None


@contextmanager
def collecting() -> Iterator[dict[str, float]]:
    """Collect the stages timed inside into the yielded dict (seconds per stage name)."""
    global _active
    before, _active = _active, {}
    try:
        yield _active
    finally:
        _active = before


@contextmanager
def stage(name: str) -> Iterator[None]:
    """Time the block as stage ``name`` when a profile is being collected."""
    if _active is None:
        yield
        return
    t0 = time.perf_counter()
    try:
        yield
    finally:
        if _active is not None:
            _active[name] = _active.get(name, 0.0) + time.perf_counter() - t0
