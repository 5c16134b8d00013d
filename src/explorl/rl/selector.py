"""``dqn:MODEL``: a trained Q-network choosing among the candidates (the paper's learned selector).

The network sees the paper's state, which holds ExplORB's utilities, so the selector first scores the
candidates with the D-opt utility (as the original's pipeline did) and then lets the network pick one
of the 10 best by utility.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from explorl.decision.base import DecisionContext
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

    def select(self, ctx: DecisionContext) -> int | None:
        if not ctx.candidates:
            return None
        best = self._scorer.select(ctx)
        if len(ctx.candidates) == 1 or ctx.utilities is None or len(ctx.utilities) != len(ctx.candidates):
            return best
        cands = tuple(
            CandidateRow(float(c.position[0]), float(c.position[1]), float(u))
            for c, u in zip(ctx.candidates, ctx.utilities, strict=True)
        )
        row = DecisionRow(ctx.t, ctx.pose.x, ctx.pose.y, ctx.pose.yaw, cands, None)
        state, mask, order = encode(row, self.config.normalise)
        with torch.no_grad():
            k = int(masked_argmax(self.net(torch.from_numpy(state[None])), torch.from_numpy(mask[None]))[0])
        return int(order[k]) if k < len(order) else int(np.argmax(ctx.utilities))
