"""The paper's offline DQN training (defects fixed) on synthetic records."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from explorl.core.errors import ConfigError, ExplorlError  # noqa: E402
from explorl.rl.paper import (  # noqa: E402
    PaperConfig,
    accuracy,
    baseline_accuracies,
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


def test_baselines_are_the_argmax_slot_and_the_nearest_centroid() -> None:
    runs = _runs(4, 20, 3)
    data = transitions_from_runs(runs)
    base = baseline_accuracies(data)
    assert base["slot 0"] == 1.0  # explorb-like records: the choice is the top-utility slot
    # nearest, recomputed from the rows: the kept row's nearest centroid (by the sorted order)
    hits = []
    for run in runs:
        for d in run:
            if len(d.candidates) < 2:
                continue
            order = sorted(range(len(d.candidates)), key=lambda i: -d.candidates[i].utility)[:10]
            dist = [np.hypot(d.candidates[i].x - d.x, d.candidates[i].y - d.y) for i in order]
            hits.append(order[int(np.argmin(dist))] == d.chosen)
    assert base["nearest"] == pytest.approx(np.mean(hits))
    assert 0.0 < base["nearest"] < 0.6
    raw = transitions_from_runs(runs, normalise=False)
    assert baseline_accuracies(raw, normalised=False) == pytest.approx(base)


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
    # flipped bytes without their checksum file are refused too, unless the user says to trust them
    sums = tmp_path / "m.pt.sha256"
    sums.unlink()
    with pytest.raises(ExplorlError, match="no checksum file"):
        load_model(path)
    sums.mkdir()  # a directory, or an empty file, where the checksum should be: one line, no traceback
    with pytest.raises(ExplorlError, match="checksum"):
        load_model(path)
    sums.rmdir()
    sums.write_text("")
    with pytest.raises(ExplorlError, match="checksum mismatch"):
        load_model(path)
    # a pickle payload with a valid checksum is refused by weights_only, never executed
    import hashlib
    import pickle

    evil = tmp_path / "evil.pt"
    evil.write_bytes(pickle.dumps(print))
    (tmp_path / "evil.pt.sha256").write_text(hashlib.sha256(evil.read_bytes()).hexdigest() + "  evil.pt\n")
    with pytest.raises(ExplorlError, match=r"not an explorl DQN model \(refused by weights_only"):
        load_model(evil)


def test_bad_config() -> None:
    with pytest.raises(ConfigError, match="algo"):
        PaperConfig(algo="sarsa")
    assert PaperConfig(algo="ddqn").replay == 1000 and PaperConfig(algo="dqn").replay == 10000
    with pytest.raises(ExplorlError, match="no training rows"):
        transitions_from_runs([[]])


def test_a_trained_model_selects_inside_an_episode(tmp_path) -> None:
    from explorl.cycle.registry import make_selector
    from explorl.sim.episode import EpisodeConfig, run_episode
    from tests.sim.test_episode import two_rooms

    data = transitions_from_runs(_runs(6, 20, 7))
    res = train_paper(data, PaperConfig(algo="dueling_ddqn", epochs=8))
    path = tmp_path / "m.pt"
    save_model(res, path)
    sel = make_selector(f"dqn:{path}")
    assert sel.name == "dqn:m.pt"
    out = run_episode(EpisodeConfig(world="two_rooms", budget_s=300.0), world=two_rooms(), selector=sel)
    assert out.metrics.selector == "dqn:m.pt"
    assert out.metrics.coverage_free > 0.8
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
    assert "held-out" in r.output and "accuracy" in r.output
    # the trivial picker stands beside the networks: on argmax records it scores 100 %
    assert "slot 0" in r.output and "100.0 %" in r.output and "imitate" in r.output
    for name in ("ddqn_2.pt", "ddqn_4.pt", "ddqn_4.pt.sha256", "loss_ddqn.png"):
        assert (out / name).stat().st_size > 50, name
    # the original's layout: model N on its own set w/N, scored on the other sets' runs
    with Store(ws / "explorl.db") as store:
        for n, seed in ((2, 20), (3, 30)):
            for k, run in enumerate(_runs(n, 15, seed)):
                store.add_episode(world="w", selector="explorb", seed=k, dataset=f"w/{n}", decisions=run)
    r = runner.invoke(
        app,
        ["train", "--dataset", "w", "--independent", "--sizes", "2,3", "--epochs", "2", "--algo", "dqn",
         "--out", str(tmp_path / "ind"), "-w", str(ws)],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "independent" in r.output and r.output.count("│ nearest") == 2  # baselines per set
    blob = torch.load(tmp_path / "ind" / "dqn_3.pt", weights_only=False)
    assert blob["dataset"] == "w/3" and blob["runs"] == 3
    r = runner.invoke(app, ["train", "--dataset", "w", "--independent", "-w", str(ws)])
    assert r.exit_code == 2 and "--sizes" in r.output
    r = runner.invoke(app, ["train", "--dataset", "nope/1", "-w", str(ws)])
    assert r.exit_code == 2 and "--dataset" in r.output
    r = runner.invoke(app, ["train", "--dataset", "w/6", "--sizes", "9", "-w", str(ws)])
    assert r.exit_code == 2 and "--sizes" in r.output


@pytest.mark.parametrize("algo", ["dqn", "ddqn", "dueling_dqn", "dueling_ddqn"])
def test_compiled_network_matches_torch_values_and_gradients(algo: str) -> None:
    from explorl.rl import fast
    from explorl.rl.networks import make_network

    torch.manual_seed(3)
    net = make_network(algo).double()
    layers, table, n_trunk, n_val = fast.layer_table(net)
    theta = fast.flatten(layers, table)
    assert len(theta) == sum(p.numel() for p in net.parameters())
    rng = np.random.default_rng(0)
    x, dq = rng.normal(size=36), rng.normal(size=10)
    w = int(table[:, :2].max())
    acts, outs, dbuf = (np.zeros((len(table) + 1, w)) for _ in range(3))
    q = np.zeros(10)
    fast.forward(theta, table, n_trunk, n_val, x, acts, outs, q)
    qt = net(torch.from_numpy(x)[None])[0]
    np.testing.assert_allclose(q, qt.detach().numpy(), rtol=1e-12, atol=1e-12)
    (qt * torch.from_numpy(dq)).sum().backward()
    grad = np.zeros_like(theta)
    fast.backward(theta, grad, table, n_trunk, n_val, acts, outs, dq, dbuf, np.zeros(w))
    ref = np.concatenate(
        [np.concatenate([m.weight.grad.numpy().ravel(), m.bias.grad.numpy()]) for m in layers]
    )
    np.testing.assert_allclose(grad, ref, rtol=1e-10, atol=1e-12)
    # a round trip through the flat vector restores the module
    theta2 = theta * 0.5
    fast.unflatten(theta2, layers, table)
    np.testing.assert_allclose(fast.flatten(layers, table), theta2)


@pytest.mark.parametrize("algo", ["dqn", "dueling_ddqn"])
def test_numba_and_torch_backends_train_the_same_way(algo: str) -> None:
    """Same draws, same algorithm: the per-epoch losses agree to float32 rounding."""
    data = transitions_from_runs(_runs(4, 15, 5))
    a = train_paper(data, PaperConfig(algo=algo, epochs=3, batch_size=2, backend="numba"))
    b = train_paper(data, PaperConfig(algo=algo, epochs=3, batch_size=2, backend="torch"))
    np.testing.assert_allclose(a.losses, b.losses, rtol=1e-4)
    x = torch.from_numpy(data.states)
    assert torch.allclose(a.net(x), b.net(x), rtol=1e-3, atol=1e-4)


def test_rows_without_utilities_are_not_imitated() -> None:
    """explorb's first decisions (no graph edge yet) go to the nearest candidate with no utility."""
    runs = _runs(2, 6, 4)
    d = runs[0][2]
    runs[0][2] = DecisionRow(
        d.t, d.x, d.y, d.yaw, tuple(CandidateRow(c.x, c.y, None) for c in d.candidates), 0
    )
    kept = sum(len(r.candidates) >= 2 for run in runs for r in run)
    assert len(transitions_from_runs(runs)) == kept - (len(d.candidates) >= 2)
