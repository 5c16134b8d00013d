"""Frontier selection: the selector protocol, the decision context, heuristic selectors."""

from explorl.decision.base import Candidate, DecisionContext, FrontierSelector
from explorl.decision.heuristics import SELECTORS, make_selector, register_selector

__all__ = [
    "SELECTORS",
    "Candidate",
    "DecisionContext",
    "FrontierSelector",
    "make_selector",
    "register_selector",
]
