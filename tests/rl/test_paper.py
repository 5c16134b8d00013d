"""The paper's offline DQN training (defects fixed) on synthetic records."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from explorl.core.errors import ConfigError, ExplorlError  # noqa: E402
from explorl.rl.paper import (  # noqa: E402
    PaperConfig,
    accuracy,
    load_model,
    save_model,
    train_paper,
    transitions_from_runs,
)
from explorl.store import CandidateRow, DecisionRow  # noqa: E402


def _runs(n_runs: int, n_rows: int, seed: int) -> list[list[DecisionRow]]:
    """Records whose choice is always the highest-utility candidate (what explorb records)."""
    rng = np.random.default_rng(seed)
    runs = []
    for _ in range(n_runs):
        run = []
        for k in range(n_rows):
            m = int(rng.integers(1, 11))
            us = rng.uniform(1e3, 2e4, m)
            cands = tuple(
                CandidateRow(float(x), float(y), float(u))
                for x, y, u in zip(*rng.uniform(-5, 5, (2, m)), us, strict=True)
            )
            run.append(DecisionRow(float(k), *map(float, rng.uniform(-3, 3, 3)), cands, int(np.argmax(us))))
        runs.append(run)
    return runs


def test_transitions_stay_inside_runs_and_skip_single_candidate_rows() -> None:
    runs = _runs(3, 12, 0)
    data = transitions_from_runs(runs)
    kept = [sum(len(d.candidates) >= 2 for d in r) for r in runs]
    assert len(data) == sum(kept)
    assert int(data.done.sum()) == 3  # one terminal row per run
    assert np.all(data.best == 0)  # the recorded choice is the top of the sorted list
    ends = np.cumsum(kept) - 1
    assert np.all(data.done[ends])
    np.testing.assert_array_equal(data.next_states[0], data.states[1])


@pytest.mark.parametrize("algo", ["dqn", "ddqn", "dueling_dqn", "dueling_ddqn"])
def test_each_variant_learns_to_pick_the_recorded_best_on_unseen_runs(algo: str) -> None:
    train = transitions_from_runs(_runs(8, 20, 1))
    test = transitions_from_runs(_runs(4, 20, 2))
    before = accuracy(train_paper(train, PaperConfig(algo=algo, epochs=1, eps_start=1.0)).net, test)
    res = train_paper(train, PaperConfig(algo=algo, epochs=12))
    after = accuracy(res.net, test)
    assert after >= 0.9, (algo, before, after)
    assert res.losses[-1] < res.losses[0]
    assert len(res.losses) == 12 and res.epsilons[-1] == pytest.approx(0.1)


def test_same_seed_same_model() -> None:
    data = transitions_from_runs(_runs(2, 10, 3))
    a = train_paper(data, PaperConfig(algo="dqn", epochs=2, seed=5))
    b = train_paper(data, PaperConfig(algo="dqn", epochs=2, seed=5))
    assert a.losses == b.losses
    for pa, pb in zip(a.net.parameters(), b.net.parameters(), strict=True):
        assert torch.equal(pa, pb)


def test_save_and_load_with_checksum(tmp_path) -> None:
    data = transitions_from_runs(_runs(2, 10, 4))
    res = train_paper(data, PaperConfig(algo="dueling_ddqn", epochs=1))
    path = tmp_path / "m.pt"
    digest = save_model(res, path)
    assert (tmp_path / "m.pt.sha256").read_text().startswith(digest)
    net, cfg = load_model(path)
    assert cfg.algo == "dueling_ddqn"
    x = torch.from_numpy(data.states)
    assert torch.allclose(net(x), res.net(x))
    path.write_bytes(path.read_bytes()[:-1] + b"x")
    with pytest.raises(ExplorlError, match="checksum mismatch"):
        load_model(path)


def test_bad_config() -> None:
    with pytest.raises(ConfigError, match="algo"):
        PaperConfig(algo="sarsa")
    assert PaperConfig(algo="ddqn").replay == 1000 and PaperConfig(algo="dqn").replay == 10000
    with pytest.raises(ExplorlError, match="no training rows"):
        transitions_from_runs([[]])


def test_a_trained_model_selects_inside_an_episode(tmp_path) -> None:
    from explorl.decision import make_selector
    from explorl.sim.episode import EpisodeConfig, run_episode
    from tests.sim.test_episode import two_rooms

    data = transitions_from_runs(_runs(6, 20, 7))
    res = train_paper(data, PaperConfig(algo="dueling_ddqn", epochs=8))
    path = tmp_path / "m.pt"
    save_model(res, path)
    sel = make_selector(f"dqn:{path}")
    assert sel.name == "dqn:m.pt"
    out = run_episode(EpisodeConfig(world="two_rooms", budget_s=300.0), world=two_rooms(), selector=sel)
    assert out.metrics["selector"] == "dqn:m.pt"
    assert out.metrics["coverage"] > 0.8
    with pytest.raises(ExplorlError, match="cannot read"):
        make_selector(f"dqn:{tmp_path / 'missing.pt'}")


def test_train_command_saves_models_and_a_loss_plot(tmp_path) -> None:
    from typer.testing import CliRunner

    from explorl.cli.main import app
    from explorl.store import Store

    ws = tmp_path / "ws"
    with Store(ws / "explorl.db") as store:
        for k, run in enumerate(_runs(6, 15, 9)):
            store.add_episode(world="w", selector="explorb", seed=k, dataset="w/6", decisions=run)
    runner = CliRunner()
    out = tmp_path / "models"
    r = runner.invoke(
        app,
        [
            "train",
            "--dataset",
            "w/6",
            "--algo",
            "ddqn",
            "--sizes",
            "2,4",
            "--epochs",
            "3",
            "--out",
            str(out),
            "-w",
            str(ws),
        ],
    )
    assert r.exit_code == 0, r.output
    assert "held-out accuracy" in r.output
    for name in ("ddqn_2.pt", "ddqn_4.pt", "ddqn_4.pt.sha256", "loss_ddqn.png"):
        assert (out / name).stat().st_size > 50, name
    r = runner.invoke(app, ["train", "--dataset", "nope/1", "-w", str(ws)])
    assert r.exit_code == 2 and "--dataset" in r.output
    r = runner.invoke(app, ["train", "--dataset", "w/6", "--sizes", "9", "-w", str(ws)])
    assert r.exit_code == 2 and "--sizes" in r.output
