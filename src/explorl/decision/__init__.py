"""Frontier selection: the selector protocol, the decision context, heuristic selectors.

Selectors by name: :func:`explorl.cycle.registry.make_selector` (one layer up).
"""

from explorl.decision.base import Candidate, Choice, DecisionContext, FrontierSelector
from explorl.decision.heuristics import HEURISTICS

__all__ = ["HEURISTICS", "Candidate", "Choice", "DecisionContext", "FrontierSelector"]
