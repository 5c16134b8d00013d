"""Two versions' speed side by side (``explorl bench pair``): the same episodes in two processes at
the same time, one per core, round after round with the start order swapped.

On a shared machine whose speed swings by 20-30 % within minutes, two runs one after the other compare
the machine's moods as much as the code; two processes that run at once see the same machine. Each
process imports one source tree's ``explorl`` (``PYTHONPATH``), runs a 30 s warm-up episode, then the
episodes in a row, and prints its wall and simulated time. The child uses only ``run_episode`` and
``EpisodeConfig``, so an old checkout works too; its episodes may differ from this one's, so the figure
is wall time per simulated second.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from explorl.core.errors import ExplorlError

_CHILD = r"""
import json, os, sys, time
for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[v] = "1"
world, selector, seeds, budget = json.loads(sys.argv[1])
import explorl
from explorl.sim.episode import EpisodeConfig, run_episode
def cfg(seed, b):
    kw = {} if b is None else {"budget_s": b}
    return EpisodeConfig(world=world, selector=selector, seed=seed, **kw)
run_episode(cfg(seeds[0], 30.0))
t0, sim = time.perf_counter(), 0.0
for s in seeds:
    sim += run_episode(cfg(s, budget)).metrics.exploration_time
print(json.dumps({"wall": time.perf_counter() - t0, "sim": sim, "file": explorl.__file__}))
"""


@dataclass(frozen=True)
class PairRound:
    this_wall_s: float
    this_sim_s: float
    other_wall_s: float
    other_sim_s: float
    other_first: bool
    """which process was started first"""

    @property
    def this_per_600s(self) -> float:
        return self.this_wall_s / self.this_sim_s * 600.0

    @property
    def other_per_600s(self) -> float:
        return self.other_wall_s / self.other_sim_s * 600.0

    @property
    def speedup(self) -> float:
        """how many times faster this tree ran than the other, per simulated second"""
        return self.other_per_600s / self.this_per_600s


def source_root(path: str | Path) -> Path:
    """The folder holding the ``explorl`` package of a checkout (``PATH/src``) or of ``PATH`` itself."""
    p = Path(path).expanduser().resolve()
    for cand in (p / "src", p):
        if (cand / "explorl" / "__init__.py").is_file():
            return cand
    raise ExplorlError(f"--other {path}: no explorl package there (give a checkout or its src folder)")


def this_root() -> Path:
    """The folder holding this installation's ``explorl`` package."""
    return Path(__file__).resolve().parents[2]


def _start(root: Path, args: str) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONPATH=str(root))
    cmd = [sys.executable, "-c", _CHILD, args]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _finish(proc: subprocess.Popen[str], root: Path) -> tuple[float, float]:
    out, err = proc.communicate()
    if proc.returncode != 0:
        last = (err.strip().splitlines() or ["(no output)"])[-1]
        raise ExplorlError(f"the episodes of {root} failed: {last}")
    res = json.loads(out.strip().splitlines()[-1])
    if not Path(res["file"]).resolve().is_relative_to(root):
        raise ExplorlError(f"{root}: the child imported explorl from {res['file']} instead")
    return float(res["wall"]), float(res["sim"])


def pair_rounds(
    other: str | Path,
    world: str,
    selector: str,
    seeds: list[int],
    rounds: int,
    budget_s: float | None = None,
    on_round: Callable[[PairRound], None] | None = None,
) -> list[PairRound]:
    """``rounds`` rounds of the same episodes, this tree and ``other`` at once; odd rounds start the
    other first. ``on_round`` gets each round as it ends."""
    if rounds < 1 or not seeds:
        raise ExplorlError("bench pair: at least one round and one seed")
    mine, theirs = this_root(), source_root(other)
    args = json.dumps([world, selector, seeds, budget_s])
    out = []
    for r in range(rounds):
        other_first = r % 2 == 1
        if other_first:
            p_other, p_this = _start(theirs, args), _start(mine, args)
        else:
            p_this, p_other = _start(mine, args), _start(theirs, args)
        try:
            this_wall, this_sim = _finish(p_this, mine)
            other_wall, other_sim = _finish(p_other, theirs)
        finally:  # an error or Ctrl-C leaves no episode process behind
            for p in (p_this, p_other):
                if p.poll() is None:
                    p.kill()
                    p.wait()
        rnd = PairRound(this_wall, this_sim, other_wall, other_sim, other_first)
        out.append(rnd)
        if on_round is not None:
            on_round(rnd)
    return out


def geometric_mean_speedup(rounds: list[PairRound]) -> float:
    return math.exp(sum(math.log(r.speedup) for r in rounds) / len(rounds))


def speedup_interval(rounds: list[PairRound], level: float = 0.95) -> tuple[float, float] | None:
    """The ``level`` confidence interval of the geometric mean speedup, Student's t over the rounds'
    log speedups (None below two rounds). The rounds share the hour they ran in, so it says how well
    the rounds agree, not how the figure would move on another hour: on this project's machines two
    pairs against the same old version, by versions that differ by ~1 % in speed, read 1.47x and
    1.33x on different days, each with rounds within 1.27-1.50x."""
    if len(rounds) < 2:
        return None
    from scipy import stats

    logs = [math.log(r.speedup) for r in rounds]
    n = len(logs)
    mean = sum(logs) / n
    sd = math.sqrt(sum((x - mean) ** 2 for x in logs) / (n - 1))
    half = float(stats.t.ppf(0.5 + level / 2, n - 1)) * sd / math.sqrt(n)
    return math.exp(mean - half), math.exp(mean + half)


def by_start_order(rounds: list[PairRound]) -> dict[str, tuple[float, int]]:
    """The geometric mean speedup and the number of rounds, of the rounds that started this version
    first and of those that started the other first. On this project's 2-core machines, in two pairs
    of four rounds between nearly equal versions, the version started first read 3-16 % slower in
    every round (2026-12-24; not in two other pairs; the cause was not found: a barrier that made both
    processes start timing at the same moment, after both warm-ups, did not remove it and was not
    kept), so only rounds balanced between the two orders cancel such an effect."""
    out = {}
    for key, first in (("this", False), ("other", True)):
        rs = [r for r in rounds if r.other_first is first]
        if rs:
            out[key] = (geometric_mean_speedup(rs), len(rs))
    return out
