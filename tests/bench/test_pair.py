"""``explorl bench pair``: two versions' episodes at once, the start order swapped each round."""

from __future__ import annotations

from pathlib import Path

import pytest

from explorl.bench.pair import (
    PairRound,
    by_start_order,
    geometric_mean_speedup,
    pair_rounds,
    source_root,
    speedup_interval,
    this_root,
)
from explorl.core.errors import ExplorlError


def test_the_other_version_is_a_checkout_or_its_src_folder(tmp_path: Path) -> None:
    root = this_root()
    assert source_root(root) == root
    assert source_root(root.parent) == root  # the checkout: its src
    with pytest.raises(ExplorlError, match=r"--other .*: no explorl package there"):
        source_root(tmp_path)


def test_rounds_against_this_very_tree_run_the_same_episodes_in_both_processes() -> None:
    rounds = pair_rounds(this_root(), "aws_house", "nearest", [0, 1], 2, budget_s=20.0)
    assert [r.other_first for r in rounds] == [False, True]
    for r in rounds:
        assert r.this_sim_s == r.other_sim_s == 40.0  # two 20 s episodes each, the same code
        assert r.this_wall_s > 0 and r.other_wall_s > 0
        assert r.speedup == pytest.approx(r.other_wall_s / r.this_wall_s)
    g = geometric_mean_speedup(rounds)
    assert min(r.speedup for r in rounds) <= g <= max(r.speedup for r in rounds)


def test_a_failing_version_is_named_in_one_line(tmp_path: Path) -> None:
    broken = tmp_path / "src" / "explorl"
    broken.mkdir(parents=True)
    (broken / "__init__.py").write_text("raise RuntimeError('broken checkout')\n")
    with pytest.raises(ExplorlError, match=r"the episodes of .*src failed: RuntimeError: broken checkout"):
        pair_rounds(tmp_path, "aws_house", "nearest", [0], 1, budget_s=5.0)


def test_the_rounds_are_summed_up_by_which_version_started_first() -> None:
    def rnd(this_wall: float, other_first: bool) -> PairRound:
        return PairRound(this_wall, 600.0, 2.0, 600.0, other_first)

    rounds = [rnd(2.5, False), rnd(1.6, True), rnd(2.5, False), rnd(1.6, True)]
    orders = by_start_order(rounds)
    assert orders["this"] == (pytest.approx(0.8), 2) and orders["other"] == (pytest.approx(1.25), 2)
    assert geometric_mean_speedup(rounds) == pytest.approx(1.0)  # balanced orders cancel
    assert set(by_start_order(rounds[:1])) == {"this"}


def test_the_interval_is_students_t_over_the_rounds_log_speedups() -> None:
    import math

    from scipy import stats

    speedups = [1.143, 1.531, 1.137, 1.426]  # a pair of this project's (explorb, 2026-12-25)
    rounds = [PairRound(1.0, 600.0, x, 600.0, i % 2 == 1) for i, x in enumerate(speedups)]
    logs = [math.log(x) for x in speedups]
    lo, hi = stats.t.interval(0.95, 3, loc=sum(logs) / 4, scale=stats.sem(logs))
    assert speedup_interval(rounds) == pytest.approx((math.exp(lo), math.exp(hi)))
    assert speedup_interval(rounds)[0] < geometric_mean_speedup(rounds) < speedup_interval(rounds)[1]
    assert speedup_interval(rounds[:1]) is None
    same = [PairRound(1.0, 600.0, 1.2, 600.0, False)] * 3
    assert speedup_interval(same) == pytest.approx((1.2, 1.2))
