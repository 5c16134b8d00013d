"""``explorl bench``: benchmark commands that print figures (and write them with --json)."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Annotated

import typer

from explorl.cli.bench_explore import explore
from explorl.cli.bench_pair import pair
from explorl.cli.common import (
    DEFAULT_WORKSPACE,
    BudgetOpt,
    DecideEveryOpt,
    JobsOpt,
    JsonOpt,
    SeedOpt,
    WorkspaceOpt,
    parse_seeds,
    print_table,
    sim_progress,
    user_errors,
    write_json,
)

app = typer.Typer(help="Benchmarks: print a table of figures; --json FILE writes them.", no_args_is_help=True)


@app.command("sensors")
def sensors(
    world: Annotated[str, typer.Option("--world", help="world to cast in")] = "aws_house",
    seconds: Annotated[float, typer.Option(help="time per measurement [s]", min=0.1)] = 1.0,
    json_out: JsonOpt = None,
    seed: SeedOpt = 0,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Depth-fan, lidar and landmark-camera throughput on one core, after JIT warm-up.

    Each scan is one call from Python on the calling thread (no parallel kernels are involved).
    """
    with user_errors():
        from explorl.bench.sensors import bench_sensors
        from explorl.world.registry import load_world

        result = bench_sensors(load_world(world, seed=seed, workspace=workspace), seconds=seconds, seed=seed)
        print_table(f"sensors on {result.world} (one core)", ["sensor", "setup", "throughput"], result.rows())
        if json_out is not None:
            write_json(json_out, {"benchmark": "sensors", **asdict(result)})


@app.command("slam")
def slam(
    world: Annotated[str, typer.Option("--world", help="world whose scripted route is driven")] = "aws_house",
    duration: Annotated[float, typer.Option(help="simulated drive [s]", min=10.0)] = 600.0,
    json_out: JsonOpt = None,
    seed: SeedOpt = 0,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Wall time of a DURATION-second scripted drive with SLAM on and with perfect localisation.

    Whole-drive wall time (robot, odometry, sensors and SLAM) on one core after a warm-up; iSAM2 update
    times and the time to rebuild the map from every stored scan.
    """
    with user_errors():
        from explorl.bench.slam import bench_slam
        from explorl.cli.common import console
        from explorl.world.registry import load_world

        w = load_world(world, seed=seed, workspace=workspace)
        with console.status(f"driving {w.name} for {duration:.0f} s twice (SLAM, perfect)"):
            result = bench_slam(w, duration_s=duration, seed=seed)
        print_table(f"SLAM on {w.name} (one core)", ["figure", "setup", "value"], result.rows())
        if json_out is not None:
            write_json(json_out, {"benchmark": "slam", **asdict(result)})


@app.command("profile")
def profile(
    world: Annotated[str, typer.Option(help="world spec")] = "aws_house",
    selector: Annotated[str, typer.Option(help="selector")] = "nearest",
    seed: Annotated[int, typer.Option(help="episode seed")] = 0,
    perfect_slam: Annotated[bool, typer.Option("--perfect-slam", help="perfect localisation")] = False,
    candidates: Annotated[
        str, typer.Option(help="candidate set: own, mean_shift, components, union")
    ] = "own",
    decide_every: DecideEveryOpt = None,
    budget: BudgetOpt = None,
    kernels: Annotated[
        bool, typer.Option("--kernels", help="also time the calls into compiled kernels (~1 us a call more)")
    ] = False,
    json_out: JsonOpt = None,
) -> None:
    """One whole episode (after a 30 s warm-up that compiles what numba caches), its wall time per
    stage: robot and sensors, SLAM (front end, iSAM2, occupancy, covisibility), the decision (map
    read, costmap, Dijkstra, frontiers, clustering, candidate paths, selection), following, evaluation.
    The stages add up to the wall time; then the same wall time by kind of simulation step (a SLAM
    keyframe, a lidar read, a tracked camera frame, odometry only) and what the loop does outside the
    robot's step (decisions, following); with ``--kernels``, the compiled kernels' share. One core,
    threads pinned."""
    with user_errors():
        from explorl.bench.explore import run_label
        from explorl.bench.profile import KERNEL_HEADER, PROFILE_HEADER, STEP_HEADER, profile_episode
        from explorl.cli.common import console, parse_candidates
        from explorl.cycle.registry import make_selector
        from explorl.sim.episode import EpisodeConfig, run_episode

        make_selector(selector)
        cfg = EpisodeConfig(
            world=world,
            selector=selector,
            seed=seed,
            perfect_slam=perfect_slam,
            budget_s=budget,
            candidates=parse_candidates(candidates)[0],
            decide_every_s=decide_every,
        )
        from dataclasses import replace

        with console.status("warm-up (30 s simulated)"):
            run_episode(replace(cfg, budget_s=30.0))
        with console.status(f"profiling one episode of {selector} on {world}"):
            p = profile_episode(cfg, kernels=kernels)
        label = run_label(p.selector, cfg.candidates, decide_every)
        title = (
            f"{p.world}, {label}, seed {seed}: {p.simulated_s:.0f} s simulated in {p.wall_s:.2f} s "
            f"({p.real_time_factor:.0f}x real time); {p.decisions} decisions, median "
            f"{p.decision_ms_median:.1f} ms, p95 {p.decision_ms_p95:.1f} ms"
        )
        print_table(title, PROFILE_HEADER, p.table())
        print_table("the same wall time by kind of step (the plant's step, then the rest of the loop)",
                    STEP_HEADER, p.step_table())  # fmt: skip
        if p.compiled_s is not None:
            print_table(p.kernel_title(), KERNEL_HEADER, p.kernel_table())
        if json_out is not None:
            write_json(json_out, {"benchmark": "profile", "label": label, **asdict(p)})


@app.command("rollout")
def rollout(
    world: Annotated[str, typer.Option(help="world spec")] = "aws_house",
    seeds: Annotated[str, typer.Option(help="episode seeds, e.g. 0-2")] = "0-2",
    k: Annotated[int, typer.Option(help="candidates tried per decision, nearest by path first", min=1)] = 3,
    m: Annotated[int, typer.Option(help="rollouts per candidate, each on noise of its own", min=1)] = 2,
    candidates: Annotated[str, typer.Option(help="candidate set: own, mean_shift, components, union")] = (
        "components"
    ),
    decide_every: Annotated[
        float, typer.Option(help="re-decide at this period while driving [s] (inf: blocking goals)")
    ] = 3.0,
    slam: Annotated[bool, typer.Option("--slam", help="SLAM on (default: perfect localisation)")] = False,
    budget: BudgetOpt = None,
    spread: Annotated[
        int,
        typer.Option(
            help="instead: the noise floor, N episodes per candidate from the decisions 10, 30 and 50 "
            "percent of the way through nearest's episode, each with noise drawn afresh from there",
            min=0,
        ),
    ] = 0,
    jobs: JobsOpt = 0,
    json_out: JsonOpt = None,
) -> None:
    """How much faster frontier choice alone can make an episode: rollout improvement of `nearest`
    (docs/learned.md). At every decision the K candidates nearest by path are each tried by M
    rollouts (the episode replayed with the choices kept, the candidate, then `nearest`; noise from
    that decision on drawn afresh, so a rollout cannot know the episode's future), and the best mean
    is kept. The rollouts drive in the true world, so this bounds what a selector that reads only the
    map could gain. Prints each seed's time beside `nearest`'s on the same seed and the paired change.
    Costs about K x M episodes per decision: minutes per seed with perfect localisation."""
    with user_errors():
        import math

        from explorl.cli.common import console, parse_candidates
        from explorl.core.threads import map_pinned
        from explorl.experiments.stats import mean_ci
        from explorl.rl.rollout import probe_task
        from explorl.sim.episode import EpisodeConfig
        from explorl.world.registry import load_world

        load_world(world)  # a bad world fails before any episode
        every = None if math.isinf(decide_every) else decide_every
        cfgs = [
            EpisodeConfig(
                world=world, selector="nearest", seed=sd, perfect_slam=not slam, budget_s=budget,
                candidates=parse_candidates(candidates)[0], decide_every_s=every,
            )
            for sd in parse_seeds(seeds)
        ]  # fmt: skip
        if spread:
            _noise_spread(cfgs, k, spread, jobs, json_out)
            return
        with sim_progress("[bold]rollout improvement", counts=True) as progress:
            task = progress.add_task("", total=len(cfgs), status="")
            rows = map_pinned(
                probe_task, [(c, k, m) for c in cfgs], jobs or None, lambda _: progress.advance(task)
            )
        table = [
            (
                str(r["seed"]), f"{r['nearest_s']:.1f}" + ("" if r["nearest_completed"] else " (unfinished)"),
                f"{r['rollout_s']:.1f}" + ("" if r["rollout_completed"] else " (unfinished)"),
                f"{100 * r['change']:+.1f} %", f"{r['changed']} of {r['decisions']}", str(r["episodes"]),
                f"{r['wall_s']:.0f}",
            )
            for r in rows
        ]  # fmt: skip
        header = ["seed", "nearest [s]", "rollout [s]", "change", "decisions changed", "episodes", "wall [s]"]
        loc = "SLAM on" if slam else "perfect localisation"
        print_table(f"rollout improvement of nearest on {world} (k={k}, m={m}, {loc})", header, table)
        mean, ci = mean_ci([r["change"] for r in rows])
        console.print(
            f"paired change against nearest: {100 * mean:+.1f} ± {100 * ci:.1f} % (95 % CI, "
            f"{len(rows)} seeds); completed {sum(r['rollout_completed'] for r in rows)} vs "
            f"{sum(r['nearest_completed'] for r in rows)}"
        )
        if json_out is not None:
            write_json(json_out, {"benchmark": "rollout", "k": k, "m": m, "runs": rows})


def _noise_spread(cfgs: list, k: int, n: int, jobs: int, json_out: Path | None) -> None:
    from explorl.core.threads import map_pinned
    from explorl.rl.rollout import spread_task

    with sim_progress("[bold]noise spread", counts=True) as progress:
        task = progress.add_task("", total=len(cfgs), status="")
        items = [(c, k, n) for c in cfgs]
        out = map_pinned(spread_task, items, jobs or None, lambda _: progress.advance(task))
    table = [
        (
            str(r["seed"]), f"{r['decision']} of {r['decisions']}", str(r["rank"]), f"{r['mean_s']:.1f}",
            f"{r['std_s']:.1f}", f"{r['mean_s'] - r['nearest_mean_s']:+.1f}",
        )
        for r in (row for res in out for row in res)
    ]  # fmt: skip
    header = ["seed", "decision", "rank by path", "mean [s]", "std of one episode [s]", "vs nearest's [s]"]
    print_table(f"noise floor of rollouts on {cfgs[0].world} ({n} episodes per candidate)", header, table)
    if json_out is not None:
        write_json(json_out, {"benchmark": "rollout spread", "k": k, "n": n, "rows": out})


@app.command("scale")
def scale(
    generator: Annotated[str, typer.Option(help="world generator (sizes set its outer size)")] = "office",
    sizes: Annotated[
        str, typer.Option(help="outer sizes WxH [m], comma-separated")
    ] = "12x10,20x16,32x25,50x40,70x55,84x68",
    selector: Annotated[str, typer.Option(help="selector")] = "nearest",
    seeds: Annotated[str, typer.Option(help="generator and episode seeds, e.g. 0-2")] = "0",
    budget: Annotated[
        float,
        typer.Option(
            help="simulated seconds per episode (the same on every size; an episode that completes "
            "stops earlier, so e.g. 20000 runs whole episodes, where the SLAM's graph grows)",
            min=1,
        ),
    ] = 900.0,
    perfect_slam: Annotated[bool, typer.Option("--perfect-slam", help="perfect localisation")] = False,
    jobs: JobsOpt = 0,
    out: Annotated[Path | None, typer.Option(help="folder for scale.json and scale.png")] = None,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Cost against map size: GENERATOR:SEED@WxH worlds, each episode for BUDGET simulated seconds (or
    until it completes) in a fresh process, after a 30 s warm-up on aws_house: wall time per simulated
    second, decision median and p95, peak resident memory, against the reachable free area; a table
    and a log-log plot."""
    with user_errors():
        import json

        from explorl.bench.profile import scale_task
        from explorl.cli.common import console
        from explorl.core.errors import ConfigError
        from explorl.core.fileio import atomic_write_text
        from explorl.core.threads import map_pinned
        from explorl.cycle.registry import make_selector
        from explorl.sim.episode import EpisodeConfig
        from explorl.world.registry import load_world

        make_selector(selector)
        size_list = [s.strip() for s in sizes.split(",") if s.strip()]
        if not size_list:
            raise ConfigError("--sizes: give at least one WxH")
        ks = parse_seeds(seeds)
        specs = [f"{generator}:{k}@{s}" for s in size_list for k in ks]
        for spec in specs:
            load_world(spec, workspace=workspace)  # a bad generator or size fails before any episode
        cfgs = [
            EpisodeConfig(world=w, selector=selector, seed=k, budget_s=budget, perfect_slam=perfect_slam)
            for w, k in zip(specs, [k for _ in size_list for k in ks], strict=True)
        ]
        with sim_progress("[bold]scale episodes", counts=True) as progress:
            task = progress.add_task("", total=len(cfgs), status="")
            rows = map_pinned(
                scale_task, cfgs, jobs or None, lambda _: progress.advance(task), fresh_workers=True
            )
        rows.sort(key=lambda r: r["free_m2"])
        table = [
            (
                r["world"], f"{r['free_m2']:.0f}", f"{r['sim_s']:.0f}", f"{r['ms_per_sim_s']:.2f}",
                f"{1e3 / r['ms_per_sim_s']:.0f}x", f"{r['decision_ms_median']:.1f}",
                f"{r['decision_ms_p95']:.1f}",
                f"{100 * r['coverage_free']:.0f}", f"{r['peak_rss_mb']:.0f}",
            )
            for r in rows
        ]  # fmt: skip
        header = [
            "world", "reachable free [m²]", "simulated [s]", "wall ms per simulated s", "real time",
            "decision median [ms]", "decision p95 [ms]", "coverage_free %", "peak RSS [MB]",
        ]  # fmt: skip
        print_table(
            f"cost against map size ({selector}, {'perfect' if perfect_slam else 'SLAM on'})", header, table
        )
        if len(rows) > 1:
            growth = rows[-1]["ms_per_sim_s"] / rows[0]["ms_per_sim_s"]
            console.print(
                f"cost per simulated second grows {growth:.1f}x from {rows[0]['free_m2']:.0f} to "
                f"{rows[-1]['free_m2']:.0f} m² (the issue's bar: < 3x)"
            )
        console.print(decision_verdict(rows))
        folder = out if out is not None else Path(workspace) / "bench" / "scale"
        atomic_write_text(folder / "scale.json", json.dumps(rows, indent=1) + "\n")
        try:
            _plot_scale(rows, folder / "scale.png")
            console.print(f"results in {folder}")
        except Exception as exc:  # the figures are printed and written above
            console.print(f"(no plot: {exc})")


DECISION_BARS_MS = (20.0, 50.0)
"""the speed issue's bars on a decision's median and p95 [ms], at every size"""


def decision_verdict(rows: list[dict]) -> str:
    """One line: whether every row's decision median and p95 are within :data:`DECISION_BARS_MS`, and
    if not, the worst of each and how many rows miss."""
    med_bar, p95_bar = DECISION_BARS_MS
    bars = f"median <= {med_bar:.0f} ms and p95 <= {p95_bar:.0f} ms"
    miss = [r for r in rows if r["decision_ms_median"] > med_bar or r["decision_ms_p95"] > p95_bar]
    if not miss:
        return f"decisions within the issue's bars ({bars}) at every size"
    med = max(rows, key=lambda r: r["decision_ms_median"])
    p95 = max(rows, key=lambda r: r["decision_ms_p95"])
    return (
        f"decisions miss the issue's bars ({bars}) in {len(miss)} of {len(rows)} episodes: worst median "
        f"{med['decision_ms_median']:.1f} ms ({med['world']}), worst p95 {p95['decision_ms_p95']:.1f} ms "
        f"({p95['world']})"
    )


def _plot_scale(rows: list[dict], path: Path) -> None:
    from explorl.viz.plots import _pyplot, save_figure

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4.0))
    area = [r["free_m2"] for r in rows]
    ax.loglog(area, [r["ms_per_sim_s"] for r in rows], "o-", label="wall ms per simulated s")
    ax.loglog(area, [r["decision_ms_median"] for r in rows], "s-", label="decision median [ms]")
    ax.loglog(area, [r["decision_ms_p95"] for r in rows], "^-", label="decision p95 [ms]")
    ax.loglog(area, [r["peak_rss_mb"] for r in rows], "d--", label="peak RSS [MB]")
    ax.set_xlabel("reachable free area [m²]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("cost against map size")
    save_figure(fig, path)


app.command("explore")(explore)
app.command("pair")(pair)


@app.command("experiment")
def experiment_bench(
    world: Annotated[str, typer.Option(help="world spec")] = "aws_house",
    rounds: Annotated[int, typer.Option(help="rounds of the timed set", min=1)] = 20,
    long_run: Annotated[int, typer.Option(help="episodes of the memory run (0: skip)", min=0)] = 200,
    selector: Annotated[str, typer.Option(help="selector of every episode")] = "nearest",
    json_out: JsonOpt = None,
) -> None:
    """Experiment throughput and memory: a ROUNDS-round set with 1 and with 2 workers (wall time,
    episodes per hour per core), then LONG_RUN episodes with 2 workers, reporting the driver's and the
    workers' resident memory after the first 20 episodes and at the end."""
    with user_errors():
        import tempfile
        import time

        from explorl.experiments.runner import ExperimentSpec, rss_mb, run_experiment
        from explorl.store.db import Store

        rows = []
        figures: dict = {}
        with tempfile.TemporaryDirectory() as tmp:
            for workers in (1, 2):
                spec = ExperimentSpec(f"w{workers}", world, (selector,), (rounds,))
                with Store(Path(tmp) / f"w{workers}.db") as store:
                    t0 = time.perf_counter()
                    run_experiment(spec, store, Path(tmp) / f"w{workers}", workers=workers)
                    wall = time.perf_counter() - t0
                per_core = rounds / wall * 3600 / workers
                figures[f"workers_{workers}"] = {"wall_s": wall, "episodes_per_hour_per_core": per_core}
                rows.append(
                    (
                        f"{rounds} rounds, {workers} worker(s)",
                        f"{wall:.1f} s",
                        f"{per_core:.0f} episodes/h/core",
                    )
                )
            if long_run:
                seen: list[tuple[int, float, float]] = []

                def note(r: dict) -> None:
                    if not r["failed"]:
                        seen.append((len(seen) + 1, rss_mb(), r["worker"]["rss_mb"]))

                spec = ExperimentSpec("long", world, (selector,), (long_run,))
                with Store(Path(tmp) / "long.db") as store:
                    run_experiment(spec, store, Path(tmp) / "long", workers=2, on_done=note)
                k20 = min(20, len(seen)) - 1
                first, last = seen[: k20 + 1], seen
                drv20, drv_end = max(d for _, d, _ in first), max(d for _, d, _ in last)
                wrk20, wrk_end = max(w for _, _, w in first), max(w for _, _, w in last)
                figures["memory"] = {"driver_rss_mb": [drv20, drv_end], "worker_rss_mb": [wrk20, wrk_end]}
                rows.append(
                    (f"driver RSS after 20 / {len(seen)} episodes", f"{drv20:.0f} / {drv_end:.0f} MB", "")
                )
                rows.append(
                    (f"worker RSS after 20 / {len(seen)} episodes", f"{wrk20:.0f} / {wrk_end:.0f} MB", "")
                )
        print_table(f"experiment runner on {world} ({selector})", ["", "", ""], rows)
        if json_out is not None:
            write_json(json_out, {"benchmark": "experiment", **figures})
