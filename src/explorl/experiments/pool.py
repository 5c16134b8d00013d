"""Episodes in a process pool (one process per core by default), BLAS / numba pinned in every worker."""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from explorl.core.threads import single_threaded_workers
from explorl.sim.episode import EpisodeConfig, run_episode


def run_one(cfg: EpisodeConfig) -> dict[str, Any]:
    """One episode's metrics as a dict, without its config (top-level so a process pool can pickle it)."""
    return run_episode(cfg).metrics.to_dict(with_config=False)


def run_many(
    configs: list[EpisodeConfig],
    jobs: int | None = None,
    on_done: Callable[[Any], None] | None = None,
    fn: Callable[[EpisodeConfig], Any] = run_one,
) -> list[Any]:
    """``fn`` (a top-level function) on every config, in parallel when ``jobs`` > 1; results in the
    order of ``configs``, ``on_done`` called on each as it finishes."""
    jobs = jobs or os.cpu_count() or 1
    out: list[Any] = [None] * len(configs)
    if jobs <= 1:
        for i, c in enumerate(configs):
            out[i] = fn(c)
            if on_done:
                on_done(out[i])
        return out
    import multiprocessing as mp

    with single_threaded_workers():
        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
            futs = {pool.submit(fn, c): i for i, c in enumerate(configs)}
            for f in as_completed(futs):
                out[futs[f]] = f.result()
                if on_done:
                    on_done(out[futs[f]])
    return out
