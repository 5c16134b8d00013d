"""``explorl train``: the paper's offline DQN training on a stored dataset."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer

from explorl.cli.common import (
    DEFAULT_WORKSPACE,
    WorkspaceOpt,
    console,
    print_table,
    sim_progress,
    user_errors,
)


def train_command(
    dataset: Annotated[str, typer.Option(help="dataset in the workspace store, e.g. aws_house/20")],
    algo: Annotated[str, typer.Option(help="dqn | ddqn | dueling_dqn | dueling_ddqn | all")] = "dueling_ddqn",
    sizes: Annotated[
        str,
        typer.Option(
            help="train on the first N runs of this dataset for each N, e.g. 5,10,15,20 (nested sets, ours; "
            "the original trained model N on its own independent set train_data/aws_house/N)"
        ),
    ] = "",
    independent: Annotated[
        bool,
        typer.Option(
            "--independent",
            help="the original's layout: model N trains on all runs of DATASET/N (e.g. --dataset aws_house "
            "--sizes 5,10,15,20 after `dataset import train_data/aws_house`) and is scored on the other sets",
        ),
    ] = False,
    epochs: Annotated[int, typer.Option(help="training epochs", min=1)] = 100,
    out: Annotated[Path | None, typer.Option(help="folder for models and loss plots")] = None,
    seed: Annotated[int, typer.Option(help="training seed")] = 0,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Train, save each model with its config and checksum, plot the loss per epoch, and score it on
    runs it never saw (picks equal to the recorded best), beside the trivial pickers on the same rows:
    nested sets (ours) hold out the runs beyond the largest size; --independent sets are scored on
    the runs of the other sets."""
    with user_errors():
        import time

        from explorl.cli.experiment import IMITATION_NOTE, baseline_rows
        from explorl.core.errors import ConfigError
        from explorl.rl.networks import ALGOS
        from explorl.rl.paper import (
            PaperConfig,
            accuracy,
            baseline_accuracies,
            save_model,
            train_paper,
            transitions_from_runs,
        )
        from explorl.store.db import Store
        from explorl.viz.plots import plot_losses

        algos = list(ALGOS) if algo == "all" else [algo]
        for a in algos:
            PaperConfig(algo=a)
        try:
            ns = [int(x) for x in sizes.split(",") if x.strip()]
        except ValueError:
            raise ConfigError(f"--sizes: expected e.g. 5,10,15,20, got {sizes!r}") from None
        if independent and not ns:
            raise ConfigError("--independent needs --sizes (the sets DATASET/N to train on)")

        def load(name: str, store: Store) -> list:
            eps = sorted(store.episodes(name), key=lambda e: (e.seed is None, e.seed, e.id))
            if not eps:
                have = ", ".join(sorted(store.datasets())) or "none"
                world = name.split("/")[0]
                raise ConfigError(
                    f"--dataset: {name!r} is not in {store.path} (datasets: {have}); make it with "
                    f"`explorl dataset collect --world {world} --runs 20` or `explorl dataset import "
                    "train_data/<env>`"
                )
            return [store.decisions(e.id) for e in eps]

        with Store(Path(workspace) / "explorl.db") as store:
            if independent:
                sets = {n: load(f"{dataset}/{n}", store) for n in ns}
            else:
                runs = load(dataset, store)
                ns = ns or [len(runs)]
                if max(ns) > len(runs) or min(ns) < 1:
                    raise ConfigError(f"--sizes: {dataset} has {len(runs)} runs")
                sets = {n: runs[:n] for n in ns}

        def unseen(n: int) -> Any:
            held = [r for m in ns if m != n for r in sets[m]] if independent else runs[max(ns) :]
            return transitions_from_runs(held) if held and any(len(r) for r in held) else None

        tests = {n: unseen(n) for n in ns}
        folder = out if out is not None else Path(workspace) / "models" / dataset.replace("/", "_")
        rows: list[tuple[str, ...]] = []
        for a in algos:
            curves = {}
            for n in ns:
                t0 = time.process_time()
                res = train_paper(
                    transitions_from_runs(sets[n]), PaperConfig(algo=a, epochs=epochs, seed=seed)
                )
                cpu = time.process_time() - t0
                name = f"{dataset}/{n}" if independent else dataset
                digest = save_model(res, folder / f"{a}_{n}.pt", {"dataset": name, "runs": len(sets[n])})
                curves[f"{n} runs"] = res.losses
                test = tests[n]
                acc = "-" if test is None else f"{100 * accuracy(res.net, test):.1f} %"
                rows.append(
                    (a, str(n), str(res.rows), f"{cpu:.1f} s", f"{res.losses[-1]:.3f}", acc, digest[:12])
                )
            plot_losses(curves, folder / f"loss_{a}.png", title=f"{a} on {dataset}")
        for n in ns if independent else ns[-1:]:  # nested sets share one held-out set
            base = baseline_accuracies(tests[n]) if tests[n] is not None else None
            rows += [(r[0], str(n) if independent else "-", *r[2:], "") for r in baseline_rows(base)]
        layout = "independent sets DATASET/N" if independent else "the first N runs; the rest held out"
        print_table(
            f"offline training on {dataset} ({layout})",
            ["algo", "runs", "rows", "CPU", "final loss", "held-out accuracy", "sha256"],
            rows,
        )
        if any(t is not None for t in tests.values()):
            console.print(IMITATION_NOTE)
        console.print(f"models and loss plots in {folder}")


def train_online_command(
    method: Annotated[
        str,
        typer.Option(help="search (CMA-ES on the learned selector's weights: the shipped model) | dqn"),
    ] = "search",
    algo: Annotated[str, typer.Option(help="dqn: dqn | ddqn | dueling_dqn | dueling_ddqn")] = "dueling_ddqn",
    steps: Annotated[int, typer.Option(help="dqn: decisions to train on (all envs together)", min=1)] = 3000,
    envs: Annotated[int, typer.Option(help="dqn: simulators in parallel processes", min=1)] = 2,
    generations: Annotated[int, typer.Option(help="search: CMA-ES generations", min=1)] = 14,
    popsize: Annotated[int, typer.Option(help="search: weight vectors per generation", min=2)] = 10,
    worlds_per_generation: Annotated[
        int, typer.Option(help="search: training worlds per generation (every member runs them all)", min=1)
    ] = 20,
    candidates: Annotated[
        str, typer.Option(help="search: candidate set, mean_shift | components | union")
    ] = "components",
    start: Annotated[
        str,
        typer.Option(
            help="search: auto | nearest | explore_lite | learned (the packaged model) | learned:MODEL.json"
        ),
    ] = "auto",
    unknown_counts: Annotated[
        str,
        typer.Option(
            help="search: gain and novelty count every unknown cell of the disc (disc) or only the cells "
            "connected to the frontier (connected), stored in the model"
        ),
    ] = "disc",
    perfect_slam: Annotated[
        bool, typer.Option("--perfect-slam/--slam", help="search: train with perfect localisation")
    ] = True,
    clean_slam: Annotated[
        bool,
        typer.Option(
            "--clean-slam",
            help="search: train with SLAM on, noise-free odometry and no tracking loss (the SLAM map "
            "without its noise; implies --slam)",
        ),
    ] = False,
    hidden: Annotated[
        int,
        typer.Option(
            help="search: hidden units of a tanh residual added to the linear score (0 = the linear rule)",
            min=0,
        ),
    ] = 0,
    decide_every: Annotated[
        float,
        typer.Option(
            help="search: re-decide at this period while driving [s], stored in the model; 0 = blocking goals"
        ),
    ] = 3.0,
    run_every: Annotated[
        float | None,
        typer.Option(help="search: the period stored in the written model instead (default: --decide-every)"),
    ] = None,
    jobs: Annotated[int, typer.Option(help="search: episodes in parallel (0 = one per core)", min=0)] = 2,
    worlds: Annotated[
        str,
        typer.Option(
            help="comma-separated generators (bookstore, floorplan, house, maze, office; a name given"
            " twice is drawn twice as often) or world specs"
        ),
    ] = "bookstore,house,maze,office",
    world_seeds: Annotated[
        str, typer.Option(help="generator seeds for training, inclusive: LO-HI")
    ] = "0-999",
    size_range: Annotated[
        str,
        typer.Option(help="search: generated worlds' width, height x a factor in LO-HI, e.g. 0.8-1.5"),
    ] = "0.8-1.3",
    budget: Annotated[
        float | None, typer.Option(help="simulated-time budget of a training episode [s] (dqn: 1200)")
    ] = None,
    seed: Annotated[int, typer.Option(help="training seed")] = 0,
    out: Annotated[Path | None, typer.Option(help="output folder (model, logs)")] = None,
    resume: Annotated[bool, typer.Option(help="dqn: continue from OUT/checkpoint.pt")] = False,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Train a frontier selector on generated worlds. --method search (default) reproduces the shipped
    'learned' selector: CMA-ES on its weights, objective the mean exploration time (OUT/model.json,
    OUT/search.json, OUT/search.png; use as --selector learned:OUT/model.json). --method dqn trains a
    DQN-family network in explorl/FrontierExploration-v2 (OUT/model.pt, TensorBoard in OUT/tb)."""
    with user_errors():
        from explorl.core.errors import ConfigError

        try:
            lo, hi = (int(x) for x in world_seeds.split("-"))
        except ValueError:
            raise ConfigError(f"--world-seeds: expected LO-HI, e.g. 0-999, got {world_seeds!r}") from None
        world_list = tuple(w.strip() for w in worlds.split(",") if w.strip())
        if method == "search":
            from explorl.rl.search import SearchConfig

            try:
                s_lo, s_hi = (float(x) for x in size_range.split("-"))
            except ValueError:
                raise ConfigError(f"--size-range: expected LO-HI, e.g. 0.8-1.5, got {size_range!r}") from None
            if run_every is not None and not (math.isfinite(run_every) and run_every > 0):
                raise ConfigError(f"--run-every: a positive period [s], got {run_every!r}")

            scfg = SearchConfig(
                generations=generations,
                popsize=popsize,
                worlds_per_generation=worlds_per_generation,
                worlds=world_list,
                world_seeds=(lo, hi),
                size_range=(s_lo, s_hi),
                candidates=candidates,
                unknown_counts=unknown_counts,
                start=start,
                perfect_slam=perfect_slam and not clean_slam,
                clean_slam=clean_slam,
                hidden=hidden,
                decide_every_s=None if decide_every == 0 else decide_every,
                run_every_s=run_every,
                budget_s=budget,
                seed=seed,
                jobs=jobs,
            )
            _train_search(scfg, out if out is not None else Path(workspace) / "models" / "learned")
            return
        if method != "dqn":
            raise ConfigError(f"--method: {method!r} is not search or dqn")
        from explorl.rl.online import OnlineConfig

        cfg = OnlineConfig(
            algo=algo,
            total_steps=steps,
            n_envs=envs,
            worlds=world_list,
            world_seeds=(lo, hi),
            budget_s=1200.0 if budget is None else budget,
            seed=seed,
        )
        _train_dqn(cfg, out if out is not None else Path(workspace) / "models" / f"online_{algo}", resume)


def _train_dqn(cfg: Any, folder: Path, resume: bool) -> None:
    """--method dqn: train with a progress bar, write OUT/model.pt and say what it made."""
    from explorl.rl.online import save_online_model, train_online

    with sim_progress("training", counts=True) as bar:
        task = bar.add_task("train", total=cfg.total_steps, status="")

        def on_step(done: int, st: dict[str, float]) -> None:
            bar.update(
                task, completed=done, status=f"eps {st['epsilon']:.2f}  episodes {int(st['episodes'])}"
            )

        res = train_online(cfg, folder, resume=resume, on_step=on_step)
    digest = save_online_model(res, folder / "model.pt")
    tail = res.times[-20:]
    done = res.completed[-20:]
    console.print(
        f"{res.steps} decisions, {res.episodes} episodes in {res.seconds:.0f} s; "
        f"last {len(tail)} episodes: "
        f"mean time {sum(tail) / max(len(tail), 1):.0f} s, completed {sum(done)}/{len(done)}"
    )
    console.print(f"model {folder / 'model.pt'} (sha256 {digest[:12]}); TensorBoard: {folder / 'tb'}")


def _train_search(cfg: Any, folder: Path) -> None:
    from explorl.core.threads import pin_threads
    from explorl.rl.search import Generation, episodes_total, search

    pin_threads(1)
    rows: list[list[Any]] = []
    with sim_progress("search", counts=True) as bar:
        task = bar.add_task("search", total=episodes_total(cfg), status="")

        def on_episode(_: Any) -> None:
            bar.advance(task)

        def on_generation(g: Generation) -> None:
            gain = 100.0 * (g.start_s - g.mean_model_s) / g.start_s
            status = f"gen {g.index + 1}/{cfg.generations}  model vs start {gain:+.1f} %"
            bar.update(task, status=status)
            if not console.is_terminal:  # a log file (nohup, CI): one line per generation instead
                console.print(
                    f"search {status}: model {g.mean_model_s:.0f} s, start {g.start_s:.0f} s, "
                    f"population {g.population_mean_s:.0f} s ({g.seconds:.0f} s wall)"
                )
            rows.append(
                [g.index + 1, f"{g.population_mean_s:.0f}", f"{g.best_s:.0f}", f"{g.mean_model_s:.0f}",
                 f"{g.start_s:.0f}", f"{gain:+.1f} %"]
            )  # fmt: skip

        res = search(cfg, folder, on_generation=on_generation, on_episode=on_episode)
    digest = res.model.save(folder / "model.json")
    _plot_search(res, folder / "search.png")
    print_table(
        f"policy search from {res.start} (mean exploration time per generation, same worlds) [s]",
        ["gen", "population", "best", "model", res.start, "model vs start"],
        rows,
    )
    w = ", ".join(f"{k} {v:+.3f}" for k, v in res.model.weights.items())
    r = res.model.residual
    console.print(
        f"{res.episodes} episodes, {res.decisions} decisions in {res.seconds:.0f} s "
        f"({res.decisions_per_second:.1f} decisions/s); weights: {w}"
        + (f"; a residual of {r.hidden} tanh units" if r is not None else "")
    )
    model = folder / "model.json"
    console.print(f"model {model} (sha256 {digest[:12]}); use --selector learned:{model}")


def _plot_search(res: Any, path: Path) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:  # the viz extra is optional
        return
    from explorl.core.fileio import atomic_write_bytes

    g = res.generations
    x = [k.index + 1 for k in g]
    fig, (ax, rel) = plt.subplots(2, 1, figsize=(6.4, 5.0), sharex=True)
    ax.plot(x, [k.population_mean_s for k in g], label="population mean", color="0.6")
    ax.plot(x, [k.mean_model_s for k in g], label="model (distribution mean)", color="C0")
    ax.plot(x, [k.start_s for k in g], label=f"start: {res.start}", color="C3", ls="--")
    ax.set_ylabel("mean exploration time [s]")
    ax.legend(fontsize=8)
    gain = [100.0 * (k.start_s - k.mean_model_s) / k.start_s for k in g]
    rel.bar(x, gain, color=["C2" if v > 0 else "C3" for v in gain])
    rel.axhline(0.0, color="k", lw=0.8)
    rel.set_ylabel(f"model faster than {res.start} [%]")
    rel.set_xlabel("generation (fresh worlds each; both on the same ones)")
    fig.tight_layout()
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
