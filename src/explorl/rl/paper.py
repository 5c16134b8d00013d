"""The paper's formulation: offline DQN-family training on recorded decisions (reference section 6).

State: 36 floats (:mod:`explorl.rl.encoding`); 10 actions (the sorted candidates); reward 1 when the
pick equals the recorded best centroid, 0 otherwise, -penalty for a padding slot. This is imitation
of the recorded choice: with the state sorted by utility, a correct learner converges to "pick sorted
index 0" when the records come from ``explorb``.

Defaults are the original's (gamma 0.9, epsilon 1 -> 0.1 with a multiplicative 0.01 decay per step,
100 epochs, target copy every 10 epochs, replay 10,000 (DQN, Dueling DQN) or 1,000 (the double
variants), batch size 1, penalty 10, Adam 1e-3, MSE), except that the learning rate decays linearly
to zero over the run (``lr_end_fraction=1`` keeps it constant). The original's training defects are fixed:
weights are not reloaded before every step, the reward depends on the chosen action and its own row,
batches are shaped (B, 36), epsilon decays step by step (the original dropped it to 0.1 after one
step), transitions never cross run boundaries, terminal
transitions do not bootstrap, and inputs are normalised (``normalise=False`` for the raw encoding).
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from explorl.core.errors import ConfigError, ExplorlError
from explorl.core.fileio import read_verified, write_with_checksum
from explorl.rl.encoding import SLOTS, STATE_DIM, encode
from explorl.rl.networks import ALGOS, make_network, masked_argmax, td_targets
from explorl.store.db import DecisionRow


@dataclass(frozen=True)
class PaperConfig:
    algo: str = "dueling_ddqn"
    gamma: float = 0.9
    eps_start: float = 1.0
    eps_min: float = 0.1
    eps_decay: float = 0.01
    """epsilon <- max(eps_min, epsilon * (1 - eps_decay)) after every step (``eps_per="step"``) or every
    epoch (``eps_per="epoch"``)"""
    eps_per: str = "step"
    epochs: int = 100
    target_every: int = 10
    """epochs between target-network copies"""
    replay_size: int | None = None
    """None: 10,000 for dqn / dueling_dqn, 1,000 for ddqn / dueling_ddqn (the original's)"""
    batch_size: int = 1
    penalty: float = 10.0
    lr: float = 1e-3
    lr_end_fraction: float = 0.0
    """the learning rate falls linearly to ``lr * lr_end_fraction`` by the last step (a departure:
    with a constant rate and batch 1 the final network is one noisy step from the last; 1 is the
    original's constant rate)"""
    normalise: bool = True
    seed: int = 0
    backend: str = "numba"
    """'numba' (:mod:`explorl.rl.fast`, one compiled call per epoch) or 'torch' (the reference loop)"""

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ConfigError(f"PaperConfig.algo: unknown {self.algo!r}; choose from {', '.join(ALGOS)}")
        if self.eps_per not in ("step", "epoch"):
            raise ConfigError("PaperConfig.eps_per: must be 'step' or 'epoch'")
        if self.backend not in ("numba", "torch"):
            raise ConfigError(f"PaperConfig.backend: {self.backend!r} is not 'numba' or 'torch'")
        if self.epochs < 1 or self.batch_size < 1 or self.target_every < 1:
            raise ConfigError("PaperConfig: epochs, batch_size and target_every must be >= 1")

    @property
    def double(self) -> bool:
        return self.algo in ("ddqn", "dueling_ddqn")

    @property
    def replay(self) -> int:
        if self.replay_size is not None:
            return self.replay_size
        return 1000 if self.double else 10000


@dataclass
class Transitions:
    states: np.ndarray
    masks: np.ndarray
    best: np.ndarray
    """the recorded choice, as an index into the sorted candidates"""
    next_states: np.ndarray
    next_masks: np.ndarray
    done: np.ndarray

    def __len__(self) -> int:
        return len(self.best)


def transitions_from_runs(runs: list[list[DecisionRow]], normalise: bool = True) -> Transitions:
    """Rows with >= 2 candidates, a recorded choice and a utility for every candidate; the next kept
    row of the same run is the next state."""
    s, m, b, ns, nm, dn = [], [], [], [], [], []
    for run in runs:
        rows = []
        for d in run:
            if len(d.candidates) < 2 or d.chosen is None:
                continue
            if any(c.utility is None or not np.isfinite(c.utility) for c in d.candidates):
                continue  # no utility to imitate (explorb's first decisions, before the graph has an edge)
            state, mask, order = encode(d, normalise)
            if d.chosen not in order:
                continue
            rows.append((state, mask, order.index(d.chosen)))
        for k, (state, mask, best) in enumerate(rows):
            last = k == len(rows) - 1
            s.append(state)
            m.append(mask)
            b.append(best)
            ns.append(np.zeros(STATE_DIM, np.float32) if last else rows[k + 1][0])
            nm.append(np.ones(SLOTS, bool) if last else rows[k + 1][1])
            dn.append(last)
    if not s:
        raise ExplorlError("no training rows: the runs hold no decision with at least two candidates")
    return Transitions(
        np.array(s, np.float32),
        np.array(m, bool),
        np.array(b, np.int64),
        np.array(ns, np.float32),
        np.array(nm, bool),
        np.array(dn, bool),
    )


@dataclass
class TrainResult:
    config: PaperConfig
    net: nn.Module
    losses: list[float]
    """mean MSE loss per epoch"""
    seconds: float
    rows: int
    epsilons: list[float] = field(default_factory=list)


def train_paper(
    data: Transitions, config: PaperConfig | None = None, on_epoch: Callable[[int, float], None] | None = None
) -> TrainResult:
    cfg = config or PaperConfig()
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    online = make_network(cfg.algo)
    if cfg.backend == "numba":
        return _train_numba(data, cfg, online, rng, on_epoch)
    target = copy.deepcopy(online)
    opt = torch.optim.Adam(online.parameters(), lr=cfg.lr)
    st = torch.from_numpy(data.states)
    mk = torch.from_numpy(data.masks)
    nst = torch.from_numpy(data.next_states)
    nmk = torch.from_numpy(data.next_masks)
    done = torch.from_numpy(data.done.astype(np.float32))
    cap = cfg.replay
    r_idx = np.zeros(cap, np.int64)
    r_act = np.zeros(cap, np.int64)
    r_rew = np.zeros(cap, np.float32)
    n_rep = 0
    head = 0
    eps = cfg.eps_start
    losses: list[float] = []
    epsilons: list[float] = []
    t0 = time.perf_counter()
    loss_fn = nn.MSELoss()
    n = len(data)
    for epoch in range(cfg.epochs):
        total = 0.0
        # the same draws, in the same order, as the numba backend
        u_eps = rng.random(n)
        a_rand = rng.integers(SLOTS, size=n)  # exploration over every slot, as the original
        u_pick = rng.random((n, cfg.batch_size))
        for i in range(n):
            if u_eps[i] < eps:
                a = int(a_rand[i])
            else:
                with torch.no_grad():
                    a = int(masked_argmax(online(st[i : i + 1]), mk[i : i + 1])[0])
            r = -cfg.penalty if not data.masks[i, a] else (1.0 if a == data.best[i] else 0.0)
            r_idx[head], r_act[head], r_rew[head] = i, a, r
            head = (head + 1) % cap
            n_rep = min(n_rep + 1, cap)
            pick = np.minimum((u_pick[i] * n_rep).astype(np.int64), n_rep - 1)
            bi = torch.from_numpy(r_idx[pick])
            ba = torch.from_numpy(r_act[pick])
            br = torch.from_numpy(r_rew[pick])
            y = td_targets(online, target, nst[bi], nmk[bi], br, done[bi], cfg.gamma, cfg.double)
            q = online(st[bi]).gather(1, ba[:, None])[:, 0]
            loss = loss_fn(q, y)
            opt.zero_grad()
            loss.backward()
            frac = min(1.0, (epoch * n + i) / (cfg.epochs * n))
            for group in opt.param_groups:
                group["lr"] = cfg.lr * (1.0 + frac * (cfg.lr_end_fraction - 1.0))
            opt.step()
            total += float(loss.detach())
            if cfg.eps_per == "step":
                eps = max(cfg.eps_min, eps * (1.0 - cfg.eps_decay))
        losses.append(total / len(data))
        epsilons.append(eps)
        if cfg.eps_per == "epoch":
            eps = max(cfg.eps_min, eps * (1.0 - cfg.eps_decay))
        if (epoch + 1) % cfg.target_every == 0:
            target.load_state_dict(online.state_dict())
        if on_epoch is not None:
            on_epoch(epoch, losses[-1])
    return TrainResult(cfg, online, losses, time.perf_counter() - t0, len(data), epsilons)


def _train_numba(
    data: Transitions,
    cfg: PaperConfig,
    online: nn.Module,
    rng: np.random.Generator,
    on_epoch: Callable[[int, float], None] | None,
) -> TrainResult:
    from explorl.rl import fast

    layers, table, n_trunk, n_val = fast.layer_table(online)
    theta = fast.flatten(layers, table)
    theta_t = theta.copy()
    m = np.zeros_like(theta)
    v = np.zeros_like(theta)
    cap = cfg.replay
    r_idx = np.zeros(cap, np.int64)
    r_act = np.zeros(cap, np.int64)
    r_rew = np.zeros(cap, np.float64)
    rep_state = np.zeros(2, np.int64)
    states = data.states.astype(np.float64)
    next_states = data.next_states.astype(np.float64)
    n = len(data)
    eps = cfg.eps_start
    adam_t = 0
    losses: list[float] = []
    epsilons: list[float] = []
    t0 = time.perf_counter()
    for epoch in range(cfg.epochs):
        u_eps = rng.random(n)
        a_rand = rng.integers(SLOTS, size=n)
        u_pick = rng.random((n, cfg.batch_size))
        total, eps, adam_t = fast.train_epoch(
            theta, theta_t, m, v, adam_t, table, n_trunk, n_val,
            states, data.masks, data.best, next_states, data.next_masks, data.done,
            r_idx, r_act, r_rew, rep_state, u_eps, a_rand, u_pick,
            eps, cfg.eps_decay, cfg.eps_min, cfg.eps_per == "step", cfg.gamma, cfg.double,
            cfg.penalty, cfg.lr, cfg.lr * cfg.lr_end_fraction, cfg.epochs * n,
        )  # fmt: skip
        losses.append(total / n)
        epsilons.append(eps)
        if cfg.eps_per == "epoch":
            eps = max(cfg.eps_min, eps * (1.0 - cfg.eps_decay))
        if (epoch + 1) % cfg.target_every == 0:
            theta_t[:] = theta
        if on_epoch is not None:
            on_epoch(epoch, losses[-1])
    fast.unflatten(theta, layers, table)
    return TrainResult(cfg, online, losses, time.perf_counter() - t0, n, epsilons)


def accuracy(net: nn.Module, data: Transitions) -> float:
    """Fraction of rows where the greedy (masked) pick equals the recorded choice."""
    with torch.no_grad():
        pick = masked_argmax(net(torch.from_numpy(data.states)), torch.from_numpy(data.masks)).numpy()
    return float(np.mean(pick == data.best))


def baseline_accuracies(data: Transitions, normalised: bool = True) -> dict[str, float]:
    """The trivial pickers' accuracy on ``data``, to stand beside a network's.

    ``slot 0``: always the first slot, i.e. the candidate with the highest recorded utility (the state
    is sorted by it). In explorb records the recorded choice *is* that argmax, so slot 0 scores 100 %
    and a network's accuracy only says how often it fails to output a constant. ``nearest``: the
    centroid nearest the robot (Euclidean), as a rule that ignores the utility.
    """
    cents = data.states[:, 6 : 6 + 2 * SLOTS].reshape(-1, SLOTS, 2).astype(np.float64)
    if not normalised:
        cents = cents - data.states[:, None, 0:2]
    dist = np.where(data.masks, np.hypot(cents[..., 0], cents[..., 1]), np.inf)
    return {
        "slot 0": float(np.mean(data.best == 0)),
        "nearest": float(np.mean(np.argmin(dist, axis=1) == data.best)),
    }


def save_model(result: TrainResult, path: str | Path, extra: dict | None = None) -> str:
    """Write the model with its config; returns the file's sha256 (also written beside it)."""
    blob = {
        "algo": result.config.algo,
        "config": asdict(result.config),
        "state_dict": result.net.state_dict(),
        "losses": result.losses,
        **(extra or {}),
    }
    return write_model_blob(blob, path)


def write_model_blob(blob: dict, path: str | Path) -> str:
    """``torch.save`` of ``blob``, written atomically with ``PATH.sha256`` beside it (which
    :func:`read_model_blob` checks); returns the sha256."""
    import io

    buf = io.BytesIO()
    torch.save(blob, buf)
    return write_with_checksum(path, buf.getvalue())


def _first(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0][:120] if text else exc.__class__.__name__


def read_model_blob(path: str | Path) -> dict:
    """The saved model's dict, after checking the sha256 file beside it (required: a model without
    one is refused unless ``EXPLORL_TRUST_UNVERIFIED=1``); loaded with ``weights_only=True``, so a
    pickle payload is refused, never run."""
    import io
    import pickle

    payload = read_verified(path)
    try:
        blob = torch.load(io.BytesIO(payload), map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:  # a pickle payload: refused by weights_only, never run
        raise ExplorlError(
            f"{path}: not an explorl DQN model (refused by weights_only loading: {_first(exc)})"
        ) from None
    except Exception as exc:  # corrupt bytes make torch's reader raise almost anything (fuzzed)
        raise ExplorlError(f"{path}: not an explorl DQN model ({exc.__class__.__name__})") from None
    if not isinstance(blob, dict):
        raise ExplorlError(f"{path}: not an explorl DQN model")
    return blob


def load_model(path: str | Path) -> tuple[nn.Module, PaperConfig]:
    blob = read_model_blob(path)
    if blob.get("formulation") == "explore":
        raise ExplorlError(f"{path}: an online ('explore') model, not a paper-formulation one")
    try:
        cfg = PaperConfig(**blob["config"])
        net = make_network(cfg.algo)
        net.load_state_dict(blob["state_dict"])
    except (KeyError, RuntimeError, TypeError, ValueError) as exc:
        raise ExplorlError(f"{path}: not an explorl DQN model ({exc.__class__.__name__})") from None
    net.eval()
    return net, cfg
