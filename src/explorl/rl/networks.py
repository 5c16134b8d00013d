"""The paper's four Q-networks, with its exact layer shapes (input 36, output 10, ReLU).

| variant | layers | parameters |
|---|---|---|
| DQN / Double DQN | 36-128-64-10 | 13,642 |
| Dueling DQN | shared 36-128; value 128-64-1; advantage 128-64-10 | 21,963 |
| Dueling Double DQN | shared 36-128-64; value 64-32-1; advantage 64-32-10 | 17,515 |

Dueling heads combine as Q = V + (A - mean A). Masked actions get -inf before any argmax.

:class:`CandidateQ` is the online ("explore") formulation's network over a variable candidate set: one
small MLP scores every candidate slot from its own features and the global ones, so the weights do
not depend on the slot; the dueling form adds a value head on the mean of the valid slots' embeddings.
Both formulations share :func:`td_targets` (the DQN / Double DQN switch) and :func:`masked_argmax`.
"""

from __future__ import annotations

import torch
from torch import nn

from explorl.core.errors import ConfigError
from explorl.rl.encoding import SLOTS, STATE_DIM

ALGOS = ("dqn", "ddqn", "dueling_dqn", "dueling_ddqn")


class MLPQ(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(STATE_DIM, 128), nn.ReLU(), nn.Linear(128, 64), nn.ReLU(), nn.Linear(64, SLOTS)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class DuelingQ(nn.Module):
    def __init__(self, shared: list[int], head: int) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        width = STATE_DIM
        for h in shared:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        self.shared = nn.Sequential(*layers)
        self.value = nn.Sequential(nn.Linear(width, head), nn.ReLU(), nn.Linear(head, 1))
        self.advantage = nn.Sequential(nn.Linear(width, head), nn.ReLU(), nn.Linear(head, SLOTS))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        z = self.shared(x)
        a = self.advantage(z)
        return self.value(z) + a - a.mean(dim=-1, keepdim=True)


def make_network(algo: str) -> nn.Module:
    if algo in ("dqn", "ddqn"):
        return MLPQ()
    if algo == "dueling_dqn":
        return DuelingQ([128], 64)
    if algo == "dueling_ddqn":
        return DuelingQ([128, 64], 32)
    raise ConfigError(f"algo: unknown {algo!r}; choose from {', '.join(ALGOS)}")


def n_parameters(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())


def masked_argmax(q: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """argmax over valid actions (``mask`` True), along the last axis."""
    return torch.where(mask, q, torch.full_like(q, -torch.inf)).argmax(dim=-1)


class CandidateQ(nn.Module):
    """Q(s, slot) from per-slot features ``[B, K, F]`` and global features ``[B, G]``, flattened as
    the env's observation (slots first). Invalid slots (valid flag 0, feature 0) are masked by the
    caller; the dueling mean runs over valid slots only."""

    def __init__(self, k: int, f: int, g: int, hidden: int = 64, dueling: bool = True) -> None:
        super().__init__()
        self.k, self.f, self.g, self.dueling = k, f, g, dueling
        self.embed = nn.Sequential(nn.Linear(f + g, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU())
        self.advantage = nn.Linear(hidden, 1)
        self.value = (
            nn.Sequential(nn.Linear(hidden + g, hidden), nn.ReLU(), nn.Linear(hidden, 1)) if dueling else None
        )

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        b = obs.shape[0]
        slots = obs[:, : self.k * self.f].reshape(b, self.k, self.f)
        glob = obs[:, self.k * self.f :]
        z = self.embed(torch.cat([slots, glob[:, None, :].expand(b, self.k, self.g)], dim=-1))
        a = self.advantage(z)[..., 0]
        if self.value is None:
            return a
        valid = slots[..., 0:1]  # the valid flag is feature 0
        n = valid.sum(dim=1).clamp(min=1.0)
        pooled = (z * valid).sum(dim=1) / n
        a_mean = (a * valid[..., 0]).sum(dim=1, keepdim=True) / n
        return self.value(torch.cat([pooled, glob], dim=-1)) + a - a_mean


def td_targets(
    online: nn.Module,
    target: nn.Module,
    next_states: torch.Tensor,
    next_masks: torch.Tensor,
    rewards: torch.Tensor,
    done: torch.Tensor,
    gamma: float,
    double: bool,
) -> torch.Tensor:
    """r + gamma (1 - done) Q_target(s', a'), with a' the target's own masked argmax (DQN) or the
    online network's (Double DQN)."""
    with torch.no_grad():
        q_next_t = target(next_states)
        a_next = masked_argmax(online(next_states) if double else q_next_t, next_masks)
        boot = q_next_t.gather(1, a_next[:, None])[:, 0]
        return rewards + gamma * (1.0 - done) * boot
