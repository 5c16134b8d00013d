"""Exploration quality and cost: every selector on the study's worlds over many seeds.

Episodes run in a process pool (:mod:`explorl.experiments.pool`); the statistics are the experiments
layer's (:mod:`explorl.experiments.stats`). Exploration time counts unfinished runs at the budget.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from explorl.experiments.pool import run_many, run_one
from explorl.experiments.stats import (
    HEADER,
    PAIRED_HEADER,
    PairedDifference,
    SelectorSummary,
    mean_ci,
    paired_differences,
    summarise,
)
from explorl.sim.episode import EpisodeConfig, decision_rows, run_episode

__all__ = [
    "HEADER",
    "HELDOUT",
    "ORIGINAL_TIMES_S",
    "PAIRED_HEADER",
    "SHORT_HEADER",
    "PairedDifference",
    "SelectorSummary",
    "heldout_world",
    "mean_ci",
    "paired_differences",
    "paired_name",
    "run_grid",
    "run_label",
    "run_many",
    "run_one",
    "run_one_with_records",
    "short_rows",
    "summarise",
    "world_spec",
]

ORIGINAL_TIMES_S = {"explorb (one run, paper)": 560.0, "greedy (RL study runs)": 720.0}
"""exploration times the original system reported on aws_house at the same 0.2 m/s limit"""


def run_one_with_records(cfg: EpisodeConfig) -> tuple[dict[str, Any], list[Any], dict[str, Any]]:
    """One episode's metrics, its decision rows and its config (for ``explorl dataset collect``)."""
    res = run_episode(cfg)
    return res.metrics.to_dict(with_config=False), decision_rows(res), asdict(cfg)


HELDOUT = "heldout"
"""world-set name: seed k explores the generated world HELDOUT_KINDS[k % 4]:(1000 + k), outside the
0-999 range the online trainer draws from"""
HELDOUT_FIRST_SEED = 1000
HELDOUT_KINDS = ("bookstore", "house", "maze", "office")
"""the generators of the held-out set: the four the packaged model was trained on, fixed so that a
new generator does not change the set (``floorplan`` came later)"""


def heldout_world(seed: int) -> str:
    return f"{HELDOUT_KINDS[seed % len(HELDOUT_KINDS)]}:{HELDOUT_FIRST_SEED + seed}"


def world_spec(name: str, seed: int) -> str:
    """The world a seed explores: 'heldout' and 'GENERATOR:SEED' are sets of worlds, one per seed."""
    if name == HELDOUT:
        return heldout_world(seed)
    return name.replace(":SEED", f":{seed}") if name.endswith(":SEED") else name


def run_grid(
    worlds: list[str],
    selectors: list[str],
    candidate_sets: list[str | None],
    cycles: list[float | None],
    seeds: list[int],
    base: EpisodeConfig,
) -> tuple[list[tuple[str, str, str | None, float | None, int]], list[EpisodeConfig]]:
    """Every (world, selector, candidate set, cycle, seed) and its episode config, ``base`` otherwise."""
    from dataclasses import replace

    runs = [
        (w, s, cs, cy, k)
        for w in worlds
        for s in selectors
        for cs in candidate_sets
        for cy in cycles
        for k in seeds
    ]
    configs = [
        replace(base, world=world_spec(w, k), selector=s, seed=k, decide_every_s=cy, candidates=cs)
        for w, s, cs, cy, k in runs
    ]
    return runs, configs


def run_label(selector: str, candidates: str | None, period: float | None) -> str:
    """A run's name in the tables: the selector, tagged with an explicit candidate set and decision
    cycle (None: the selector's own), e.g. ``nearest [components, every 3 s]``."""
    cycle = "" if period is None else "blocking" if period == float("inf") else f"every {period:g} s"
    tags = [t for t in (candidates or "", cycle) if t]
    return f"{selector} [{', '.join(tags)}]" if tags else selector


def paired_name(paired: str, names: set[str], candidates: str | None) -> str:
    """The run name ``--paired`` means: itself when a run has it; else, when one explicit candidate
    set tagged every selector, the selector on that set in its own cycle, or its one tagged run."""
    if paired in names:
        return paired
    own = [n for n in names if n == f"{paired} [{candidates}]"]
    tagged = sorted(n for n in names if n.startswith(f"{paired} ["))
    return (own or tagged)[0] if own or len(tagged) == 1 else paired


SHORT_HEADER = [
    "world", "selector", "seed", "coverage_free", "time", "stop", "frontiers left", "beyond radius",
    "ATE (rigid fit)", "map turned", "coverage_free, frame fitted", "aborts",
]  # fmt: skip
"""columns of the table of runs that did not complete"""


def short_rows(runs: list[dict[str, Any]]) -> list[tuple[str, ...]]:
    """One row per run that did not complete: its closing state (stop reason, frontiers left, what
    lies beyond the robot's radius, the SLAM's error before and after removing the map frame's own
    offset, the aborts)."""
    return [
        (
            m["world_spec"],
            m["selector"],
            str(m["seed"]),
            f"{100 * m['coverage_free']:.1f} %",
            f"{m['exploration_time']:.0f} / {m['budget']:.0f} s",
            m["stop_reason"],
            str(m["frontiers_left"]),
            f"{m.get('beyond_radius_m2', 0.0):.1f} m²",
            _ate(m),
            "-" if m.get("map_rotation_deg") is None else f"{m['map_rotation_deg']:+.1f}°",
            "-" if m.get("coverage_free_fitted") is None else f"{100 * m['coverage_free_fitted']:.1f} %",
            ", ".join(f"{k} {v}" for k, v in sorted(m["abort_reasons"].items())) or "-",
        )
        for m in runs
    ]


def _ate(m: dict[str, Any]) -> str:
    """'ATE m (after the rigid fit m)', or '-' without SLAM figures."""
    if m.get("ate") is None:
        return "-"
    fitted = m.get("ate_fitted")
    return f"{m['ate']:.2f} m" + ("" if fitted is None else f" ({fitted:.2f} m)")
