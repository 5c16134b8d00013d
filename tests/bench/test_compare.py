"""Held-out world sets and paired comparisons of the exploration benchmark."""

from __future__ import annotations

import pytest

from explorl.bench.explore import heldout_world, mean_ci, paired_differences


def test_heldout_worlds_cycle_the_generators_outside_the_training_seeds() -> None:
    worlds = [heldout_world(k) for k in range(8)]
    assert worlds[:4] == ["bookstore:1000", "house:1001", "maze:1002", "office:1003"]
    assert all(int(w.split(":")[1]) >= 1000 for w in worlds)
    assert len(set(worlds)) == 8


def _m(world: str, sel: str, seed: int, t: float, done: bool = True) -> dict:
    return {"world": world, "selector": sel, "seed": seed, "exploration_time": t, "completed": done}


def test_paired_differences_match_seed_by_seed_arithmetic() -> None:
    res = [_m("w", "a", k, 100.0 + k) for k in range(4)] + [_m("w", "b", k, 110.0 + 2 * k) for k in range(4)]
    res.append(_m("w", "b", 9, 50.0))  # no partner: ignored
    (d,) = paired_differences(res, "a")
    assert d.pairs == 4 and d.baseline == "b"
    diffs = [(100.0 + k) - (110.0 + 2 * k) for k in range(4)]
    mean, ci = mean_ci(diffs)
    assert d.diff_mean_s == pytest.approx(mean) and d.diff_ci_s == pytest.approx(ci)
    assert d.row()[-1] == "faster"
    res2 = [_m("w", "a", k, 100.0, k < 2) for k in range(4)] + [
        _m("w", "b", k, 100.0 + (-1) ** k) for k in range(4)
    ]
    (d2,) = paired_differences(res2, "a")
    assert d2.row()[-1] == "no difference" and (d2.completed, d2.baseline_completed) == (2, 4)
