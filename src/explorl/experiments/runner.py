"""Experiment sets: every selector over sets of rounds on one world, stored and resumable.

Sets are nested, as the paper's set sizes are counts of runs: the set of N rounds is the episodes
with the first N seeds (first_seed .. first_seed + N - 1, or the first N of an explicit list), so
each episode runs once and counts in every set that holds it. Every episode goes to the SQLite store
(dataset ``experiment/<name>``) in one transaction, written by the driver as soon as the episode
finishes; a config already stored is not run again, so an interrupted experiment (Ctrl-C, a killed
worker, a crash) resumes where it stopped. A worker's exception is stored as a failed episode with
its traceback, and run again on the next resume.

A config's identity is its content: the sha256 of a map file (YAML and image) and of a model file
(``dqn:PATH``, ``learned:PATH``, the packaged ``learned``) enter its hash, so a replaced model or an
edited map at the same path is run again, not reported as stored. One experiment is written by one
process at a time (a lock per experiment in the workspace; a second one is refused with one line).
"""

from __future__ import annotations

import io
import os
import traceback
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from explorl.core.errors import ConfigError
from explorl.core.fileio import atomic_write_bytes, check_name, exclusive_lock
from explorl.core.reaper import start_reaper
from explorl.sim.episode import EpisodeConfig
from explorl.store.db import Store, config_hash


@dataclass(frozen=True)
class ExperimentSpec:
    name: str
    world: str = "aws_house"
    selectors: tuple[str, ...] = ("explorb", "nearest")
    rounds: tuple[int, ...] = (5, 10, 15, 20)
    first_seed: int = 0
    perfect_slam: bool = False
    budget_s: float | None = None
    seed_list: tuple[int, ...] = ()
    """explicit seeds of the rounds, in order (the set of N is the first N); empty: first_seed on"""
    start: tuple[float, float, float] | None = None
    """start pose (x, y, yaw) of every episode; None: the world's (a map file's default start)"""

    def __post_init__(self) -> None:
        if self.seed_list and len(self.seed_list) < max(self.rounds or (1,)):
            raise ConfigError(f"seeds: {len(self.seed_list)} seeds for a set of {max(self.rounds)} rounds")
        if len(set(self.seed_list)) != len(self.seed_list):
            raise ConfigError("seeds: repeated seed")
        check_name(self.name, "experiment name")
        if not self.selectors:
            raise ConfigError("selectors: give at least one")
        if not self.rounds or min(self.rounds) < 1:
            raise ConfigError(f"rounds: positive set sizes, got {self.rounds}")

    @property
    def dataset(self) -> str:
        return f"experiment/{self.name}"

    @property
    def seeds(self) -> list[int]:
        if self.seed_list:
            return list(self.seed_list[: max(self.rounds)])
        return list(range(self.first_seed, self.first_seed + max(self.rounds)))

    def set_seeds(self, n: int) -> list[int]:
        """The seeds of the set of ``n`` rounds (the first ``n``)."""
        return self.seeds[:n]

    def configs(self) -> list[EpisodeConfig]:
        base = EpisodeConfig(
            world=self.world, perfect_slam=self.perfect_slam, budget_s=self.budget_s, start=self.start
        )
        return [replace(base, selector=s, seed=k) for s in self.selectors for k in self.seeds]


def content_identity(cfg: EpisodeConfig) -> dict[str, str]:
    """sha256 of the files an episode's result depends on beyond its config: the map (a map_server
    YAML and its image) and the selector's model (empty for built-in worlds and selectors)."""
    import hashlib

    out: dict[str, str] = {}
    world = Path(cfg.world)
    if cfg.world.endswith((".yaml", ".yml")) and world.is_file():
        h = hashlib.sha256(world.read_bytes())
        try:
            import yaml

            image = (yaml.safe_load(world.read_text()) or {}).get("image")
            if isinstance(image, str) and (world.parent / image).is_file():
                h.update((world.parent / image).read_bytes())
        except Exception:  # an unreadable map fails in the episode with its own one-line error
            pass
        out["map_sha256"] = h.hexdigest()
    scheme, sep, arg = cfg.selector.partition(":")
    model: Path | None = Path(arg) if sep and arg and Path(arg).is_file() else None
    if model is None and not sep and scheme == "learned":
        from explorl.rl.learned import packaged_model_path

        model = packaged_model_path()
    if model is not None and model.is_file():
        out["model_sha256"] = hashlib.sha256(model.read_bytes()).hexdigest()
    return out


def stored_config(cfg: EpisodeConfig) -> dict[str, Any]:
    """The config as stored and hashed: its fields and, when there are any, its content hashes."""
    d = asdict(cfg)
    content = content_identity(cfg)
    if content:  # built-in worlds and selectors keep the hash they had before content identity
        d["content"] = content
    return d


class StoredConfigs:
    """The configs of a run as stored (:func:`stored_config`, content identity computed once each):
    which of them a store still lacks, and the stored form of a config a worker sends back."""

    def __init__(self, configs: list[EpisodeConfig]) -> None:
        self.configs = configs
        self._by_plain = {config_hash(asdict(c)): stored_config(c) for c in configs}

    def todo(self, done: set[str]) -> list[EpisodeConfig]:
        """The configs whose stored hash is not among ``done`` (a store's finished hashes)."""
        return [c for c in self.configs if config_hash(self._by_plain[config_hash(asdict(c))]) not in done]

    def stored(self, plain: dict[str, Any]) -> dict[str, Any]:
        """The stored form of ``asdict(config)`` (itself for a config not in this run)."""
        return self._by_plain.get(config_hash(plain), plain)


def run_task(cfg: EpisodeConfig) -> dict[str, Any]:
    """One episode in a worker: metrics, decision rows, map similarity and the map picture; an
    exception comes back as ``{"failed": True, "error": traceback}`` instead of breaking the pool."""
    try:
        from explorl.experiments.similarity import map_similarity
        from explorl.sim.episode import decision_rows, run_episode
        from explorl.viz.render import render_grid

        res = run_episode(cfg)
        m = res.metrics.to_dict(with_config=False)
        sim = map_similarity(res.grid, res.world.truth, res.world.spawn)
        m["similarity"] = asdict(sim)
        from explorl.slam.metrics import truth_on_grid
        from explorl.world.gridmap import GridMap

        buf = io.BytesIO()
        render_grid(res.grid, scale=2).image.save(buf, format="PNG")
        truth = truth_on_grid(res.world.truth, res.grid, res.world.spawn)
        ref_buf = io.BytesIO()
        render_grid(GridMap(truth, res.grid.resolution, res.grid.origin), scale=2).image.save(
            ref_buf, format="PNG"
        )
        annotated = io.BytesIO()
        annotated_map(res.grid, truth, res.est_trajectory).save(annotated, format="PNG")
        return {
            "failed": False,
            "metrics": m,
            "rows": decision_rows(res),
            "config": asdict(cfg),
            "png": buf.getvalue(),
            "reference_png": ref_buf.getvalue(),
            "annotated_png": annotated.getvalue(),
            "worker": {"pid": os.getpid(), "rss_mb": rss_mb()},
        }
    except Exception:
        return {"failed": True, "error": traceback.format_exc(), "config": asdict(cfg)}


def annotated_map(grid: Any, truth: np.ndarray, trajectory: np.ndarray) -> Any:
    """The finished map with the truth's walls as a blue outline and the estimated trajectory in
    green (the report's map grid; the plain map stays for the similarity measures)."""
    from explorl.viz.render import draw_path, render_grid

    canvas = render_grid(grid, scale=2)
    img = np.asarray(canvas.image).copy()
    occ, free = truth == 100, truth == 0
    near_free = np.zeros_like(free)  # occupied cells with a free 4-neighbour: the walls' faces
    near_free[1:] |= free[:-1]
    near_free[:-1] |= free[1:]
    near_free[:, 1:] |= free[:, :-1]
    near_free[:, :-1] |= free[:, 1:]
    wall = np.flipud(occ & near_free).repeat(2, axis=0).repeat(2, axis=1)
    img[wall] = (0.45 * img[wall] + 0.55 * np.array([40, 110, 230])).astype(np.uint8)
    from PIL import Image, ImageDraw

    canvas.image = Image.fromarray(img)
    canvas.draw = ImageDraw.Draw(canvas.image)
    if len(trajectory):
        draw_path(canvas, np.asarray(trajectory)[:, :2], color=(20, 160, 60), width=1)
    return canvas.image


def rss_mb() -> float:
    """This process's resident set size [MB] (Linux /proc; NaN elsewhere)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


@dataclass
class RunSummary:
    total: int
    already_done: int
    ran: int
    failed: int


def run_experiment(
    spec: ExperimentSpec,
    store: Store,
    artifacts: str | Path,
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    on_done: Callable[[dict[str, Any]], None] | None = None,
    task: Callable[[EpisodeConfig], dict[str, Any]] = run_task,
) -> RunSummary:
    """Run what the store does not hold yet; returns counts (``already_done`` were skipped)."""
    if backend not in ("local", "ray"):
        raise ConfigError(f"--backend: {backend!r} is not 'local' or 'ray'")
    artifacts = Path(artifacts)
    with exclusive_lock(artifacts.parent / ".locks" / f"{spec.name}.lock", f"experiment {spec.name!r}"):
        return _run_locked(spec, store, artifacts, workers, backend, address, on_done, task)


def _run_locked(
    spec: ExperimentSpec,
    store: Store,
    artifacts: Path,
    workers: int | None,
    backend: str,
    address: str | None,
    on_done: Callable[[dict[str, Any]], None] | None,
    task: Callable[[EpisodeConfig], dict[str, Any]],
) -> RunSummary:
    configs = spec.configs()
    store.delete_failed(spec.dataset)
    stored = StoredConfigs(configs)
    todo = stored.todo(store.finished_hashes(spec.dataset))
    summary = RunSummary(len(configs), len(configs) - len(todo), 0, 0)

    def write(result: dict[str, Any]) -> None:
        cfg = stored.stored(result["config"])
        if result["failed"]:
            store.add_episode(
                world=cfg["world"], selector=cfg["selector"], seed=cfg["seed"], dataset=spec.dataset,
                decisions=[], config=cfg, metrics={"failed": True, "error": result["error"]},
            )  # fmt: skip
            summary.failed += 1
        else:
            m = result["metrics"]
            atomic_write_bytes(
                artifacts / "maps" / f"{_safe(cfg['selector'])}_{cfg['seed']}.png", result["png"]
            )
            if "annotated_png" in result:  # the report's picture: trajectory and the truth's walls
                atomic_write_bytes(
                    artifacts / "maps" / f"{_safe(cfg['selector'])}_{cfg['seed']}_annotated.png",
                    result["annotated_png"],
                )
            if not (artifacts / "reference.png").exists():  # the truth on the map grid, for similarity
                atomic_write_bytes(artifacts / "reference.png", result["reference_png"])
            store.add_episode(
                world=m["world"], selector=m["selector"], seed=m["seed"], dataset=spec.dataset,
                decisions=result["rows"], config=cfg, metrics=m,
            )  # fmt: skip
            summary.ran += 1
        if on_done is not None:
            on_done(result)

    if not todo:
        return summary
    if backend == "ray":
        _run_ray(todo, workers, address, write, task)
    else:
        _run_local(todo, workers, write, task)
    return summary


def _safe(s: str) -> str:
    return "".join(
        ch if ch.isalnum() or ch in "._-" else "_"
        for ch in (s[4:].rsplit("/", 1)[-1] if s.startswith("dqn:") else s)
    )


def _run_local(
    todo: list[EpisodeConfig], workers: int | None, write: Callable[[dict[str, Any]], None], task: Callable
) -> None:
    import multiprocessing as mp

    from explorl.core.threads import single_threaded_workers, stop_workers

    workers = workers or os.cpu_count() or 1
    pending = list(todo)
    with single_threaded_workers():
        while pending:
            with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
                try:
                    _drain(pool, pending, workers, write, task)
                except BaseException:
                    stop_workers(pool)
                    raise


def _drain(
    pool: ProcessPoolExecutor,
    pending: list[EpisodeConfig],
    workers: int,
    write: Callable[[dict[str, Any]], None],
    task: Callable,
) -> None:
    """Keep ``2 x workers`` episodes in flight until ``pending`` is empty or the pool breaks."""
    futs: dict[Future, EpisodeConfig] = {}
    while pending and len(futs) < 2 * workers:
        c = pending.pop(0)
        futs[pool.submit(task, c)] = c
    broken = False
    while futs:
        finished, _ = wait(futs, return_when=FIRST_COMPLETED)
        for f in finished:
            c = futs.pop(f)
            try:
                write(f.result())
            except BrokenProcessPool:
                broken = True
                write({"failed": True, "error": "worker process died", "config": asdict(c)})
            except Exception as exc:  # raised by the task itself, outside run_task's guard
                tb = "".join(traceback.format_exception(exc))
                write({"failed": True, "error": tb, "config": asdict(c)})
            if not broken and pending:
                c2 = pending.pop(0)
                futs[pool.submit(task, c2)] = c2
        if broken:
            for c in futs.values():
                write({"failed": True, "error": "worker process died", "config": asdict(c)})
            futs.clear()


def _run_ray(
    todo: list[EpisodeConfig],
    workers: int | None,
    address: str | None,
    write: Callable[[dict[str, Any]], None],
    task: Callable,
) -> None:
    try:
        import ray
    except ImportError:
        raise ConfigError("--backend ray: ray is not installed (pip install 'explorl[ray]')") from None
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    started = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, include_dashboard=False)
        else:
            ray.init(
                num_cpus=workers or os.cpu_count() or 1,
                _node_ip_address="127.0.0.1",
                include_dashboard=False,
                object_store_memory=200 * 1024 * 1024,
            )
        started = True
    # a SIGKILLed driver would leave the local instance's agents behind: a watchdog removes them
    reaper = start_reaper() if started and not address else None
    try:
        remote = ray.remote(num_cpus=1)(task)
        refs = {remote.remote(c): c for c in todo}
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for r in ready:
                c = refs.pop(r)
                try:
                    write(ray.get(r))
                except Exception as exc:  # the task's process died (ray raises on get)
                    write({"failed": True, "error": f"{type(exc).__name__}: {exc}", "config": asdict(c)})
    finally:
        if started:
            ray.shutdown()
        if reaper is not None:
            reaper.terminate()
            reaper.wait(5)
