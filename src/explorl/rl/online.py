"""The "explore" formulation: DQN-family agents trained online in ``explorl/FrontierExploration-v2``.

Same family and switches as the paper formulation (:mod:`explorl.rl.paper`): ``double`` picks the
next action with the online network, ``dueling`` splits value and advantage, and both share
:func:`explorl.rl.networks.td_targets`. The network is :class:`explorl.rl.networks.CandidateQ`, one
scorer applied to every candidate slot, so it handles any number of candidates. Training runs over
procedurally generated worlds (``worlds`` x ``world_seeds``), with ``n_envs`` simulators in
parallel processes, TensorBoard logs under ``OUT/tb`` and a resumable checkpoint ``OUT/checkpoint.pt``.

Truncation at the budget is treated as terminal: the budget is part of the task and the observation
carries the elapsed time.
"""

from __future__ import annotations

import copy
import io
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from explorl.core.errors import ConfigError, ExplorlError
from explorl.core.fileio import atomic_write_bytes
from explorl.rl.env import CANDIDATE_FEATURES, GLOBAL_FEATURES, EnvConfig
from explorl.rl.networks import ALGOS, CandidateQ, masked_argmax, td_targets
from explorl.sim.episode import EpisodeConfig

TRAIN_WORLDS = ("house", "office", "bookstore", "maze")


@dataclass(frozen=True)
class OnlineConfig:
    algo: str = "dueling_ddqn"
    total_steps: int = 3000
    """decisions (env steps, summed over the parallel envs)"""
    n_envs: int = 2
    worlds: tuple[str, ...] = TRAIN_WORLDS
    world_seeds: tuple[int, int] = (0, 999)
    """generated worlds are drawn with seeds in this inclusive range; evaluate outside it"""
    budget_s: float | None = 1200.0
    """simulated-time budget of a training episode (None: the worlds' defaults)"""
    gamma: float = 0.97
    lr: float = 5e-4
    batch_size: int = 64
    buffer_size: int = 50_000
    learning_starts: int = 200
    gradient_steps: int = 2
    """updates per vector step"""
    target_every: int = 200
    """updates between target-network copies"""
    eps_start: float = 1.0
    eps_end: float = 0.05
    eps_fraction: float = 0.5
    """share of ``total_steps`` over which epsilon falls linearly"""
    hidden: int = 64
    checkpoint_every: int = 500
    seed: int = 0
    env: EnvConfig = field(default_factory=EnvConfig)
    perfect_slam: bool = False

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ConfigError(f"OnlineConfig.algo: unknown {self.algo!r}; choose from {', '.join(ALGOS)}")
        if self.total_steps < 1 or self.n_envs < 1 or self.batch_size < 1:
            raise ConfigError("OnlineConfig: total_steps, n_envs and batch_size must be >= 1")
        if not 0.0 < self.eps_fraction <= 1.0:
            raise ConfigError(f"OnlineConfig.eps_fraction: must be in (0, 1], got {self.eps_fraction}")

    @property
    def double(self) -> bool:
        return self.algo in ("ddqn", "dueling_ddqn")

    @property
    def dueling(self) -> bool:
        return self.algo.startswith("dueling")


def make_net(cfg: OnlineConfig) -> CandidateQ:
    return CandidateQ(cfg.env.k_max, len(CANDIDATE_FEATURES), len(GLOBAL_FEATURES), cfg.hidden, cfg.dueling)


class Replay:
    """Uniform replay over (obs, mask, action, reward, next obs, next mask, done) as numpy arrays."""

    def __init__(self, size: int, obs_dim: int, k: int) -> None:
        self.obs = np.zeros((size, obs_dim), np.float32)
        self.next_obs = np.zeros((size, obs_dim), np.float32)
        self.mask = np.zeros((size, k), bool)
        self.next_mask = np.zeros((size, k), bool)
        self.act = np.zeros(size, np.int64)
        self.rew = np.zeros(size, np.float32)
        self.done = np.zeros(size, np.float32)
        self.n = 0
        self.head = 0

    def add(
        self, o: np.ndarray, m: np.ndarray, a: int, r: float, o2: np.ndarray, m2: np.ndarray, d: bool
    ) -> None:
        i = self.head
        self.obs[i], self.mask[i], self.act[i], self.rew[i] = o, m, a, r
        self.next_obs[i], self.next_mask[i], self.done[i] = o2, m2, float(d)
        self.head = (i + 1) % len(self.act)
        self.n = min(self.n + 1, len(self.act))

    def sample(self, rng: np.random.Generator, b: int) -> tuple[torch.Tensor, ...]:
        idx = rng.integers(self.n, size=b)
        return tuple(
            torch.from_numpy(x[idx])
            for x in (self.obs, self.mask, self.act, self.rew, self.next_obs, self.next_mask, self.done)
        )

    def state(self) -> dict[str, Any]:
        return {k: v for k, v in vars(self).items()}

    def load(self, st: dict[str, Any]) -> None:
        for k, v in st.items():
            setattr(self, k, v)


def _make_env(cfg: OnlineConfig, rank: int) -> Callable[[], Any]:
    def thunk() -> Any:
        from explorl.rl.env import FrontierExplorationEnv

        episode = EpisodeConfig(budget_s=cfg.budget_s, perfect_slam=cfg.perfect_slam)
        return FrontierExplorationEnv(cfg.worlds, cfg.world_seeds, episode, cfg.env)

    return thunk


@dataclass
class OnlineResult:
    config: OnlineConfig
    net: nn.Module
    steps: int
    episodes: int
    seconds: float
    returns: list[float]
    times: list[float]
    """exploration time of every finished training episode (the budget when unfinished)"""
    completed: list[bool]


def train_online(
    cfg: OnlineConfig,
    out: str | Path,
    resume: bool = False,
    on_step: Callable[[int, dict[str, float]], None] | None = None,
) -> OnlineResult:
    """Train; TensorBoard logs to ``out/tb``; ``out/checkpoint.pt`` every ``checkpoint_every`` steps
    (and at the end); ``resume`` continues from it (networks, optimiser, replay, random state and
    counters; ``total_steps`` may be raised to train on). ``on_step(steps_done, stats)`` after each
    vector step."""
    import gymnasium as gym
    from torch.utils.tensorboard import SummaryWriter

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    online = make_net(cfg)
    target = copy.deepcopy(online)
    opt = torch.optim.Adam(online.parameters(), lr=cfg.lr)
    k = cfg.env.k_max
    obs_dim = k * len(CANDIDATE_FEATURES) + len(GLOBAL_FEATURES)
    replay = Replay(cfg.buffer_size, obs_dim, k)
    steps = updates = episodes = 0
    returns: list[float] = []
    times: list[float] = []
    completed: list[bool] = []
    ckpt = out / "checkpoint.pt"
    if resume:
        if not ckpt.exists():
            raise ExplorlError(f"{ckpt}: no checkpoint to resume from")
        st = torch.load(ckpt, map_location="cpu", weights_only=False)
        if _resumable(st["config"]) != _resumable(asdict(cfg)):
            raise ExplorlError(
                f"{ckpt}: the checkpoint was written with a different training config "
                "(only total_steps and checkpoint_every may change on --resume)"
            )
        online.load_state_dict(st["online"])
        target.load_state_dict(st["target"])
        opt.load_state_dict(st["opt"])
        replay.load(st["replay"])
        rng = st["rng"]
        steps, updates, episodes = st["steps"], st["updates"], st["episodes"]
        returns, times, completed = st["returns"], st["times"], st["completed"]
    writer = SummaryWriter(str(out / "tb"), purge_step=steps if resume else None)
    fns = [_make_env(cfg, i) for i in range(cfg.n_envs)]
    if cfg.n_envs == 1:
        envs: Any = gym.vector.SyncVectorEnv(fns, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    else:
        envs = gym.vector.AsyncVectorEnv(
            fns, context="spawn", autoreset_mode=gym.vector.AutoresetMode.SAME_STEP
        )
    t0 = time.perf_counter()
    try:
        obs, info = envs.reset(seed=cfg.seed + 7919 * steps)
        mask = info["action_mask"].astype(bool)
        ep_ret = np.zeros(cfg.n_envs)
        last_save = steps
        while steps < cfg.total_steps:
            eps = _epsilon(cfg, steps)
            with torch.no_grad():
                greedy = masked_argmax(online(torch.from_numpy(obs)), torch.from_numpy(mask)).numpy()
            acts = np.empty(cfg.n_envs, np.int64)
            for i in range(cfg.n_envs):
                valid = np.flatnonzero(mask[i])
                acts[i] = int(rng.choice(valid)) if rng.random() < eps else int(greedy[i])
            obs2, rew, term, trunc, info2 = envs.step(acts)
            mask2 = info2["action_mask"].astype(bool)
            done = term | trunc
            for i in range(cfg.n_envs):
                nxt = obs2[i]
                if done[i]:
                    nxt = info2["final_obs"][i]
                replay.add(
                    obs[i], mask[i], int(acts[i]), float(rew[i]), nxt, mask2[i] & ~done[i], bool(done[i])
                )
                ep_ret[i] += rew[i]
                if done[i]:
                    m = info2["final_info"]["metrics"]
                    episodes += 1
                    returns.append(float(ep_ret[i]))
                    times.append(float(m["exploration_time"][i]))
                    completed.append(bool(m["completed"][i]))
                    writer.add_scalar("episode/return", ep_ret[i], steps)
                    writer.add_scalar("episode/exploration_time", times[-1], steps)
                    writer.add_scalar("episode/completed", float(completed[-1]), steps)
                    ep_ret[i] = 0.0
            obs, mask = obs2, mask2
            steps += cfg.n_envs
            loss_v = float("nan")
            if replay.n >= cfg.learning_starts:
                for _ in range(cfg.gradient_steps):
                    o, _, a, r, o2, m2, d = replay.sample(rng, cfg.batch_size)
                    y = td_targets(online, target, o2, m2, r, d, cfg.gamma, cfg.double)
                    q = online(o).gather(1, a[:, None])[:, 0]
                    loss = nn.functional.smooth_l1_loss(q, y)
                    opt.zero_grad()
                    loss.backward()
                    nn.utils.clip_grad_norm_(online.parameters(), 10.0)
                    opt.step()
                    updates += 1
                    loss_v = float(loss.detach())
                    if updates % cfg.target_every == 0:
                        target.load_state_dict(online.state_dict())
                writer.add_scalar("train/loss", loss_v, steps)
            writer.add_scalar("train/epsilon", eps, steps)
            if on_step is not None:
                on_step(steps, {"epsilon": eps, "loss": loss_v, "episodes": episodes})
            if steps - last_save >= cfg.checkpoint_every or steps >= cfg.total_steps:
                last_save = steps
                _save_checkpoint(
                    ckpt,
                    cfg,
                    online,
                    target,
                    opt,
                    replay,
                    rng,
                    steps,
                    updates,
                    episodes,
                    returns,
                    times,
                    completed,
                )
    finally:
        envs.close()
        writer.close()
    return OnlineResult(cfg, online, steps, episodes, time.perf_counter() - t0, returns, times, completed)


def _resumable(d: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in d.items() if k not in ("total_steps", "checkpoint_every")}


def _epsilon(cfg: OnlineConfig, steps: int) -> float:
    frac = min(1.0, steps / (cfg.eps_fraction * cfg.total_steps))
    return cfg.eps_start + frac * (cfg.eps_end - cfg.eps_start)


def _save_checkpoint(
    path: Path,
    cfg: OnlineConfig,
    online: nn.Module,
    target: nn.Module,
    opt: Any,
    replay: Replay,
    rng: np.random.Generator,
    steps: int,
    updates: int,
    episodes: int,
    returns: list[float],
    times: list[float],
    completed: list[bool],
) -> None:
    buf = io.BytesIO()
    torch.save(
        {
            "config": asdict(cfg),
            "online": online.state_dict(),
            "target": target.state_dict(),
            "opt": opt.state_dict(),
            "replay": replay.state(),
            "rng": rng,
            "steps": steps,
            "updates": updates,
            "episodes": episodes,
            "returns": returns,
            "times": times,
            "completed": completed,
        },
        buf,
    )
    atomic_write_bytes(path, buf.getvalue())


def save_online_model(result: OnlineResult, path: str | Path) -> str:
    """The trained network with its config (formulation "explore"); returns the sha256 (also beside it)."""
    from explorl.rl.paper import write_model_blob

    blob = {
        "formulation": "explore",
        "algo": result.config.algo,
        "config": _plain(asdict(result.config)),
        "state_dict": result.net.state_dict(),
        "steps": result.steps,
        "episodes": result.episodes,
    }
    return write_model_blob(blob, path)


def config_from_dict(d: dict[str, Any]) -> OnlineConfig:
    d = dict(d)
    env = EnvConfig(**d.pop("env"))
    d["worlds"] = tuple(d["worlds"])
    d["world_seeds"] = tuple(d["world_seeds"])
    return replace(OnlineConfig(), **d, env=env)


def _plain(d: dict[str, Any]) -> dict[str, Any]:
    return {
        k: (_plain(v) if isinstance(v, dict) else list(v) if isinstance(v, tuple) else v)
        for k, v in d.items()
    }
