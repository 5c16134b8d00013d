"""Experiment sets: resume after a kill, failures recorded, the Ray backend, the report, similarity."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from explorl.core.types import CellState, Pose2
from explorl.experiments.report import write_report
from explorl.experiments.runner import ExperimentSpec, run_experiment, run_task
from explorl.experiments.similarity import map_similarity, ssim
from explorl.sim.episode import EpisodeConfig
from explorl.store.db import Store
from explorl.world.gridmap import GridMap
from explorl.world.map_io import save_map

from ..worlds import two_rooms

EXPLORL = str(Path(sys.executable).with_name("explorl"))


@pytest.fixture(scope="module")
def rooms_map(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("rooms")
    save_map(two_rooms().truth, folder / "map.yaml")
    return folder / "map.yaml"


def _experiment(world: Path, ws: Path, selectors: str, rounds: str, name: str, workers: int) -> list[str]:
    """The command line of a small perfect-SLAM experiment on ``world`` (300 s budget)."""
    return [
        EXPLORL, "experiment", "--world", str(world), "--selectors", selectors, "--rounds", rounds,
        "--perfect-slam", "--budget", "300", "--workers", str(workers), "--name", name, "-w", str(ws),
    ]  # fmt: skip


def fail_on_seed_1(cfg: EpisodeConfig) -> dict:
    """A task whose worker raises for seed 1 (top level: the process pool pickles it)."""
    if cfg.seed == 1:
        raise RuntimeError("boom in the worker")
    return run_task(cfg)


def test_a_worker_exception_is_a_failed_episode_and_is_rerun_on_resume(
    tmp_path: Path, rooms_map: Path
) -> None:
    spec = ExperimentSpec("fail", str(rooms_map), ("nearest",), (2,), perfect_slam=True, budget_s=300.0)
    with Store(tmp_path / "db.sqlite") as store:
        s = run_experiment(spec, store, tmp_path / "art", workers=2, task=fail_on_seed_1)
        assert (s.total, s.ran, s.failed) == (2, 1, 1)
        eps = store.episodes(spec.dataset)
        failed = [e for e in eps if e.metrics.get("failed")]
        assert len(failed) == 1 and failed[0].seed == 1
        assert "RuntimeError: boom in the worker" in failed[0].metrics["error"]
        assert (tmp_path / "art" / "maps" / "nearest_0.png").exists()
        # the report lists it; the resume runs only the failed one, with the working task
        elsewhere = tmp_path / "other" / "loss.png"
        elsewhere.parent.mkdir()
        elsewhere.write_bytes((tmp_path / "art" / "maps" / "nearest_0.png").read_bytes())
        md, html, _ = write_report(spec, eps, tmp_path / "art", extra_figures=[("a loss", elsewhere)])
        assert "boom in the worker" in md.read_text()
        assert "![a loss](loss.png)" in md.read_text() and (tmp_path / "art" / "loss.png").exists()
        n_figs = md.read_text().count("![")
        assert html.read_text().count("data:image/png;base64,") == n_figs >= 4
        s2 = run_experiment(spec, store, tmp_path / "art", workers=1)
        assert (s2.already_done, s2.ran, s2.failed) == (1, 1, 0)
        eps = store.episodes(spec.dataset)
        assert len(eps) == 2 and not any(e.metrics.get("failed") for e in eps)


def test_killed_experiment_resumes_without_repeating_work(tmp_path: Path, rooms_map: Path) -> None:
    ws = tmp_path / "ws"
    cmd = _experiment(rooms_map, ws, "nearest,random", "1,3", "k", workers=1)
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    db = ws / "explorl.db"
    deadline = time.time() + 120
    n = 0
    while time.time() < deadline and p.poll() is None:
        if db.exists():
            try:
                with sqlite3.connect(db) as c:
                    n = c.execute("SELECT COUNT(*) FROM episodes").fetchone()[0]
            except sqlite3.OperationalError:
                n = 0
            if n >= 2:
                break
        time.sleep(0.2)
    os.killpg(p.pid, signal.SIGKILL)  # the driver and its workers, mid-experiment
    p.wait(10)
    assert 2 <= n < 6, n
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=True).stdout
    with sqlite3.connect(db) as c:
        rows = c.execute("SELECT config_hash FROM episodes").fetchall()
    assert len(rows) == 6 == len(set(rows))  # every config once, none repeated
    done_before = int(out.split("already in the store")[0].rsplit(",", 1)[1])
    assert done_before >= n
    assert f"{6 - done_before} run now" in out
    report = ws / "experiments" / "k" / "report.html"
    assert "data:image/png;base64," in report.read_text()


def test_ray_backend_runs_the_same_experiment(tmp_path: Path, rooms_map: Path) -> None:
    pytest.importorskip("ray")
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    spec = ExperimentSpec("ray", str(rooms_map), ("nearest",), (2,), perfect_slam=True, budget_s=300.0)
    with Store(tmp_path / "db.sqlite") as store:
        s = run_experiment(spec, store, tmp_path / "art", workers=2, backend="ray")
        assert (s.ran, s.failed) == (2, 0)
        ray_times = sorted((e.seed, e.exploration_time) for e in store.episodes(spec.dataset))
    local = replace(spec, name="local")
    with Store(tmp_path / "db2.sqlite") as store:
        run_experiment(local, store, tmp_path / "art2", workers=1)
        local_times = sorted((e.seed, e.exploration_time) for e in store.episodes(local.dataset))
    assert ray_times == local_times  # same seeds, same results, whichever backend ran them


def test_map_similarity_measures() -> None:
    rng = np.random.default_rng(0)
    a = rng.random((40, 50))
    assert ssim(a, a) == pytest.approx(1.0)
    assert ssim(a, 1 - a) < 0.2
    world = two_rooms()
    truth = world.truth
    # a perfect map in the map frame = the truth resampled, with the world spawn at the origin
    est = GridMap(
        truth.data.copy(),
        truth.resolution,
        (truth.origin[0] - world.spawn.x, truth.origin[1] - world.spawn.y, 0.0),
    )
    full = map_similarity(est, truth, world.spawn)
    assert full.free_iou == pytest.approx(1.0) and full.free_f1 == pytest.approx(1.0) and full.ssim > 0.99
    half = est.copy()
    half.data[:, half.width // 2 :] = CellState.UNKNOWN
    part = map_similarity(half, truth, Pose2(world.spawn.x, world.spawn.y, 0.0))
    assert 0.3 < part.free_f1 < 0.9 and part.free_iou < full.free_iou and part.ssim < full.ssim


def test_bench_experiment_reports_scaling_and_memory(tmp_path: Path, rooms_map: Path) -> None:
    import json

    out = tmp_path / "fig.json"
    subprocess.run(
        [EXPLORL, "bench", "experiment", "--world", str(rooms_map), "--rounds", "1", "--long-run", "3",
         "--json", str(out)],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    fig = json.loads(out.read_text())
    assert fig["workers_1"]["wall_s"] > 0 and fig["workers_2"]["episodes_per_hour_per_core"] > 0
    drv, wrk = fig["memory"]["driver_rss_mb"], fig["memory"]["worker_rss_mb"]
    assert 10 < drv[0] <= drv[1] and 10 < wrk[0] <= wrk[1]


def test_sets_are_nested_over_the_first_seeds() -> None:
    from explorl.core.errors import ConfigError

    spec = ExperimentSpec("s", "aws_house", ("nearest", "random"), (2, 3), seed_list=(5, 3, 9))
    assert spec.seeds == [5, 3, 9] and spec.set_seeds(2) == [5, 3]
    assert [(c.selector, c.seed) for c in spec.configs()][:3] == [
        ("nearest", 5),
        ("nearest", 3),
        ("nearest", 9),
    ]
    assert len(spec.configs()) == 6
    assert ExperimentSpec("d", rounds=(5, 10), first_seed=7).set_seeds(5) == [7, 8, 9, 10, 11]
    with pytest.raises(ConfigError, match="2 seeds for a set of 3"):
        ExperimentSpec("s", rounds=(3,), seed_list=(1, 2))


def test_two_experiments_on_one_workspace_store_every_config_once(tmp_path: Path, rooms_map: Path) -> None:
    ws = tmp_path / "ws"
    cmd = _experiment(rooms_map, ws, "nearest", "3", "twice", workers=1)
    procs = [
        subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True) for _ in (1, 2)
    ]
    outs = [p.communicate(timeout=300)[0] for p in procs]
    codes = sorted(p.returncode for p in procs)
    with sqlite3.connect(ws / "explorl.db") as c:
        rows = c.execute("SELECT config_hash FROM episodes").fetchall()
    assert len(rows) == 3 == len(set(rows)), outs  # every config once
    # both finished, or the second writer was refused with one line and exit 2
    assert codes == [0, 0] or (codes == [0, 2] and any("being written by another" in o for o in outs)), outs


def test_a_replaced_model_or_an_edited_map_is_run_again(tmp_path: Path, rooms_map: Path) -> None:
    from explorl.rl.learned import LinearModel

    folder = tmp_path / "map"
    folder.mkdir()
    for f in rooms_map.parent.iterdir():
        (folder / f.name).write_bytes(f.read_bytes())
    model = tmp_path / "m.json"
    LinearModel({"size": 0.2}).save(model)
    spec = ExperimentSpec(
        "content", str(folder / "map.yaml"), (f"learned:{model}",), (1,), perfect_slam=True, budget_s=200.0
    )
    with Store(tmp_path / "db.sqlite") as store:
        assert run_experiment(spec, store, tmp_path / "art", workers=1).ran == 1
        assert run_experiment(spec, store, tmp_path / "art", workers=1).already_done == 1
        LinearModel({"size": 0.4}).save(model)  # new weights at the same path
        assert run_experiment(spec, store, tmp_path / "art", workers=1).ran == 1
        image = next(p for p in folder.iterdir() if p.suffix in (".pgm", ".png"))
        data = bytearray(image.read_bytes())
        data[-1] = 0 if data[-1] else 254  # one cell of the map edited
        image.write_bytes(bytes(data))
        assert run_experiment(spec, store, tmp_path / "art", workers=1).ran == 1
        eps = store.episodes(spec.dataset)
        assert len(eps) == 3 and len({e.config_hash for e in eps}) == 3
        assert {e.metrics.get("failed", False) for e in eps} == {False}


def _children(pid: int) -> list[int]:
    out = []
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            fields = dict(line.split(":\t", 1) for line in status.read_text().splitlines() if ":\t" in line)
        except OSError:
            continue
        if fields.get("PPid", "").strip() == str(pid):
            out.append(int(status.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/status").read_text().split("State:")[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc")
def test_sigterm_stops_the_driver_and_its_workers(tmp_path: Path, rooms_map: Path) -> None:
    ws = tmp_path / "ws"
    cmd = _experiment(rooms_map, ws, "nearest,random", "6", "t", workers=2)
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    db = ws / "explorl.db"
    deadline = time.time() + 120
    workers: list[int] = []
    while time.time() < deadline and p.poll() is None:
        workers = _children(p.pid)
        if db.exists() and len(workers) >= 2:
            try:
                with sqlite3.connect(db) as c:
                    if c.execute("SELECT COUNT(*) FROM episodes").fetchone()[0] >= 1:
                        break
            except sqlite3.OperationalError:
                pass
        time.sleep(0.2)
    assert p.poll() is None and workers, "the experiment ended before it could be stopped"
    p.send_signal(signal.SIGTERM)  # the driver alone, as a service manager would
    err = p.communicate(timeout=60)[1]
    assert p.returncode == 130 and "interrupted" in err, err
    time.sleep(0.5)
    assert not [w for w in workers if _alive(w)], "a worker outlived the command"
    with sqlite3.connect(db) as c:
        rows = c.execute("SELECT config_hash FROM episodes").fetchall()
    assert 1 <= len(rows) == len(set(rows)) < 12


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc")
def test_a_sigkilled_ray_driver_leaves_no_ray_process_behind(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    from explorl.core.reaper import descendants

    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    cmd = [EXPLORL, "experiment", "--world", "aws_house", "--selectors", "nearest", "--rounds", "8"]
    cmd += ["--backend", "ray", "--workers", "2", "--name", "raykill", "-w", str(tmp_path / "ws")]
    p = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True
    )
    deadline = time.time() + 120
    seen: dict[int, int] = {}
    while time.time() < deadline and p.poll() is None:
        seen.update(descendants(p.pid))
        agents = [q for q in seen if "Agent" in _cmdline(q)]
        if len(agents) >= 1 and any("run_task" in _cmdline(q) for q in seen):
            break
        time.sleep(0.5)
    assert p.poll() is None and seen, "the Ray experiment ended before it could be killed"
    time.sleep(1.0)
    seen.update(descendants(p.pid))
    os.kill(p.pid, signal.SIGKILL)  # the driver alone: Ray's agents lose their parent
    p.wait(10)
    deadline = time.time() + 30
    while time.time() < deadline and [q for q in seen if _alive(q) and q != p.pid]:
        time.sleep(0.5)
    left = [(q, _cmdline(q)) for q in seen if _alive(q)]
    assert not left, f"processes outlived the killed driver: {left}"


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""
