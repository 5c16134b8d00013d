"""``explorl experiment`` (sets of rounds, stored and resumable) and ``explorl reproduce`` (the study)."""

from __future__ import annotations

import hashlib
import shlex
import sys
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from explorl.cli.common import (
    DEFAULT_WORKSPACE,
    JobsOpt,
    StartOpt,
    WorkspaceOpt,
    console,
    parse_start,
    print_table,
    sim_progress,
    user_errors,
)

IMITATION_NOTE = (
    "The recorded choice of an explorb run is the candidate with the highest utility and the state is "
    "sorted by utility, so 'always slot 0' is the argmax itself: the paper's agents learn to imitate "
    "it and can at best equal it; their accuracy says how often they fail to output a constant."
)


def baseline_rows(base: dict[str, float] | None) -> list[tuple[str, ...]]:
    """The trivial pickers' rows under a training table (algo column: the picker)."""
    if base is None:
        return []
    return [
        ("slot 0 (argmax)", "-", "-", "-", "-", f"{100 * base['slot 0']:.1f} %"),
        ("nearest", "-", "-", "-", "-", f"{100 * base['nearest']:.1f} %"),
    ]


def _ints(text: str, what: str) -> tuple[int, ...]:
    from explorl.core.errors import ConfigError

    try:
        out = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ConfigError(f"{what}: expected comma-separated integers, got {text!r}") from None
    if not out:
        raise ConfigError(f"{what}: empty")
    return out


def run_spec(spec: Any, workspace: Path, workers: int, backend: str, address: str | None, label: str) -> Any:
    """Run an experiment spec with a progress bar; returns (store episodes, summary)."""
    from explorl.experiments.runner import run_experiment
    from explorl.store.db import Store

    with Store(workspace / "explorl.db") as store:
        with sim_progress(label, counts=True) as bar:
            task = bar.add_task("", total=len(spec.configs()), status="")
            failed = 0

            def done(r: dict) -> None:
                nonlocal failed
                failed += bool(r["failed"])
                bar.advance(task)
                bar.update(task, status=f"{failed} failed" if failed else "")

            summary = run_experiment(
                spec, store, workspace / "experiments" / spec.name, workers or None, backend, address, done
            )
        episodes = store.episodes(spec.dataset)
    console.print(
        f"{spec.name}: {summary.total} episodes, {summary.already_done} already in the store, "
        f"{summary.ran} run now, {summary.failed} failed"
    )
    return episodes, summary


def experiment_command(
    world: Annotated[str, typer.Option(help="world spec")] = "aws_house",
    selectors: Annotated[
        str, typer.Option(help="comma-separated selectors (learned, learned:MODEL.json, dqn:MODEL too)")
    ] = "explorb,nearest",
    rounds: Annotated[str, typer.Option(help="set sizes (nested sets of seeds)")] = "5,10,15,20",
    first_seed: Annotated[int, typer.Option("--first-seed", "--seed", help="seed of the first round")] = 0,
    seeds: Annotated[
        str, typer.Option(help="explicit seeds of the rounds, e.g. 0-19 or 3,5,8 (overrides --first-seed)")
    ] = "",
    name: Annotated[str, typer.Option(help="experiment name (default: from the world and options)")] = "",
    workers: JobsOpt = 0,
    backend: Annotated[str, typer.Option(help="local (process pool) or ray")] = "local",
    address: Annotated[str, typer.Option(help="Ray cluster address (with --backend ray)")] = "",
    perfect_slam: Annotated[bool, typer.Option("--perfect-slam", help="perfect localisation")] = False,
    budget: Annotated[float, typer.Option(help="simulated-time budget [s] (0: the world's)", min=0)] = 0.0,
    start: StartOpt = "",
    cnn_similarity: Annotated[
        str,
        typer.Option(help="also score maps with these CNNs (inception_v3,vgg16,resnet50; needs torchvision)"),
    ] = "",
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Run every selector over sets of rounds; every episode goes to the store as it finishes, and the
    same command resumes an interrupted experiment without repeating work. Writes a report (Markdown,
    PNGs, HTML) to WORKSPACE/experiments/NAME."""
    with user_errors():
        from explorl.core.fileio import slug
        from explorl.core.types import Pose2
        from explorl.cycle.registry import make_selector
        from explorl.experiments.report import STATS_HEADER, write_report
        from explorl.experiments.runner import ExperimentSpec
        from explorl.world.registry import load_world

        sels = tuple(s.strip() for s in selectors.split(",") if s.strip())
        for s in sels:
            make_selector(s)
        start_pose = parse_start(start)
        w = load_world(world, workspace=workspace)
        if start_pose is not None:
            w.with_start(Pose2(*start_pose))  # a start in a wall is refused here, not in every worker
        rr = _ints(rounds, "--rounds")
        if not name:
            key = f"{sels}{rr}{first_seed}{seeds}{perfect_slam}{budget}"
            key += f"{start_pose}" if start_pose else ""  # names made before --start stay the same
            name = slug(
                f"{world.replace(':', '_').replace('/', '_')}-{hashlib.sha256(key.encode()).hexdigest()[:8]}"
            )
        from explorl.cli.common import parse_seeds

        seed_list = tuple(parse_seeds(seeds)) if seeds else ()
        cnn_models = tuple(m.strip() for m in cnn_similarity.split(",") if m.strip())
        if cnn_models:  # refused before any episode runs, not after all of them
            from explorl.core.errors import ConfigError
            from explorl.experiments.cnn_similarity import MODELS, weights_file

            for m in cnn_models:
                if m not in MODELS:
                    raise ConfigError(f"--cnn-similarity: unknown {m!r}; choose from {', '.join(MODELS)}")
                if not weights_file(m).exists():
                    raise ConfigError(
                        f"--cnn-similarity: {m}'s ImageNet weights are not in the torch hub cache "
                        f"({weights_file(m)}); nothing is downloaded at run time"
                    )
        spec = ExperimentSpec(
            name, world, sels, rr, first_seed, perfect_slam, budget or None, seed_list, start_pose
        )
        ws = Path(workspace)
        episodes, _ = run_spec(spec, ws, workers, backend, address or None, f"[bold]{name}")
        cmd = "explorl " + " ".join(shlex.quote(a) for a in sys.argv[1:])
        extra = []
        if cnn_models:
            from explorl.experiments.report import cnn_section

            extra.append(cnn_section(spec, ws / "experiments" / name, cnn_models))
        md, html, stats = write_report(
            spec, episodes, ws / "experiments" / name, extra_sections=extra, command=cmd
        )
        print_table(f"{name} ({world})", STATS_HEADER, [s.row() for s in stats])
        console.print(f"report: {md} and {html}")
        failed = sum(1 for e in episodes if e.metrics.get("failed"))
        if failed:
            from explorl.cli.common import err_console

            err_console.print(
                f"error: {failed} of {len(episodes)} episodes failed (tracebacks in the store and the "
                "report); the finished ones are stored, rerun to retry the failed",
                markup=False,
                highlight=False,
            )
            raise typer.Exit(code=1)


def reproduce_command(
    world: Annotated[str, typer.Option(help="world spec")] = "aws_house",
    quick: Annotated[
        bool, typer.Option("--quick", help="a small study (minutes) with every table and figure")
    ] = False,
    seed: Annotated[
        int, typer.Option("--seed", help="seed of the first collection run (the test runs start 100 later)")
    ] = 0,
    workers: JobsOpt = 0,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """The whole study: explorb collection runs, the decision dataset, the four DQN variants trained per
    set size, test runs with every trained model and the heuristic baselines, evaluation and report."""
    with user_errors():
        from explorl.experiments.report import STATS_HEADER, write_report
        from explorl.experiments.runner import ExperimentSpec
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

        t0 = time.perf_counter()
        ws = Path(workspace)
        tag = world.replace(":", "_").replace("/", "_") + ("-quick" if quick else "")
        tag += f"-seed{seed}" if seed else ""  # seed 0 keeps the names made before --seed
        sizes = (2, 4) if quick else (5, 10, 15, 20)
        held = 1 if quick else 5
        budget = None
        # 1. collection runs with explorb: the decision dataset
        collect = ExperimentSpec(
            f"{tag}-collect", world, ("explorb",), (max(sizes) + held,), seed, False, budget
        )
        eps, _ = run_spec(collect, ws, workers, "local", None, "[bold]collection runs (explorb)")
        with Store(ws / "explorl.db") as store:
            good = sorted((e for e in eps if not e.metrics.get("failed")), key=lambda e: e.seed or 0)
            runs = [store.decisions(e.id) for e in good]
        test_rows = transitions_from_runs(runs[max(sizes) :]) if len(runs) > max(sizes) else None
        # 2. the four variants per set size
        models = ws / "experiments" / f"{tag}-models"
        rows: list[tuple[str, ...]] = []
        figs, model_files = [], []
        for algo in ALGOS:
            curves = {}
            for n in sizes:
                c0 = time.process_time()
                res = train_paper(transitions_from_runs(runs[:n]), PaperConfig(algo=algo))
                cpu = time.process_time() - c0
                path = models / f"{algo}_{n}.pt"
                save_model(res, path, {"dataset": collect.dataset, "runs": n})
                model_files.append(path)
                curves[f"{n} runs"] = res.losses
                acc = "-" if test_rows is None else f"{100 * accuracy(res.net, test_rows):.1f} %"
                rows.append((algo, str(n), str(res.rows), f"{cpu:.1f} s", f"{res.losses[-1]:.3f}", acc))
            figs.append(
                (f"MSE loss per epoch: {algo}", plot_losses(curves, models / f"loss_{algo}.png", title=algo))
            )
        train_header = ["algo", "runs", "rows", "CPU", "final loss", "held-out accuracy"]
        rows += baseline_rows(baseline_accuracies(test_rows) if test_rows is not None else None)
        print_table("offline training (the paper's formulation)", train_header, rows)
        console.print(IMITATION_NOTE)
        # 3. test runs: every trained model and the heuristic baselines
        baselines = ("explorb", "nearest", "explore_lite") if quick else (
            "explorb", "explorb_paper", "nearest", "explore_lite", "greedy_gain", "rrt_revenue"
        )  # fmt: skip
        test_models = [f"dqn:{f}" for f in model_files if quick is False or f.stem.endswith(f"_{max(sizes)}")]
        test_rounds = (3,) if quick else sizes
        test = ExperimentSpec(
            f"{tag}-test", world, (*test_models, *baselines), test_rounds, seed + 100, False, budget
        )
        eps, _ = run_spec(test, ws, workers, "local", None, "[bold]test runs")
        from explorl.experiments.report import _md_table

        cmd = (
            "explorl reproduce"
            + (f" --world {world}" if world != "aws_house" else "")
            + (" --quick" if quick else "")
            + (f" --seed {seed}" if seed else "")
        )
        held_out = len(runs) - max(sizes)
        few = (
            f" **{held_out} held-out run{'s' if held_out != 1 else ''}: too few for the accuracy to mean "
            "more than a smoke test.**"
            if held_out < 5
            else ""
        )
        intro = (
            f"Trained on the first N of {len(runs)} explorb runs of {world} (nested sets, ours; the "
            f"original trained model N on its own independent set N); held-out accuracy on the last "
            f"{held_out} runs.{few} {IMITATION_NOTE}\n\n"
        )
        training = ("Offline training (paper formulation)", intro + _md_table(train_header, rows))
        md, html, stats = write_report(
            test,
            eps,
            ws / "experiments" / test.name,
            extra_sections=[training],
            extra_figures=figs,
            command=cmd,
        )
        print_table(f"test runs on {world}", STATS_HEADER, [s.row() for s in stats])
        console.print(f"report: {md}\n        {html}\n({time.perf_counter() - t0:.0f} s)")
        best_model = models / f"dueling_ddqn_{max(sizes)}.pt"
        console.print(next_steps(world, ws, best_model, html))


def next_steps(world: str, workspace: Path, model: Path, report: Path) -> str:
    """What the study made and three commands to try next, with the paths it wrote (they run as
    printed from the folder the study ran in)."""
    w = "" if Path(workspace) == DEFAULT_WORKSPACE else f" -w {workspace}"
    lines = [
        "made: the decision dataset in "
        + str(workspace / "explorl.db")
        + f", models in {model.parent}, the report above",
        "next:",
        f"  explorl explore --world {world} --selector dqn:{model} --gif{w}   # a trained selector",
        f"  explorl explore --world {world} --selector learned --gif{w}   # the shipped learned selector",
        f"  xdg-open {report}   # the report (or open it in any browser)",
    ]
    return "\n".join(lines)
