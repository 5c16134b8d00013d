"""``explorl train``: the paper's offline DQN training on a stored dataset."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from explorl.cli.common import DEFAULT_WORKSPACE, WorkspaceOpt, console, print_table, user_errors


def train_command(
    dataset: Annotated[str, typer.Option(help="dataset in the workspace store, e.g. aws_house/20")],
    algo: Annotated[str, typer.Option(help="dqn | ddqn | dueling_dqn | dueling_ddqn | all")] = "dueling_ddqn",
    sizes: Annotated[
        str, typer.Option(help="train on the first N runs for each N (the paper: 5,10,15,20)")
    ] = "",
    epochs: Annotated[int, typer.Option(help="training epochs", min=1)] = 100,
    out: Annotated[Path | None, typer.Option(help="folder for models and loss plots")] = None,
    seed: Annotated[int, typer.Option(help="training seed")] = 0,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Train, save each model with its config and checksum, plot the loss per epoch; the runs beyond
    the largest size are held out and scored (picks equal to the recorded best)."""
    with user_errors():
        import time

        from explorl.core.errors import ConfigError
        from explorl.rl.networks import ALGOS
        from explorl.rl.paper import PaperConfig, accuracy, save_model, train_paper, transitions_from_runs
        from explorl.store.db import Store
        from explorl.viz.plots import plot_losses

        algos = list(ALGOS) if algo == "all" else [algo]
        for a in algos:
            PaperConfig(algo=a)
        with Store(Path(workspace) / "explorl.db") as store:
            eps = sorted(store.episodes(dataset), key=lambda e: (e.seed is None, e.seed, e.id))
            if not eps:
                raise ConfigError(f"--dataset: {dataset!r} is not in {store.path}")
            runs = [store.decisions(e.id) for e in eps]
        try:
            ns = [int(x) for x in sizes.split(",") if x.strip()] or [len(runs)]
        except ValueError:
            raise ConfigError(f"--sizes: expected e.g. 5,10,15,20, got {sizes!r}") from None
        if max(ns) > len(runs) or min(ns) < 1:
            raise ConfigError(f"--sizes: {dataset} has {len(runs)} runs")
        held = runs[max(ns) :]
        test = transitions_from_runs(held) if held and any(len(r) for r in held) else None
        folder = out if out is not None else Path(workspace) / "models" / dataset.replace("/", "_")
        rows = []
        for a in algos:
            curves = {}
            for n in ns:
                t0 = time.process_time()
                res = train_paper(
                    transitions_from_runs(runs[:n]), PaperConfig(algo=a, epochs=epochs, seed=seed)
                )
                cpu = time.process_time() - t0
                digest = save_model(res, folder / f"{a}_{n}.pt", {"dataset": dataset, "runs": n})
                curves[f"{n} runs"] = res.losses
                acc = "-" if test is None else f"{100 * accuracy(res.net, test):.1f} %"
                rows.append(
                    (a, str(n), str(res.rows), f"{cpu:.1f} s", f"{res.losses[-1]:.3f}", acc, digest[:12])
                )
            plot_losses(curves, folder / f"loss_{a}.png", title=f"{a} on {dataset}")
        print_table(
            f"offline training on {dataset} ({len(held)} runs held out)",
            ["algo", "runs", "rows", "CPU", "final loss", "held-out accuracy", "sha256"],
            rows,
        )
        console.print(f"models and loss plots in {folder}")
