"""The paper's state: 36 floats from one decision (reference section 6).

position (2), orientation quaternion (4), the 10 centroids (20) and their 10 utilities, the rows
sorted by utility, highest first; action k is the k-th centroid of that sorted list. Slots holding
[0, 0] are padding and are masked at action selection. ``normalise`` (on by default, a departure:
the original fed raw values, utilities up to 5e4) expresses centroids relative to the robot and
scales utilities by the largest one of the decision.
"""

from __future__ import annotations

import numpy as np

from explorl.store.db import DecisionRow

SLOTS = 10
STATE_DIM = 2 + 4 + 2 * SLOTS + SLOTS


def sorted_candidates(d: DecisionRow) -> list[int]:
    """Candidate indices of ``d`` by utility, highest first (ties: original order), at most 10."""
    us = [(c.utility if c.utility is not None and np.isfinite(c.utility) else -np.inf) for c in d.candidates]
    return sorted(range(len(us)), key=lambda i: (-us[i], i))[:SLOTS]


def encode(d: DecisionRow, normalise: bool = True) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """(state [36] float32, valid-action mask [10] bool, sorted candidate indices)."""
    order = sorted_candidates(d)
    qx, qy, qz, qw = d.quaternion
    cents = np.zeros((SLOTS, 2))
    utils = np.zeros(SLOTS)
    for k, i in enumerate(order):
        c = d.candidates[i]
        cents[k] = (c.x, c.y)
        u = c.utility if c.utility is not None and np.isfinite(c.utility) else 0.0
        utils[k] = u
    mask = np.zeros(SLOTS, dtype=bool)
    mask[: len(order)] = True
    pos = np.array([d.x, d.y])
    if normalise:
        cents = np.where(mask[:, None], cents - pos, 0.0)
        top = float(np.max(np.abs(utils[mask]))) if mask.any() else 0.0
        utils = utils / top if top > 0 else utils
        pos = pos / 10.0
    state = np.concatenate([pos, [qx, qy, qz, qw], cents.ravel(), utils]).astype(np.float32)
    return state, mask, order
