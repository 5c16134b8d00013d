"""The workspace store: episodes and decisions in SQLite; the original training-data CSV layout."""

from explorl.store.db import CandidateRow, DecisionRow, EpisodeRow, Store

__all__ = ["CandidateRow", "DecisionRow", "EpisodeRow", "Store"]
