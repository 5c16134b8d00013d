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
    "run_many",
    "run_one",
    "run_one_with_records",
    "short_rows",
    "summarise",
]

ORIGINAL_TIMES_S = {"explorb (one run, paper)": 560.0, "greedy (RL study runs)": 720.0}
"""exploration times the original system reported on aws_house at the same 0.2 m/s limit"""


def run_one_with_records(cfg: EpisodeConfig) -> tuple[dict[str, Any], list[Any], dict[str, Any]]:
    """One episode's metrics, its decision rows and its config (for ``explorl dataset collect``)."""
    res = run_episode(cfg)
    return res.metrics.to_dict(with_config=False), decision_rows(res), asdict(cfg)


HELDOUT = "heldout"
"""world-set name: seed k explores the generated world GENERATORS[k % 4]:(1000 + k), outside the
0-999 range the online trainer draws from"""
HELDOUT_FIRST_SEED = 1000


def heldout_world(seed: int) -> str:
    from explorl.world.generators import GENERATORS

    kinds = sorted(GENERATORS)
    return f"{kinds[seed % len(kinds)]}:{HELDOUT_FIRST_SEED + seed}"


SHORT_HEADER = [
    "world", "selector", "seed", "coverage_free", "time", "stop", "frontiers left", "beyond radius", "aborts",
]  # fmt: skip
"""columns of the table of runs that did not complete"""


def short_rows(runs: list[dict[str, Any]]) -> list[tuple[str, ...]]:
    """One row per run that did not complete: its closing state (stop reason, frontiers left, what
    lies beyond the robot's radius, the aborts)."""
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
            ", ".join(f"{k} {v}" for k, v in sorted(m["abort_reasons"].items())) or "-",
        )
        for m in runs
    ]
