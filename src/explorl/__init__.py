"""explorl: active visual-graph SLAM exploration with deep-RL frontier selection.

A fast Python re-implementation of ExplORB-SLAM (Placed et al., 2022) and the ExplORB-SLAM-RL study
(Leong, 2023). Layers and data flow: ``docs/architecture.md``.

The episode API (imported lazily, so ``import explorl`` stays cheap)::

    import explorl
    result = explorl.run_episode(explorl.EpisodeConfig(world="aws_house", selector="nearest", seed=3))
    result.metrics["exploration_time"], result.metrics["completed"]
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any

from explorl._portable import pin_math_kernels

pin_math_kernels()  # before numpy loads: the same kernels, so the same episodes, on every x86-64 CPU

__version__ = "0.1.0"

ENV_ID = "explorl/FrontierExploration-v2"
"""the Gymnasium id of the frontier-selection env (:mod:`explorl.rl.env`)"""


def register_envs() -> None:
    """Register :data:`ENV_ID` with Gymnasium (entry point only: the env module loads on make)."""
    import gymnasium as gym

    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="explorl.rl.env:FrontierExplorationEnv")


if "gymnasium" in sys.modules:  # ``import gymnasium; import explorl`` registers the env (Gymnasium 1.x)
    register_envs()

if TYPE_CHECKING:
    from explorl.sim.episode import EpisodeConfig, EpisodeResult, run_episode

__all__ = ["ENV_ID", "EpisodeConfig", "EpisodeResult", "__version__", "register_envs", "run_episode"]


def __getattr__(name: str) -> Any:
    if name in ("EpisodeConfig", "EpisodeResult", "run_episode"):
        from explorl.sim import episode

        return getattr(episode, name)
    raise AttributeError(f"module 'explorl' has no attribute {name!r}")
