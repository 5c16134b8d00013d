"""The paper's four Q-networks, with its exact layer shapes (input 36, output 10, ReLU).

| variant | layers | parameters |
|---|---|---|
| DQN / Double DQN | 36-128-64-10 | 13,642 |
| Dueling DQN | shared 36-128; value 128-64-1; advantage 128-64-10 | 21,963 |
| Dueling Double DQN | shared 36-128-64; value 64-32-1; advantage 64-32-10 | 17,515 |

Dueling heads combine as Q = V + (A - mean A). Masked actions get -inf before any argmax.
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
