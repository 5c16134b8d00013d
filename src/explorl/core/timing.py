"""Wall time per stage for ``explorl bench profile``: off (a no-op) unless a profile is being taken.

    with collecting() as times:       # the profile of everything run inside
        ...
        with stage("clustering"):     # anywhere below; costs one dict lookup when off
            ...

Stages are coarse (a few per decision, two per simulation step), so the timing itself costs nothing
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


class _Stage:
    """Times its block as one stage of the profile being collected."""

    __slots__ = ("name", "t0")

    def __init__(self, name: str) -> None:
        self.name = name
        self.t0 = 0.0

    def __enter__(self) -> None:
        self.t0 = time.perf_counter()

    def __exit__(self, *exc: object) -> None:
        if _active is not None:
            _active[self.name] = _active.get(self.name, 0.0) + time.perf_counter() - self.t0


class _Off:
    """The stage when no profile is collected: nothing to do (one shared object, no generator: the
    episode loop enters two stages every simulation step)."""

    __slots__ = ()

    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> None:
        return None


_OFF = _Off()


def stage(name: str) -> _Stage | _Off:
    """Time the block as stage ``name`` when a profile is being collected (``with stage(name):``)."""
    return _OFF if _active is None else _Stage(name)
