"""``explorl dataset``: decision records in the workspace store, and the original CSV layout."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from explorl.cli.common import DEFAULT_WORKSPACE, JobsOpt, WorkspaceOpt, console, print_table, user_errors

app = typer.Typer(help="Decision records: collect, import, export, stats.", no_args_is_help=True)


def _store(workspace: Path):  # type: ignore[no-untyped-def]
    from explorl.store.db import Store

    return Store(Path(workspace) / "explorl.db")


@app.command("collect")
def collect(
    world: Annotated[str, typer.Option("--world", help="world spec")] = "aws_house",
    runs: Annotated[int, typer.Option(help="episodes (seeds 0..RUNS-1 after --first-seed)", min=1)] = 20,
    selector: Annotated[str, typer.Option(help="selector whose decisions are recorded")] = "explorb",
    first_seed: Annotated[int, typer.Option("--first-seed", "--seed", help="seed of the first run")] = 0,
    dataset: Annotated[str | None, typer.Option(help="dataset name (default WORLD/RUNS)")] = None,
    jobs: JobsOpt = 0,
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Run RUNS episodes and store every decision (the paper's "training runs"); one transaction each.
    Idempotent: runs whose config (and map / model content) the dataset holds already are not run
    again, so collecting the same name and seeds twice adds nothing."""
    with user_errors():
        from explorl.bench.explore import run_many, run_one_with_records
        from explorl.core.fileio import exclusive_lock, slug
        from explorl.cycle.registry import make_selector
        from explorl.experiments.runner import StoredConfigs
        from explorl.sim.episode import EpisodeConfig
        from explorl.world.registry import load_world

        make_selector(selector)
        w = load_world(world, workspace=workspace)
        name = dataset or f"{w.name}/{runs}"
        cfgs = [EpisodeConfig(world=world, selector=selector, seed=first_seed + k) for k in range(runs)]
        stored = StoredConfigs(cfgs)
        done = 0
        lock = Path(workspace) / "datasets" / ".locks" / f"{slug(name)}.lock"
        with _store(workspace) as store, exclusive_lock(lock, f"dataset {name!r}"):
            todo = stored.todo(store.finished_hashes(name))

            def write(result: tuple) -> None:  # one transaction per episode, as each one finishes
                nonlocal done
                m, rows, cfg = result
                store.add_episode(
                    world=w.name,
                    selector=selector,
                    seed=m["seed"],
                    dataset=name,
                    decisions=rows,
                    config=stored.stored(cfg),
                    metrics=m,
                )
                done += 1

            with console.status(f"collecting {len(todo)} runs of {selector} on {w.name}"):
                run_many(todo, jobs=jobs or None, on_done=write, fn=run_one_with_records)
        again = len(cfgs) - len(todo)
        console.print(
            f"stored {done} episodes as dataset {name!r} in {Path(workspace) / 'explorl.db'}"
            + (f"; {again} were stored already (not run again)" if again else "")
        )


@app.command("import")
def import_(
    folder: Annotated[Path, typer.Argument(help="an original train_data/<env> folder with <N>/ subfolders")],
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Import the original CSV layout: each <N>/ subfolder becomes dataset <env>/<N>. Idempotent: a
    file whose name and content the dataset holds already is not added again."""
    with user_errors():
        from explorl.store.original_csv import import_folder

        with _store(workspace) as store:
            added = import_folder(store, folder)
        print_table(
            "imported",
            ["dataset", "runs added", "already stored"],
            [(k, str(a), str(b)) for k, (a, b) in added.items()],
        )


@app.command("export")
def export(
    dataset: Annotated[str, typer.Option(help="dataset name, e.g. aws_house/20")],
    out: Annotated[Path, typer.Option(help="root folder; files go to OUT/<env>/<N>/")],
    workspace: WorkspaceOpt = DEFAULT_WORKSPACE,
) -> None:
    """Write a dataset in the original CSV layout."""
    with user_errors():
        from explorl.store.original_csv import SLOTS, export_dataset, truncated_decisions

        with _store(workspace) as store:
            paths = export_dataset(store, dataset, out)
            cut = sum(truncated_decisions(store.decisions(e.id)) for e in store.episodes(dataset))
        console.print(
            f"wrote {len(paths)} files to {paths[0].parent if paths else out}"
            + (f"; {cut} decisions had more than {SLOTS} centroids and keep the {SLOTS} best" if cut else "")
        )


@app.command("stats")
def stats(workspace: WorkspaceOpt = DEFAULT_WORKSPACE) -> None:
    """Datasets in the store: runs, decisions, completions."""
    with user_errors():
        with _store(workspace) as store:
            rows = []
            for name, n in store.datasets().items():
                eps = store.episodes(name)
                decisions = sum(len(store.decisions(e.id)) for e in eps)
                done = sum(1 for e in eps if e.completed)
                times = [e.exploration_time for e in eps if e.exploration_time is not None]
                mean_t = f"{sum(times) / len(times):.0f} s" if times else "-"
                rows.append((name, str(n), str(decisions), f"{done}/{n}" if times else "-", mean_t))
        print_table("datasets", ["dataset", "runs", "decisions", "completed", "mean time"], rows)
