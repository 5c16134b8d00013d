"""Exploration quality and cost: every selector on the study's worlds over many seeds.

Episodes run in a process pool (one process per core by default); each is the full loop with SLAM on
unless asked otherwise. Exploration time counts unfinished runs at the budget, as the issue asks.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from explorl.sim.episode import EpisodeConfig, run_episode

ORIGINAL_TIMES_S = {"explorb (one run, paper)": 560.0, "greedy (RL study runs)": 720.0}
"""exploration times the original system reported on aws_house at the same 0.2 m/s limit"""


def run_one(cfg: EpisodeConfig) -> dict[str, Any]:
    """One episode's metrics (top-level so a process pool can pickle it)."""
    res = run_episode(cfg)
    m = dict(res.metrics)
    m.pop("config", None)
    return m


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


@contextmanager
def single_threaded_workers() -> Iterator[None]:
    """One BLAS / numba thread per worker process started inside (the variables are inherited): with
    a thread per core in every worker the workers fight over the cores, and the ExplORB decisions
    (Cholesky of the pose graph) ran 5-10x slower."""
    saved = {k: os.environ.get(k) for k in _THREAD_VARS}
    for k in _THREAD_VARS:
        os.environ[k] = "1"
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def mean_ci(values: Iterable[float], level: float = 0.95) -> tuple[float, float]:
    """(mean, half-width of the Student-t confidence interval); half-width 0 for fewer than 2 values."""
    v = np.asarray(list(values), dtype=np.float64)
    if len(v) == 0:
        return math.nan, math.nan
    if len(v) < 2:
        return float(v.mean()), 0.0
    half = float(stats.t.ppf(0.5 + level / 2, len(v) - 1) * v.std(ddof=1) / math.sqrt(len(v)))
    return float(v.mean()), half


@dataclass(frozen=True)
class SelectorSummary:
    world: str
    selector: str
    runs: int
    completed: int
    time_mean_s: float
    time_ci_s: float
    coverage_mean: float
    path_mean_m: float
    t95_mean_s: float | None
    wall_per_600s: float

    def row(self) -> tuple[str, ...]:
        return (
            self.world,
            self.selector,
            f"{self.completed}/{self.runs}",
            f"{self.time_mean_s:.0f} ± {self.time_ci_s:.0f}",
            f"{100 * self.coverage_mean:.1f}",
            f"{self.path_mean_m:.0f}",
            "-" if self.t95_mean_s is None else f"{self.t95_mean_s:.0f}",
            f"{self.wall_per_600s:.2f}",
        )


HEADER = [
    "world",
    "selector",
    "completed",
    "time [s] (95% CI)",
    "coverage %",
    "path [m]",
    "t95 [s]",
    "wall/600 s",
]


def summarise(results: list[dict[str, Any]]) -> list[SelectorSummary]:
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for m in results:
        groups.setdefault((m["world"], m["selector"]), []).append(m)
    out = []
    for (world, sel), ms in sorted(groups.items()):
        tm, tci = mean_ci(m["exploration_time"] for m in ms)
        t95 = [m["t95"] for m in ms if m["t95"] is not None]
        wall = sum(m["wall_time"] for m in ms) / max(sum(m["exploration_time"] for m in ms), 1e-9) * 600
        out.append(
            SelectorSummary(
                world,
                sel,
                len(ms),
                sum(bool(m["completed"]) for m in ms),
                tm,
                tci,
                float(np.mean([m["coverage"] for m in ms])),
                float(np.mean([m["path_length"] for m in ms])),
                float(np.mean(t95)) if len(t95) == len(ms) else None,
                wall,
            )
        )
    return out


def run_one_with_records(cfg: EpisodeConfig) -> tuple[dict[str, Any], list[Any], dict[str, Any]]:
    """One episode's metrics, its decision rows and its config (for ``explorl dataset collect``)."""
    from dataclasses import asdict

    from explorl.sim.episode import decision_rows

    res = run_episode(cfg)
    m = dict(res.metrics)
    m.pop("config", None)
    return m, decision_rows(res), asdict(cfg)


HELDOUT = "heldout"
"""world-set name: seed k explores the generated world GENERATORS[k % 4]:(1000 + k), outside the
0-999 range the online trainer draws from"""
HELDOUT_FIRST_SEED = 1000


def heldout_world(seed: int) -> str:
    from explorl.world.generators import GENERATORS

    kinds = sorted(GENERATORS)
    return f"{kinds[seed % len(kinds)]}:{HELDOUT_FIRST_SEED + seed}"


@dataclass(frozen=True)
class PairedDifference:
    world: str
    selector: str
    baseline: str
    pairs: int
    diff_mean_s: float
    """mean over seeds of time(selector) - time(baseline); negative: the selector is faster"""
    diff_ci_s: float
    completed: int
    baseline_completed: int

    def row(self) -> tuple[str, ...]:
        sign = (
            "faster"
            if self.diff_mean_s + self.diff_ci_s < 0
            else ("slower" if self.diff_mean_s - self.diff_ci_s > 0 else "no difference")
        )
        return (
            self.world,
            self.selector,
            self.baseline,
            str(self.pairs),
            f"{self.diff_mean_s:+.0f} ± {self.diff_ci_s:.0f}",
            f"{self.completed} vs {self.baseline_completed}",
            sign,
        )


PAIRED_HEADER = ["world", "selector", "vs", "pairs", "time difference [s] (95% CI)", "completed", "at 95 %"]


def paired_differences(results: list[dict[str, Any]], subject: str) -> list[PairedDifference]:
    """``subject`` against every other selector, seed by seed on each world (unfinished runs at the
    budget, as in the summary)."""
    by: dict[tuple[str, str, int], dict[str, Any]] = {
        (m["world"], m["selector"], m["seed"]): m for m in results
    }
    worlds = sorted({m["world"] for m in results})
    others = sorted({m["selector"] for m in results} - {subject})
    out = []
    for w in worlds:
        for o in others:
            seeds = sorted(k for (ww, ss, k) in by if ww == w and ss == subject and (w, o, k) in by)
            if not seeds:
                continue
            d = [by[(w, subject, k)]["exploration_time"] - by[(w, o, k)]["exploration_time"] for k in seeds]
            mean, ci = mean_ci(d)
            out.append(
                PairedDifference(
                    w,
                    subject,
                    o,
                    len(seeds),
                    mean,
                    ci,
                    sum(bool(by[(w, subject, k)]["completed"]) for k in seeds),
                    sum(bool(by[(w, o, k)]["completed"]) for k in seeds),
                )
            )
    return out
