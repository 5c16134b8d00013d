"""Episodes in a process pool (one process per core by default), BLAS / numba pinned in every worker."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from explorl.core.threads import map_pinned
from explorl.sim.episode import EpisodeConfig, run_episode


def run_one(cfg: EpisodeConfig) -> dict[str, Any]:
    """One episode's metrics as a dict, without its config (top-level so a process pool can pickle it)."""
    return run_episode(cfg).metrics.to_dict(with_config=False)


def run_many(
    configs: Sequence[Any],
    jobs: int | None = None,
    on_done: Callable[[Any], None] | None = None,
    fn: Callable[[Any], Any] = run_one,
) -> list[Any]:
    """``fn`` (a top-level function; :func:`run_one` on EpisodeConfigs by default) on every config
    (any picklable job), in parallel when ``jobs`` > 1; results in the
    order of ``configs``, ``on_done`` called on each as it finishes."""
    return map_pinned(fn, configs, jobs, on_done)
