"""The Gymnasium environment, the online trainer and the ecosystem check (MaskablePPO)."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from explorl.rl.env import (  # noqa: E402
    CANDIDATE_FEATURES,
    ENV_ID,
    GLOBAL_FEATURES,
    EnvConfig,
    FrontierExplorationEnv,
)
from explorl.sim.episode import EpisodeConfig, run_episode  # noqa: E402

SHORT = EpisodeConfig(budget_s=150.0)


def _rollout(env: FrontierExplorationEnv, seed: int, policy: str = "first") -> tuple[list, list, dict]:
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    observations, rewards = [obs], []
    while True:
        valid = np.flatnonzero(info["action_mask"])
        a = int(valid[0]) if policy == "first" else int(rng.choice(valid))
        obs, r, term, trunc, info = env.step(a)
        observations.append(obs)
        rewards.append(r)
        if term or trunc:
            return observations, rewards, info


def test_check_env_passes_and_the_id_is_registered() -> None:
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ENV_ID, worlds=("maze",), episode=SHORT)
    assert isinstance(env.unwrapped, FrontierExplorationEnv)
    check_env(env.unwrapped, skip_render_check=True)
    k = env.unwrapped.config.k_max
    assert env.observation_space.shape == (k * len(CANDIDATE_FEATURES) + len(GLOBAL_FEATURES),)
    assert env.action_space.n == k


def test_importing_explorl_after_gymnasium_registers_the_env_and_options_are_checked() -> None:
    import subprocess
    import sys

    code = (
        "import gymnasium as gym, explorl; gym.register_envs(explorl); "
        "e = gym.make('explorl/FrontierExploration-v2', worlds=('maze',)); print(type(e.unwrapped).__name__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "FrontierExplorationEnv", out.stderr
    import explorl

    assert explorl.ENV_ID == ENV_ID
    from explorl.core.errors import ConfigError

    with pytest.raises(ConfigError, match="reset options: unknown 'wrold'"):
        FrontierExplorationEnv(worlds=("maze",), episode=SHORT).reset(seed=0, options={"wrold": "maze:1"})


def test_same_seed_same_rollout_and_masks_are_consistent() -> None:
    a = FrontierExplorationEnv(worlds=("maze", "office"), episode=SHORT)
    b = FrontierExplorationEnv(worlds=("maze", "office"), episode=SHORT)
    oa, ra, ia = _rollout(a, 11, "random")
    ob, rb, ib = _rollout(b, 11, "random")
    assert len(oa) == len(ob) > 3
    for x, y in zip(oa, ob, strict=True):
        np.testing.assert_array_equal(x, y)
    assert ra == rb
    assert ia["metrics"] == ib["metrics"]
    # a different seed draws another world or episode
    oc, _, _ = _rollout(FrontierExplorationEnv(worlds=("maze", "office"), episode=SHORT), 12, "random")
    assert len(oc) != len(oa) or any(not np.array_equal(x, y) for x, y in zip(oa, oc, strict=False))
    # the valid flag of every slot is the mask, invalid slots are zeros
    env = FrontierExplorationEnv(worlds=("maze",), episode=SHORT)
    obs, info = env.reset(seed=3)
    k, f = env.config.k_max, len(CANDIDATE_FEATURES)
    slots = obs[: k * f].reshape(k, f)
    np.testing.assert_array_equal(slots[:, 0].astype(bool), info["action_mask"])
    np.testing.assert_array_equal(env.action_masks(), info["action_mask"])
    assert not slots[~info["action_mask"]].any()
    assert env.observation_space.contains(obs)


def test_reset_takes_a_start_pose_and_refuses_one_in_a_wall() -> None:
    from explorl.core.errors import ExplorlError
    from explorl.world.registry import load_world

    sp = load_world("maze:3").spawn
    env = FrontierExplorationEnv(worlds=("maze",), episode=SHORT)
    turned = (sp.x, sp.y, sp.yaw + 1.0)
    env.reset(seed=0, options={"world": "maze:3", "start": turned})
    assert env.episode_config is not None and env.episode_config.start == turned
    while True:
        valid = np.flatnonzero(env.action_masks())
        _, _, term, trunc, _ = env.step(int(valid[0]))
        if term or trunc:
            break
    assert env.result is not None
    assert env.result.metrics.start == pytest.approx(turned)
    assert env.result.metrics.start_source == "given"
    with pytest.raises(ExplorlError, match="start"):
        env.reset(seed=0, options={"world": "maze:3", "start": (-100.0, -100.0)})


def test_invalid_action_falls_back_and_is_reported() -> None:
    env = FrontierExplorationEnv(worlds=("maze",), episode=SHORT)
    _, info = env.reset(seed=5)
    n_valid = int(info["action_mask"].sum())
    assert n_valid < env.config.k_max  # a maze start offers few frontiers
    _, _, _, _, info = env.step(env.config.k_max - 1)
    assert info["invalid_action"] is True


def test_first_slot_policy_is_the_nearest_selector_and_the_return_is_the_time() -> None:
    """Slot 0 is the nearest candidate, so always taking it reproduces the ``nearest`` selector's
    episode on the same candidate set exactly; the rewards sum to minus the exploration time in
    minutes minus the start's potential (the shaping telescopes to a constant)."""
    cfg = EnvConfig()
    env = FrontierExplorationEnv(worlds=("maze:1",), episode=EpisodeConfig(), config=cfg)
    _, info = env.reset(seed=0, options={"world": "maze:1", "episode_seed": 4})
    area0, t0 = info["known_area"], info["t"]
    _, rewards, last = _rollout_from(env, info)
    assert env.result is not None
    m = env.result.metrics
    ref = run_episode(
        EpisodeConfig(world="maze:1", seed=4, selector="nearest", candidates=cfg.candidates)
    ).metrics
    assert m.exploration_time == ref.exploration_time
    assert m.path_length == pytest.approx(ref.path_length)
    assert m.completed and last["terminated"]
    expect = -(m.exploration_time - t0) / cfg.reward_unit_s - cfg.shaping_per_m2 * area0
    assert sum(rewards) == pytest.approx(expect, rel=1e-9, abs=1e-9)
    assert area0 > 0 and any(r > 0 for r in rewards)  # the shaping pays for new area on the way
    unshaped = FrontierExplorationEnv(worlds=("maze:1",), config=EnvConfig(shaping_per_m2=0.0))
    _, info = unshaped.reset(seed=0, options={"world": "maze:1", "episode_seed": 4})
    _, plain, _ = _rollout_from(unshaped, info)
    assert sum(plain) == pytest.approx(-(m.exploration_time - t0) / cfg.reward_unit_s, rel=1e-9)


def _rollout_from(env: FrontierExplorationEnv, info: dict) -> tuple[int, list[float], dict]:
    rewards = []
    n = 0
    while True:
        _, r, term, trunc, info = env.step(int(np.flatnonzero(info["action_mask"])[0]))
        rewards.append(r)
        n += 1
        if term or trunc:
            return n, rewards, {"terminated": term, "truncated": trunc}


def test_online_trainer_learns_checkpoints_resumes_and_the_model_drives(tmp_path) -> None:
    pytest.importorskip("torch")
    pytest.importorskip("tensorboard")
    from explorl.cycle.registry import make_selector
    from explorl.rl.online import OnlineConfig, save_online_model, train_online

    cfg = OnlineConfig(
        total_steps=30,
        n_envs=1,
        worlds=("maze",),
        budget_s=120.0,
        learning_starts=10,
        batch_size=8,
        buffer_size=500,
        checkpoint_every=10,
        env=EnvConfig(dopt=False),
    )
    first = train_online(cfg, tmp_path)
    assert first.steps == 30 and first.episodes >= 1
    assert (tmp_path / "checkpoint.pt").exists()
    assert list((tmp_path / "tb").glob("events.out.tfevents.*"))
    more = train_online(OnlineConfig(**{**cfg.__dict__, "total_steps": 45}), tmp_path, resume=True)
    assert more.steps == 45
    assert more.episodes >= first.episodes
    assert more.returns[: len(first.returns)] == first.returns
    with pytest.raises(Exception, match="different training config"):
        train_online(OnlineConfig(**{**cfg.__dict__, "gamma": 0.5}), tmp_path, resume=True)
    model = tmp_path / "model.pt"
    save_online_model(more, model)
    sel = make_selector(f"dqn:{model}")
    assert sel.name == "dqn:model.pt"
    m = run_episode(
        EpisodeConfig(world="maze:3", selector=f"dqn:{model}", budget_s=120.0), selector=sel
    ).metrics
    assert m.decisions >= 2 and m.path_length > 1.0


def test_maskable_ppo_runs_on_the_env() -> None:
    """An ecosystem check: sb3-contrib's MaskablePPO steps, updates and predicts on the env (32 steps
    learn nothing; the learned selector comes from the policy search, docs/rl.md)."""
    sb3c = pytest.importorskip("sb3_contrib")
    env = FrontierExplorationEnv(
        worlds=("maze",), episode=EpisodeConfig(budget_s=100.0), config=EnvConfig(dopt=False)
    )
    model = sb3c.MaskablePPO(
        "MlpPolicy", env, n_steps=16, batch_size=8, n_epochs=1, seed=0, verbose=0, device="cpu"
    )
    model.learn(total_timesteps=32)
    assert model.num_timesteps >= 32
    obs, info = env.reset(seed=1)
    action, _ = model.predict(obs, action_masks=env.action_masks(), deterministic=True)
    assert info["action_mask"][int(action)]
