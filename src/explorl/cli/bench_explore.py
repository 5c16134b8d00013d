"""``explorl bench explore``: every selector on every world over the same seeds, with paired
differences, coverage curves and (``--decisions``) the score-against-distance table."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from explorl.cli.common import (
    DEFAULT_WORKSPACE,
    BudgetOpt,
    JobsOpt,
    JsonOpt,
    StartOpt,
    WorkspaceOpt,
    parse_seeds,
    print_table,
    sim_progress,
    user_errors,
    write_json,
)

if TYPE_CHECKING:
    from explorl.experiments.stats import PairedDifference, SelectorSummary


def _explore_names(
    selectors: str, worlds: str, paired: str, workspace: Path
) -> tuple[list[str], list[str], str]:
    """``bench explore``'s selector and world names, each checked before any work, and ``--paired``
    with its selector as the results name it (``dqn:PATH`` is stored as ``dqn:FILE``)."""
    from explorl.bench.explore import HELDOUT, world_spec
    from explorl.core.errors import ConfigError
    from explorl.cycle.registry import builtin_names, make_selector
    from explorl.world.registry import load_world

    sel_names = (
        [*builtin_names(), "learned"] if selectors == "all" else [s.strip() for s in selectors.split(",")]
    )
    for s in sel_names:
        make_selector(s)
    world_names = [w.strip() for w in worlds.split(",") if w.strip()]
    for w in world_names:
        if w != HELDOUT:
            load_world(world_spec(w, 0), workspace=workspace)
    result_names = {s: make_selector(s).name for s in sel_names}
    base = paired.split(" [")[0]  # 'learned [components, every 3 s]' names one set and cycle
    if paired and base not in sel_names and base not in result_names.values():
        raise ConfigError(f"--paired: {base!r} is not among --selectors")
    return sel_names, world_names, result_names.get(base, base) + paired[len(base) :]


def _write_explore(
    folder: Path,
    lines: list[str],
    summary: list[SelectorSummary],
    diffs: list[PairedDifference],
    dist_stats: list,
    results: list[dict],
    seeds: str,
    kind_diffs: list[PairedDifference] | None = None,
) -> None:
    """results.jsonl, summary.json, the coverage plots, the time splits and (with ``--paired``) the
    paired differences of ``bench explore``, over each world and (``paired_by_generator``, in the JSON
    and as a figure) within each generator of a world set."""
    from explorl.cli.common import console
    from explorl.core.fileio import atomic_write_text

    atomic_write_text(folder / "results.jsonl", "\n".join(lines) + "\n")
    write_json(
        folder / "summary.json",
        {
            "benchmark": "explore",
            "summary": [asdict(s) for s in summary],
            "paired": [asdict(d) for d in diffs],
            "paired_by_generator": [asdict(d) for d in kind_diffs or []],
            "distance_score": [asdict(d) for d in dist_stats],
        },
    )
    try:
        _plot_coverage(results, folder, seeds)
        _plot_time_split(summary, folder, seeds)
        if diffs:
            _plot_paired(diffs, folder, seeds)
        if kind_diffs:
            _plot_paired(kind_diffs, folder, seeds, "paired_by_generator.png")
    except Exception as exc:  # plots are a bonus; the figures are printed and written above
        console.print(f"(no plot: {exc})")


def explore(
    worlds: Annotated[str, typer.Option(help="comma-separated world specs")] = "aws_house,aws_bookstore",
    selectors: Annotated[
        str, typer.Option(help="comma-separated selectors, or 'all' (every built-in one and 'learned')")
    ] = "all",
    seeds: Annotated[str, typer.Option(help="seeds, e.g. 0-19 or 0,4,7")] = "0-19",
    jobs: JobsOpt = 0,
    perfect_slam: Annotated[bool, typer.Option("--perfect-slam", help="perfect localisation")] = False,
    detectors: Annotated[str, typer.Option(help="frontier detectors: grid, rrt or grid,rrt")] = "grid",
    candidates: Annotated[
        str,
        typer.Option(
            help="candidate sets, comma-separated: own (each selector's), mean_shift, components, union; "
            "every selector runs on each (named 'selector [set]')"
        ),
    ] = "own",
    cycles: Annotated[
        str,
        typer.Option(
            help="decision cycles, comma-separated: own (each selector's: blocking goals, a learned "
            "model's own cycle), blocking, or a period in seconds (re-decide while driving when "
            "the map grew; explore_lite's planner: 3); every selector runs in each (named "
            "'selector [set, cycle]')"
        ),
    ] = "own",
    end_when_seen: Annotated[
        bool,
        typer.Option(
            "--end-when-seen", help="end a goal as soon as its frontier has been mapped (every run)"
        ),
    ] = False,
    no_obstacle_layer: Annotated[
        bool,
        typer.Option(
            "--no-obstacle-layer",
            help="the costmap holds the latest lidar scan only, not the obstacle layer (explorl before "
            "2026-12-18; every run)",
        ),
    ] = False,
    empty_turn: Annotated[
        float | None,
        typer.Option(
            help="seconds an empty decision cycle turns in place (0.3 rad/s) before deciding again; the "
            "run stops at the third empty decision in a row, after two such turns (every run; default: "
            "the look-around, 7.85 s, so the turns and the camera's 90 degrees cover the circle; 4 was "
            "the rule before 2026-12-24)"
        ),
    ] = None,
    out: Annotated[
        Path | None, typer.Option(help="folder for results.jsonl, summary.json, coverage and time plots")
    ] = None,
    paired: Annotated[
        str, typer.Option(help="also compare this selector seed by seed with every other one")
    ] = "",
    decisions: Annotated[
        bool,
        typer.Option(
            "--decisions",
            help="also how each scoring selector's score depends on distance within a decision, beside "
            "the original's logs",
        ),
    ] = False,
    start: StartOpt = "",
    budget: BudgetOpt = None,
    json_out: JsonOpt = None,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Every selector on every world over SEEDS: completions (coverage_free >= 95 %), exploration time
    (mean and 95 % CI, unfinished runs counted at the budget), coverage, path length, wall time per
    600 s simulated; then every run that did not complete, with its closing state.

    Two world names are sets: 'heldout' (seed k explores the generated world bookstore|house|maze|office
    (k mod 4) with generator seed 1000 + k, outside the online trainer's 0-999) and GENERATOR:SEED, e.g.
    house:SEED (seed k explores house:k)."""
    with user_errors():
        import json

        from explorl.bench.explore import (
            HEADER,
            ORIGINAL_TIMES_S,
            SHORT_HEADER,
            paired_name,
            run_grid,
            run_label,
            short_rows,
            summarise,
        )
        from explorl.cli.common import console, parse_candidates, parse_cycles, parse_start
        from explorl.cycle.executor import NavigationConfig
        from explorl.cycle.policy import PolicyConfig
        from explorl.sim.episode import EpisodeConfig

        start_pose = parse_start(start)
        cand_sets = parse_candidates(candidates)
        cycle_list = parse_cycles(cycles)

        sel_names, world_names, paired = _explore_names(selectors, worlds, paired, workspace)
        ks = parse_seeds(seeds)
        base_cfg = EpisodeConfig(
            budget_s=budget,
            start=start_pose,
            perfect_slam=perfect_slam,
            detectors=tuple(d.strip() for d in detectors.split(",") if d.strip()),
            policy=PolicyConfig(end_when_seen=end_when_seen),
            navigation=NavigationConfig(obstacle_layer=not no_obstacle_layer),
            empty_turn_s=empty_turn,
        )
        runs, configs = run_grid(world_names, sel_names, cand_sets, cycle_list, ks, base_cfg)
        folder = out if out is not None else Path(workspace) / "bench" / "explore"
        results, with_rows = _run_episodes(configs, jobs, decisions)
        for m, (w, _, cs, cy, _) in zip(results, runs, strict=True):
            m["world_spec"], m["world"] = m["world"], w
            m["selector"] = run_label(m["selector"], cs, cy)
        # written once named: runs of one selector on two candidate sets or cycles stay apart
        lines = [json.dumps({k: v for k, v in m.items() if k != "coverage_curve"}) for m in results]
        if paired:
            paired = paired_name(paired, {m["selector"] for m in results}, cand_sets[0])
        summary = summarise(results)
        seen = ", goals end when their frontier is seen" if end_when_seen else ""
        seen += ", the latest lidar scan as the costmap's obstacles" if no_obstacle_layer else ""
        seen += f", empty cycles turn {empty_turn:g} s" if empty_turn is not None else ""
        print_table(
            f"exploration over seeds {seeds} ({'perfect localisation' if perfect_slam else 'SLAM on'}{seen})",
            HEADER,
            [s.row() for s in summary],
        )
        short = [m for m in results if not m["completed"]]
        if short:
            title = f"{len(short)} of {len(results)} runs did not complete"
            print_table(title, SHORT_HEADER, short_rows(short))
        diffs, kind_diffs = _paired_tables(results, paired)
        dist_stats = _distance_score(results, with_rows) if decisions else []
        console.print(
            "original on aws_house at 0.2 m/s: "
            + ", ".join(f"{k} {v:.0f} s" for k, v in ORIGINAL_TIMES_S.items())
        )
        _write_explore(folder, lines, summary, diffs, dist_stats, results, seeds, kind_diffs)
        console.print(f"results in {folder}")
        if json_out is not None:
            write_json(json_out, {"benchmark": "explore", "summary": [asdict(s) for s in summary]})


def _paired_tables(results: list[dict], paired: str) -> tuple[list[PairedDifference], list[PairedDifference]]:
    """``--paired``'s selector minus each other one, per world and within each generator of a world set
    (``heldout``), printed; both empty without ``--paired``."""
    from explorl.bench.explore import PAIRED_HEADER, paired_differences
    from explorl.experiments.stats import split_by_kind

    if not paired:
        return [], []
    diffs = paired_differences(results, paired)
    kind_diffs = paired_differences(split_by_kind(results), paired)
    for title, rows in (
        (f"paired by seed: {paired} minus each other selector", diffs),
        (f"the same within each generator of a world set ({paired} minus each other selector)", kind_diffs),
    ):
        if rows:
            print_table(title, PAIRED_HEADER, [d.row() for d in rows])
    return diffs, kind_diffs


def _run_episodes(configs: list, jobs: int, decisions: bool) -> tuple[list[dict], list[tuple]]:
    """Every episode's metrics (and, with ``decisions``, its decision rows too) under a progress bar;
    each worker first runs a short episode of every selector (``experiments.pool.warm_up``)."""
    from explorl.bench.explore import run_many, run_one_with_records

    with sim_progress("[bold]episodes", counts=True) as progress:
        task = progress.add_task("", total=len(configs), status="warming up the workers")

        def done(m: dict) -> None:
            progress.update(task, advance=1, status="")

        if decisions:
            with_rows = run_many(
                configs, jobs=jobs or None, on_done=lambda r: done(r[0]), fn=run_one_with_records, warmup=True
            )
            return [r[0] for r in with_rows], with_rows
        return run_many(configs, jobs=jobs or None, on_done=done, warmup=True), []


def _distance_score(results: list[dict], with_rows: list[tuple]) -> list:
    """Distance-score statistics per (world, selector) over the runs' decision rows, for selectors
    that record a score per candidate; printed beside the original's logs."""
    from explorl.experiments.stats import distance_score_stats

    groups: dict[tuple[str, str], list] = {}
    for m, (_, rows, _) in zip(results, with_rows, strict=True):
        groups.setdefault((m["world"], m["selector"]), []).extend(rows)
    out = [distance_score_stats(w, s, rows) for (w, s), rows in groups.items()]
    stats = [d for d in out if d is not None]
    from explorl.experiments.stats import DISTANCE_SCORE_HEADER, ORIGINAL_DISTANCE_SCORE

    o = ORIGINAL_DISTANCE_SCORE
    original_row = ["original's logs", "explorb (paper)", "648", f"{o['spearman_euclid']:+.2f}", "-"]
    original_row += [f"{o['nearest_pct']:.0f}", f"{o['farthest_pct']:.0f}", "-", "-"]
    print_table(
        "score against distance within a decision (>= 3 candidates; the argmax is the pick)",
        DISTANCE_SCORE_HEADER,
        [d.row() for d in stats] + [tuple(original_row)],
    )
    return stats


def _plot_time_split(summary: list[SelectorSummary], folder: Path, seeds: str) -> None:
    """One figure per world: each selector's mean time, toward artefacts and the rest, fastest on top
    (worlds whose runs lack the split are left out)."""
    from explorl.core.fileio import slug
    from explorl.viz.plots import plot_time_split

    for w in sorted({s.world for s in summary}):
        rows = sorted(
            ((s.selector, s.time_mean_s, s.artefact_mean_s) for s in summary if s.world == w),
            key=lambda r: r[1],
        )
        if any(a is None for _, _, a in rows):
            continue
        name = slug(w.removesuffix(".yaml")).strip("_.")
        plot_time_split(
            [(sel, t, float(a or 0.0)) for sel, t, a in rows],
            folder / f"time_split_{name}.png",
            title=f"{w}, seeds {seeds}: time toward artefacts (frontiers in front of unmapped walls)",
        )


def _plot_paired(diffs: list[PairedDifference], folder: Path, seeds: str, name: str = "paired.png") -> None:
    """``DIR/paired.png``: ``--paired``'s selector minus each other one, per world, with 95 % intervals
    (``paired_by_generator.png``: per generator of a world set)."""
    from explorl.viz.plots import plot_paired

    rows = [(d.world, d.baseline, d.relative, d.diff_ci_s / d.baseline_mean_s) for d in diffs]
    plot_paired(rows, folder / name, title=f"{diffs[0].selector} minus each, seeds {seeds}")


def _plot_coverage(results: list[dict], folder: Path, seeds: str) -> None:
    """One coverage-over-time figure per world, a curve per selector and seed."""
    import numpy as np

    from explorl.core.fileio import slug
    from explorl.viz.plots import plot_coverage

    for w in {m["world"] for m in results}:
        curves: dict[str, list] = {}
        for m in results:
            if m["world"] == w:
                cc = m["coverage_curve"]
                curves.setdefault(m["selector"], []).append((np.array(cc["t"]), np.array(cc["coverage"])))
        longest = max(m["budget"] for m in results if m["world"] == w)
        name = slug(w.removesuffix(".yaml")).strip("_.")
        plot_coverage(curves, folder / f"coverage_{name}.png", title=f"{w}, seeds {seeds}", budget_s=longest)
