"""``explorl bench pair``: this installation's speed against another version's, side by side."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Annotated

import typer

from explorl.cli.common import BudgetOpt, JsonOpt, parse_seeds, print_table, user_errors, write_json


def pair(
    other: Annotated[Path, typer.Option(help="the other version: a checkout or its src folder")],
    world: Annotated[str, typer.Option(help="world spec")] = "aws_house",
    selector: Annotated[str, typer.Option(help="selector")] = "nearest",
    seeds: Annotated[str, typer.Option(help="episode seeds, e.g. 0-3")] = "0-3",
    rounds: Annotated[int, typer.Option(min=1, help="rounds (the start order alternates)")] = 4,
    budget: BudgetOpt = None,
    json_out: JsonOpt = None,
) -> None:
    """This installation's speed against another version's on the same episodes: both at once, one
    process per core, ``--rounds`` times with the start order swapped (a machine whose speed swings
    compares two runs one after the other badly). Each process warms up 30 s, then runs the seeds in a
    row; wall time per 600 s simulated (the versions' episodes may differ). Needs 2 free cores."""
    with user_errors():
        from explorl.bench.pair import (
            by_start_order,
            geometric_mean_speedup,
            pair_rounds,
            source_root,
            speedup_interval,
        )
        from explorl.cli.common import console

        ks = parse_seeds(seeds)
        source_root(other)
        what = f"seeds {seeds} on {world}, both versions at once"
        with console.status(f"round 1 of {rounds}: {what}") as status:
            n_done = [0]

            def note(_: object) -> None:
                n_done[0] += 1
                status.update(f"round {n_done[0] + 1} of {rounds}: {what}")

            out = pair_rounds(other, world, selector, ks, rounds, budget, on_round=note)
        rows = [
            (
                str(i + 1),
                "other" if r.other_first else "this",
                f"{r.this_per_600s:.3f}",
                f"{r.other_per_600s:.3f}",
                f"{r.speedup:.3f}",
            )
            for i, r in enumerate(out)
        ]
        g = geometric_mean_speedup(out)
        ci = speedup_interval(out)
        faster = sum(r.speedup > 1.0 for r in out)
        spread = "" if ci is None else f", 95 % interval {ci[0]:.3f}-{ci[1]:.3f}x over the rounds"
        header = ["round", "started first", "this [s per 600 s]", "other [s per 600 s]", "this is x faster"]
        print_table(
            f"{selector} on {world}, seeds {seeds}: this version is {g:.3f}x the other's speed "
            f"(geometric mean{spread}; faster in {faster} of {len(out)} rounds)",
            header,
            rows,
        )
        orders = by_start_order(out)
        console.print(
            "by start order: "
            + ", ".join(f"{k} first {g_k:.3f}x ({n} round{'s' * (n != 1)})" for k, (g_k, n) in orders.items())
            + ("" if len(out) % 2 == 0 else "; an odd number of rounds leaves the start order unbalanced")
        )
        if json_out is not None:
            write_json(
                json_out,
                {
                    "benchmark": "pair",
                    "other": str(other),
                    "world": world,
                    "selector": selector,
                    "seeds": ks,
                    "speedup_geometric_mean": g,
                    "speedup_interval_95": None if ci is None else list(ci),
                    "rounds": [asdict(r) for r in out],
                },
            )
