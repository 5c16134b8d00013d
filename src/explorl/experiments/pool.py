"""Episodes in a process pool (one process per core by default), BLAS / numba pinned in every worker."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import suppress
from dataclasses import replace
from typing import Any

from explorl.core.threads import map_pinned
from explorl.sim.episode import EpisodeConfig, run_episode


def run_one(cfg: EpisodeConfig) -> dict[str, Any]:
    """One episode's metrics as a dict, without its config (top-level so a process pool can pickle it)."""
    return run_episode(cfg).metrics.to_dict(with_config=False)


WARMUP_BUDGET_S = 20.0
"""simulated seconds of each warm-up episode (:func:`warm_up`)"""


def warm_up(configs: Sequence[EpisodeConfig]) -> None:
    """A short episode of every (selector, candidate set, cycle, SLAM mode) among ``configs`` (in the
    first world it runs in), results dropped. Without it a process's first episode also pays for
    loading the compiled kernels it is the first to call (0.4-0.7 s on aws_house, a sixth of an
    episode's wall time or more), and that lands on whichever selector runs first. Episodes are seeded
    on their own, so nothing they compute changes."""
    for cfg in warmup_configs(configs):
        # an episode that fails fails again when it runs for real, with its own one-line error; here
        # it would break the whole pool (a worker's initializer that raises)
        with suppress(Exception):
            run_episode(cfg)


def warmup_configs(configs: Sequence[EpisodeConfig]) -> list[EpisodeConfig]:
    """The first config of every (selector, candidate set, cycle, SLAM mode), cut to
    :data:`WARMUP_BUDGET_S`."""
    seen: dict[tuple[Any, ...], EpisodeConfig] = {}
    for c in configs:
        key = (c.selector, c.candidates, c.decide_every_s, c.perfect_slam)
        seen.setdefault(key, replace(c, budget_s=WARMUP_BUDGET_S))
    return list(seen.values())


def run_many(
    configs: Sequence[Any],
    jobs: int | None = None,
    on_done: Callable[[Any], None] | None = None,
    fn: Callable[[Any], Any] = run_one,
    warmup: bool = False,
) -> list[Any]:
    """``fn`` (a top-level function; :func:`run_one` on EpisodeConfigs by default) on every config
    (any picklable job), in parallel when ``jobs`` > 1; results in the
    order of ``configs``, ``on_done`` called on each as it finishes. ``warmup`` (EpisodeConfigs
    only): every worker first runs :func:`warm_up`, so the episodes' wall times are the steady
    state's."""
    init = (warm_up, (warmup_configs(configs),)) if warmup else None
    return map_pinned(fn, configs, jobs, on_done, warmup=init)
