"""Statistics of episode sets: mean with a Student-t interval, per-selector summaries, paired
seed-by-seed differences. Exploration time counts unfinished runs at the budget; ``completed`` is by
``coverage_free``."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats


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
    turning_mean_s: float | None = None
    """mean time turning in place (``turning_in_place_s``; None when a run lacks it)"""
    artefact_mean_s: float | None = None
    """mean time toward artefact goals (``artefact_goal_s``: frontiers in front of wall faces the lidar
    never hit; None when a run lacks it)"""

    def row(self) -> tuple[str, ...]:
        return (
            self.world,
            self.selector,
            f"{self.completed}/{self.runs}",
            f"{self.time_mean_s:.0f} ± {self.time_ci_s:.0f}",
            f"{100 * self.coverage_mean:.1f}",
            f"{self.path_mean_m:.0f}",
            "-" if self.turning_mean_s is None else f"{self.turning_mean_s:.0f}",
            "-" if self.artefact_mean_s is None else f"{self.artefact_mean_s:.0f}",
            "-" if self.t95_mean_s is None else f"{self.t95_mean_s:.0f}",
            f"{self.wall_per_600s:.2f}",
        )


HEADER = [
    "world",
    "selector",
    "completed",
    "time [s] (95% CI)",
    "coverage_free %",
    "path [m]",
    "turning [s]",
    "to artefacts [s]",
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
        turning = [float(m["turning_in_place_s"]) for m in ms if m.get("turning_in_place_s") is not None]
        artefact = [float(m["artefact_goal_s"]) for m in ms if m.get("artefact_goal_s") is not None]
        out.append(
            SelectorSummary(
                world,
                sel,
                len(ms),
                sum(bool(m["completed"]) for m in ms),
                tm,
                tci,
                float(np.mean([m["coverage_free"] for m in ms])),
                float(np.mean([m["path_length"] for m in ms])),
                float(np.mean(t95)) if len(t95) == len(ms) else None,
                wall,
                float(np.mean(turning)) if len(turning) == len(ms) else None,
                float(np.mean(artefact)) if len(artefact) == len(ms) else None,
            )
        )
    return out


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
    baseline_mean_s: float = float("nan")
    """the baseline's mean time over the same seeds (for the relative difference)"""
    p_value: float = float("nan")
    """two-sided paired t-test of the differences (the test behind the CI)"""
    p_holm: float | None = None
    """``p_value`` Holm-adjusted over the comparisons shown together (:func:`holm`); None: alone"""

    @property
    def relative(self) -> float:
        """the mean difference as a fraction of the baseline's mean time"""
        return self.diff_mean_s / self.baseline_mean_s if self.baseline_mean_s > 0 else float("nan")

    def row(self) -> tuple[str, ...]:
        if self.p_holm is None:  # one comparison: the CI says it
            differs = self.diff_mean_s - self.diff_ci_s > 0 or self.diff_mean_s + self.diff_ci_s < 0
            p_text = f"{self.p_value:.3f}" if math.isfinite(self.p_value) else "-"
        else:
            differs = self.p_holm < 0.05
            p_text = f"{self.p_holm:.3f} (Holm)"
        sign = ("faster" if self.diff_mean_s < 0 else "slower") if differs else "no difference"
        return (
            self.world,
            self.selector,
            self.baseline,
            str(self.pairs),
            f"{self.diff_mean_s:+.0f} ± {self.diff_ci_s:.0f}",
            f"{100 * self.relative:+.1f} ± {100 * self.diff_ci_s / self.baseline_mean_s:.1f} %"
            if self.baseline_mean_s > 0
            else "-",
            f"{self.completed} vs {self.baseline_completed}",
            p_text,
            sign,
        )


PAIRED_HEADER = [
    "world", "selector", "vs", "pairs", "time difference [s] (95% CI)", "of vs's time", "completed",
    "p", "at 5 %",
]  # fmt: skip


def holm(p_values: list[float]) -> list[float]:
    """Holm's step-down adjustment of ``p_values`` (family-wise error over all of them); NaN stays NaN."""
    idx = [i for i, p in enumerate(p_values) if math.isfinite(p)]
    order = sorted(idx, key=lambda i: p_values[i])
    m = len(order)
    out = [math.nan] * len(p_values)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p_values[i]))
        out[i] = running
    return out


def with_holm(diffs: list[PairedDifference]) -> list[PairedDifference]:
    """The comparisons with their p-values Holm-adjusted together (when there is more than one)."""
    import dataclasses

    if len(diffs) < 2:
        return diffs
    adjusted = holm([d.p_value for d in diffs])
    return [
        dataclasses.replace(d, p_holm=a if math.isfinite(a) else None)
        for d, a in zip(diffs, adjusted, strict=True)
    ]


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
            p = math.nan
            if len(d) >= 2 and np.std(d) > 0:
                p = float(stats.ttest_1samp(d, 0.0).pvalue)
            elif len(d) >= 2:
                p = 1.0 if mean == 0 else 0.0  # identical differences: no spread to test against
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
                    float(np.mean([by[(w, o, k)]["exploration_time"] for k in seeds])),
                    p,
                )
            )
    return out


def world_kind(spec: str) -> str:
    """The generator of a generated world's spec (``house:1003``, ``office:0@44x36`` -> its name before
    the colon); any other spec (a map file, a named world) is its own kind."""
    name, sep, rest = spec.partition(":")
    plain = rest and not any(c in rest for c in "/\\")
    return name if sep and plain and name.isidentifier() else spec


def split_by_kind(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The runs of each world set whose runs explore more than one generator (``heldout``), each renamed
    ``SET · GENERATOR``, for paired differences within one generator; [] when no world is such a set."""

    def kind(m: dict[str, Any]) -> str:
        return world_kind(str(m.get("world_spec", m["world"])))

    kinds: dict[str, set[str]] = {}
    for m in results:
        kinds.setdefault(m["world"], set()).add(kind(m))
    mixed = {w for w, k in kinds.items() if len(k) > 1}
    return [{**m, "world": f"{m['world']} · {kind(m)}"} for m in results if m["world"] in mixed]


@dataclass(frozen=True)
class CompletionCurve:
    """Kaplan-Meier estimate of the fraction of runs completed by time t, a run that did not complete
    being censored at its end (the budget) instead of counted as completing there."""

    selector: str
    runs: int
    completed: int
    t: np.ndarray
    fraction: np.ndarray
    """1 - S(t) at ``t`` (a step function, right-continuous)"""
    median_s: float
    """the time by which half the runs complete (inf when fewer than half do)"""


def completion_curve(selector: str, times: list[float], completed: list[bool]) -> CompletionCurve:
    """:class:`CompletionCurve` of runs with exploration times ``times`` (unfinished: at the budget)."""
    done = [t for t, c in zip(times, completed, strict=True) if c]
    cens = [t for t, c in zip(times, completed, strict=True) if not c]
    if not done:
        return CompletionCurve(selector, len(times), 0, np.zeros(1), np.zeros(1), math.inf)
    res = stats.ecdf(stats.CensoredData(uncensored=done, right=cens))
    t = np.asarray(res.sf.quantiles, dtype=np.float64)
    frac = 1.0 - np.asarray(res.sf.probabilities, dtype=np.float64)
    half = np.nonzero(frac >= 0.5)[0]
    return CompletionCurve(
        selector, len(times), len(done), t, frac, float(t[half[0]]) if len(half) else math.inf
    )


def logrank_p(times_a: list[float], done_a: list[bool], times_b: list[float], done_b: list[bool]) -> float:
    """Two-sided log-rank test of two sets of runs' time to completion (unfinished runs censored)."""
    if not any(done_a) and not any(done_b):
        return math.nan

    def data(times: list[float], done: list[bool]) -> Any:
        return stats.CensoredData(
            uncensored=[t for t, c in zip(times, done, strict=True) if c],
            right=[t for t, c in zip(times, done, strict=True) if not c],
        )

    return float(stats.logrank(data(times_a, done_a), data(times_b, done_b)).pvalue)


ORIGINAL_DISTANCE_SCORE = {"spearman_euclid": -0.40, "nearest_pct": 33.0, "farthest_pct": 25.0}
"""the original's own decision logs (the RL study's 73 CSVs, 648 decisions with >= 3 centroids):
median Spearman of utility against distance within a decision, and how often the pick (its argmax)
is the nearest / the farthest centroid (distances from the robot: the logs hold no paths)"""


@dataclass(frozen=True)
class DistanceScoreStats:
    """How a selector's recorded score depends on distance within a decision (decisions with >= 3
    candidates and a score for each)."""

    world: str
    selector: str
    decisions: int
    spearman_euclid: float
    """median over decisions of Spearman(distance from the robot, score); decisions whose scores are
    all equal do not count"""
    spearman_path: float
    """the same against the planned path's length"""
    nearest_pct: float
    """the argmax of the score is the candidate nearest the robot [%]"""
    farthest_pct: float
    chance_nearest_pct: float
    """the same for a uniform random pick (mean of 1/n): the trivial baseline"""
    pick_path_m: float
    """mean planned path of the argmax ..."""
    candidate_path_m: float
    """... beside the mean over all candidates"""

    def row(self) -> tuple[str, ...]:
        return (
            self.world,
            self.selector,
            str(self.decisions),
            f"{self.spearman_euclid:+.2f}",
            f"{self.spearman_path:+.2f}",
            f"{self.nearest_pct:.0f}",
            f"{self.farthest_pct:.0f}",
            f"{self.chance_nearest_pct:.0f}",
            f"{self.pick_path_m:.1f} / {self.candidate_path_m:.1f}",
        )


DISTANCE_SCORE_HEADER = [
    "world", "selector", "decisions", "Spearman(dist, score)", "Spearman(path, score)", "pick nearest %",
    "pick farthest %", "random pick nearest %", "pick / mean path [m]",
]  # fmt: skip


def distance_score_stats(world: str, selector: str, rows: Iterable[Any]) -> DistanceScoreStats | None:
    """:class:`DistanceScoreStats` of decision rows (``store.db.DecisionRow``); None when no decision
    has >= 3 scored candidates."""
    rho_e: list[float] = []
    rho_p: list[float] = []
    nearest = farthest = 0
    chance: list[float] = []
    pick_path: list[float] = []
    cand_path: list[float] = []
    n_dec = 0
    for r in rows:
        cands = r.candidates
        if len(cands) < 3 or any(c.utility is None or math.isnan(c.utility) for c in cands):
            continue  # -inf (the rate of a disconnected hallucinated graph) ranks last, as 0 does
        score = np.array([c.utility for c in cands], dtype=np.float64)
        dist = np.hypot([c.x - r.x for c in cands], [c.y - r.y for c in cands])
        n_dec += 1
        best = int(np.argmax(score))
        nearest += int(best == int(np.argmin(dist)))
        farthest += int(best == int(np.argmax(dist)))
        chance.append(1.0 / len(cands))
        varies = len(set(score.tolist())) > 1
        if varies:
            rho_e.append(float(stats.spearmanr(dist, score).statistic))
        paths = [c.path_length for c in cands]
        if all(p is not None for p in paths):
            parr = np.asarray(paths, dtype=np.float64)
            pick_path.append(float(parr[best]))
            cand_path.append(float(parr.mean()))
            if varies and np.ptp(parr) > 0:
                rho_p.append(float(stats.spearmanr(parr, score).statistic))
    if n_dec == 0:
        return None

    def med(v: list[float]) -> float:
        return float(np.nanmedian(v)) if v else math.nan

    return DistanceScoreStats(
        world,
        selector,
        n_dec,
        med(rho_e),
        med(rho_p),
        100.0 * nearest / n_dec,
        100.0 * farthest / n_dec,
        100.0 * float(np.mean(chance)),
        float(np.mean(pick_path)) if pick_path else math.nan,
        float(np.mean(cand_path)) if cand_path else math.nan,
    )
