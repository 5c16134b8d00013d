"""``dqn:MODEL``: a trained Q-network choosing among the candidates.

A paper-formulation model (:mod:`explorl.rl.paper`) gets :class:`DqnSelector`; an online "explore"
model (:mod:`explorl.rl.online`) gets :class:`ExploreDqnSelector`, which observes the decision exactly
as the Gymnasium env does. :func:`make_dqn_selector` reads the file and picks.

The network sees the paper's state, which holds ExplORB's utilities, so the selector first scores the
candidates with the D-opt utility (as the original's pipeline did) and then lets the network pick one
of the 10 best by utility.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from explorl.decision.base import Choice, DecisionContext
from explorl.decision.dopt import ExplorbSelector
from explorl.rl.encoding import encode
from explorl.rl.networks import masked_argmax
from explorl.rl.paper import load_model
from explorl.store.db import CandidateRow, DecisionRow


class DqnSelector:
    clustering = "mean_shift"
    needs_graph = True

    def __init__(self, model_path: str | Path):
        self.net, self.config = load_model(model_path)
        self.name = f"dqn:{Path(model_path).name}"
        self._scorer = ExplorbSelector()

    def select(self, ctx: DecisionContext) -> Choice:
        if not ctx.candidates:
            return Choice(None)
        best = self._scorer.select(ctx)
        u = best.scores
        if len(ctx.candidates) == 1 or u is None or len(u) != len(ctx.candidates):
            return best
        cands = tuple(
            CandidateRow(float(c.centroid[0]), float(c.centroid[1]), float(v))
            for c, v in zip(ctx.candidates, u, strict=True)
        )
        row = DecisionRow(ctx.t, ctx.pose.x, ctx.pose.y, ctx.pose.yaw, cands, None)
        state, mask, order = encode(row, self.config.normalise)
        with torch.no_grad():
            k = int(masked_argmax(self.net(torch.from_numpy(state[None])), torch.from_numpy(mask[None]))[0])
        return Choice(int(order[k]) if k < len(order) else int(np.argmax(u)), u, best.overlays)


class ExploreDqnSelector:
    """An online-trained :class:`~explorl.rl.networks.CandidateQ` picking among the env's slots."""

    clustering = "mean_shift"

    def __init__(self, model_path: str | Path, blob: dict[str, Any]):
        from explorl.rl.env import Observer
        from explorl.rl.online import config_from_dict, make_net

        self.config = config_from_dict(blob["config"])
        self.net = make_net(self.config)
        self.net.load_state_dict(blob["state_dict"])
        self.net.eval()
        self.name = f"dqn:{Path(model_path).name}"
        self.observer = Observer(self.config.env)
        self.needs_graph = self.observer.needs_graph

    def select(self, ctx: DecisionContext) -> Choice:
        if not ctx.candidates:
            return Choice(None)
        obs, mask, order = self.observer.observe(ctx)
        with torch.no_grad():
            q = self.net(torch.from_numpy(obs[None]))
            k = int(masked_argmax(q, torch.from_numpy(mask[None]))[0])
        idx = order[k]
        self.observer.note_choice(ctx.candidates[idx])
        return Choice(int(idx))


def make_dqn_selector(model_path: str | Path) -> DqnSelector | ExploreDqnSelector:
    from explorl.core.errors import ConfigError
    from explorl.rl.paper import read_model_blob

    if not str(model_path):
        raise ConfigError("selector: 'dqn' needs a model: dqn:MODEL.pt")
    blob = read_model_blob(model_path)
    if blob.get("formulation") == "explore":
        return ExploreDqnSelector(model_path, blob)
    return DqnSelector(model_path)
