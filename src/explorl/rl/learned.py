"""``learned``: the shipped learned frontier selector, a scoring rule found by policy search.

Every candidate is scored by the same function of its own features (:mod:`explorl.rl.features`),
so the rule does not depend on the order or the number of candidates::

    score = -path_distance + sum_j w_j * feature_j        (in metres of path; the highest wins)

optionally plus a small network of the same features and two facts of the decision
(:class:`Residual`, ``train-online --hidden H``), again the same function for every candidate.
All weights 0 is ``nearest``; ``w_size = 1/3`` is explore_lite's cost. :mod:`explorl.rl.search`
starts from the better of the two on the training worlds and moves the weights to lower the mean
exploration time (the env's undiscounted return) with CMA-ES.

``learned`` loads the model inside the package (``explorl/rl/models/learned.json``, checked against
its sha256 file); ``learned:PATH`` loads another one written by ``explorl train-online --method
search``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np

from explorl.core.errors import ExplorlError
from explorl.core.fileio import read_verified, write_with_checksum
from explorl.decision.base import Candidate, Choice, DecisionContext
from explorl.rl.features import SELECTOR_FEATURES, UNKNOWN_COUNTS, selector_features

WEIGHTS = tuple(f for f in SELECTOR_FEATURES if f not in ("path_distance", "explore_lite_cost", "dopt"))
"""the features a model weighs (path distance has the fixed weight -1, the unit of the score;
explore_lite's cost is a sum of two of them; ExplORB's score needs the pose graph, left out so the rule
runs on any robot without it)"""
WEIGHT_STEPS = {
    "size": 0.3,
    "gain": 1.0,
    "novelty": 2.0,
    "heading_change": 1.0,
    "arrival_turn": 1.0,
    "visits": 2.0,
    "isolation": 0.3,
    "detour": 0.3,
    "gain_rate": 2.0,
    "continuation": 2.0,
    "tour_rest": 1.0,
    "pocket": 1.0,
}
"""a step of one standard deviation per weight for the search [m of path per unit of the feature]"""
START_WEIGHTS = {"nearest": {}, "explore_lite": {"size": 1.0 / 3.0}}
"""the hand-written rules the search can start from, as weights"""
FORMAT = "explorl-learned-selector"
PACKAGED = "learned.json"

RESIDUAL_INPUTS = ("path_distance", *WEIGHTS, "nearest_distance", "log_candidates")
"""what a residual reads of each candidate: its path distance, the weighed features, and two facts of
the decision (the nearest candidate's path distance; log(1 + the number of candidates))"""
_RESIDUAL_COLS = [SELECTOR_FEATURES.index(k) for k in RESIDUAL_INPUTS[:-2]]
"""the :func:`selector_features` columns of the per-candidate inputs (path distance first)"""
RESIDUAL_NORM = {
    "path_distance": (7.28, 4.47),
    "size": (2.75, 2.07),
    "gain": (1.71, 0.44),
    "novelty": (0.533, 0.099),
    "heading_change": (1.37, 1.03),
    "arrival_turn": (0.092, 0.378),
    "visits": (0.372, 0.578),
    "isolation": (2.74, 2.61),
    "detour": (1.38, 2.44),
    "gain_rate": (0.261, 0.144),
    "continuation": (0.125, 0.331),
    "tour_rest": (24.7, 11.9),
    "pocket": (15.6, 5.3),
    "nearest_distance": (3.23, 2.10),
    "log_candidates": (2.10, 0.49),
}
"""(mean, standard deviation) of every residual input over the 4,796 candidates of ``nearest``'s
decisions, every 3 s on components with perfect localisation, on floorplan:11, house:12,
floorplan:13, office:14, floorplan:15, bookstore:16, floorplan:17, maze:18 (episode seed 1): the
residual reads ``(x - mean) / std``; a model file stores the values it was trained with"""


@dataclass(frozen=True, eq=False)
class Residual:
    """A small network added to the linear score, the same for every candidate (so the rule stays
    independent of the candidates' order and number): ``sum_k a_k tanh(u_k . z + b_k)`` metres of
    path, ``z`` the :data:`RESIDUAL_INPUTS` standardised by ``norm``. All ``a`` at 0 is the linear
    rule alone."""

    u: np.ndarray
    """``[hidden, len(RESIDUAL_INPUTS)]``"""
    b: np.ndarray
    """``[hidden]``"""
    a: np.ndarray
    """``[hidden]``, metres of path per unit of a hidden unit"""
    norm: dict[str, tuple[float, float]] = field(default_factory=lambda: dict(RESIDUAL_NORM))
    _mean: np.ndarray = field(init=False, repr=False)
    _std: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        from explorl.core.errors import ConfigError

        h = len(self.a)
        if np.shape(self.u) != (h, len(RESIDUAL_INPUTS)) or np.shape(self.b) != (h,):
            raise ConfigError(
                f"residual: u must be [{h}, {len(RESIDUAL_INPUTS)}] and b [{h}] for {h} hidden units, "
                f"got {list(np.shape(self.u))} and {list(np.shape(self.b))}"
            )
        missing = [k for k in RESIDUAL_INPUTS if k not in self.norm]
        if missing:
            raise ConfigError(f"residual: norm: no (mean, std) for {missing[0]!r}")
        if any(not float(self.norm[k][1]) > 0 for k in RESIDUAL_INPUTS):
            raise ConfigError("residual: norm: every standard deviation must be > 0")
        for name in ("u", "b", "a"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ConfigError(f"residual: {name}: every entry must be a finite number")
        # the standardisation as arrays, once (a residual scores every decision of an episode)
        object.__setattr__(self, "_mean", np.array([self.norm[k][0] for k in RESIDUAL_INPUTS], float))
        object.__setattr__(self, "_std", np.array([self.norm[k][1] for k in RESIDUAL_INPUTS], float))

    @property
    def hidden(self) -> int:
        return len(self.a)

    @classmethod
    def zeros(cls, hidden: int) -> Residual:
        return cls(np.zeros((hidden, len(RESIDUAL_INPUTS))), np.zeros(hidden), np.zeros(hidden))

    def inputs(self, feats: np.ndarray) -> np.ndarray:
        """The standardised inputs ``z`` [n, len(RESIDUAL_INPUTS)] of a :func:`selector_features` matrix."""
        n = len(feats)
        raw = np.empty((n, len(RESIDUAL_INPUTS)))
        raw[:, :-2] = feats[:, _RESIDUAL_COLS]
        raw[:, -2] = feats[:, _RESIDUAL_COLS[0]].min() if n else 0.0  # the nearest path distance
        raw[:, -1] = np.log1p(n)
        out: np.ndarray = (raw - self._mean) / self._std
        return out

    def __call__(self, feats: np.ndarray) -> np.ndarray:
        out: np.ndarray = np.tanh(self.inputs(feats) @ self.u.T + self.b) @ self.a
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "inputs": list(RESIDUAL_INPUTS),
            "norm": {k: [float(v) for v in self.norm[k]] for k in RESIDUAL_INPUTS},
            "u": [[round(float(x), 6) for x in row] for row in self.u],
            "b": [round(float(x), 6) for x in self.b],
            "a": [round(float(x), 6) for x in self.a],
        }

    @classmethod
    def from_dict(cls, d: Any) -> Residual:
        from explorl.core.errors import ConfigError

        if not isinstance(d, dict):
            raise ConfigError("residual: a mapping with inputs, norm, u, b and a is needed")
        if list(d.get("inputs") or []) != list(RESIDUAL_INPUTS):
            raise ConfigError(f"residual: inputs must be {list(RESIDUAL_INPUTS)} in this order")
        try:
            norm = {str(k): (float(v[0]), float(v[1])) for k, v in dict(d["norm"]).items()}
            u, b, a = (np.array(d[k], dtype=float) for k in ("u", "b", "a"))
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            why = exc.__class__.__name__
            raise ConfigError(f"residual: norm, u, b and a must be numbers ({why})") from None
        if u.size == 0:
            u = u.reshape(0, len(RESIDUAL_INPUTS))
        return cls(u, b, a, norm)


@dataclass(frozen=True)
class LinearModel:
    weights: dict[str, float]
    candidates: str = "components"
    """the candidate set it chooses from (and was trained on)"""
    visit_radius_m: float = 1.0
    decide_every_s: float | None = None
    """the decision cycle it runs in (the one it was trained in, or ``train-online --run-every``'s):
    re-decide at this period while driving (``None``: blocking goals); an episode uses it unless its
    own ``decide_every_s`` is given"""
    meta: dict[str, Any] = field(default_factory=dict)
    """how it was made: data, command, budget, seed, figures (the model card's facts)"""
    unknown_counts: str = "disc"
    """how ``gain``, ``novelty`` and ``gain_rate`` count unknown cells (:data:`UNKNOWN_COUNTS`): the
    whole disc, or only the cells connected to the frontier (``connected``); a file without the field
    is ``disc``"""
    residual: Residual | None = None
    """a small network added to the linear score (``None``: the linear rule alone, a version-1 file)"""

    def __post_init__(self) -> None:
        from explorl.core.errors import ConfigError
        from explorl.decision.candidates import CANDIDATE_SETS

        unknown = sorted(set(self.weights) - set(WEIGHTS))
        if unknown:
            raise ConfigError(f"weights: unknown feature {unknown[0]!r}; known: {', '.join(WEIGHTS)}")
        if self.candidates not in CANDIDATE_SETS:
            raise ConfigError(f"candidates: {self.candidates!r} is not one of {', '.join(CANDIDATE_SETS)}")
        d = self.decide_every_s
        if d is not None and not (np.isfinite(d) and d > 0):
            raise ConfigError(f"decide_every_s: must be a positive number of seconds or null, got {d!r}")
        if self.unknown_counts not in UNKNOWN_COUNTS:
            known = ", ".join(UNKNOWN_COUNTS)
            raise ConfigError(f"unknown_counts: {self.unknown_counts!r} is not one of {known}")

    @property
    def vector(self) -> np.ndarray:
        return np.array([self.weights.get(w, 0.0) for w in WEIGHTS])

    @classmethod
    def from_vector(cls, v: np.ndarray, **kw: Any) -> LinearModel:
        return cls({w: float(x) for w, x in zip(WEIGHTS, v, strict=True)}, **kw)

    def scores(self, feats: np.ndarray) -> np.ndarray:
        """Score of every row of a :func:`selector_features` matrix."""
        cols = [SELECTOR_FEATURES.index(w) for w in WEIGHTS]
        out: np.ndarray = -feats[:, SELECTOR_FEATURES.index("path_distance")] + feats[:, cols] @ self.vector
        if self.residual is not None and len(feats):
            out = out + self.residual(feats)
        return out

    def to_json(self) -> str:
        score = "-path_distance + sum(weights[f] * f)"
        body: dict[str, Any] = {
            "format": FORMAT,
            "version": 1 if self.residual is None else 2,
            "score": score if self.residual is None else score + " + sum_k a_k tanh(u_k . z + b_k)",
            "weights": {w: round(self.weights.get(w, 0.0), 6) for w in WEIGHTS},
            "candidates": self.candidates,
            "unknown_counts": self.unknown_counts,
            "visit_radius_m": self.visit_radius_m,
            "decide_every_s": self.decide_every_s,
            "meta": self.meta,
        }
        if self.residual is not None:
            body["residual"] = self.residual.to_dict()
        return json.dumps(body, indent=2, sort_keys=False) + "\n"

    def save(self, path: str | Path) -> str:
        """Write the model with its sha256 file beside it; returns the sha256."""
        return write_with_checksum(path, self.to_json().encode())


def load_model(path: str | Path) -> LinearModel:
    """A model file (checked against ``PATH.sha256``), one-line errors naming the file and field."""
    payload = read_verified(path)
    try:
        d = json.loads(payload)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        why = exc.__class__.__name__
        raise ExplorlError(f"{path}: not a learned-selector model (not JSON: {why})") from None
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise ExplorlError(f"{path}: not a learned-selector model (format is not {FORMAT!r})")
    w = d.get("weights")
    if not isinstance(w, dict) or not all(isinstance(v, int | float) for v in w.values()):
        raise ExplorlError(f"{path}: weights: a mapping of feature names to numbers is needed")
    try:
        return LinearModel(
            {str(k): float(v) for k, v in w.items()},
            candidates=str(d.get("candidates", "components")),
            visit_radius_m=float(d.get("visit_radius_m", 1.0)),
            decide_every_s=_period(path, d.get("decide_every_s")),
            meta=dict(d.get("meta") or {}),
            unknown_counts=str(d.get("unknown_counts", "disc")),
            residual=Residual.from_dict(d["residual"]) if d.get("residual") is not None else None,
        )
    except ExplorlError as exc:
        raise ExplorlError(f"{path}: {exc}") from None


def _period(path: str | Path, v: Any) -> float | None:
    if v is None:
        return None
    if not isinstance(v, int | float) or isinstance(v, bool):
        raise ExplorlError(f"{path}: decide_every_s: a number of seconds or null is needed, got {v!r}")
    return float(v)


def packaged_model_path() -> Path:
    return Path(str(files("explorl.rl") / "models" / PACKAGED))


class LearnedSelector:
    """A :class:`LinearModel` choosing among the candidates (the highest score wins)."""

    needs_graph = False

    def __init__(self, model: LinearModel, name: str = "learned") -> None:
        self.model = model
        self.name = name
        self.clustering = model.candidates
        self.decide_every_s = model.decide_every_s
        """the re-decision period the model was trained with (the episode's default)"""
        self.goals: list[np.ndarray] = []

    def select(self, ctx: DecisionContext) -> Choice:
        if not ctx.candidates:
            return Choice(None)
        feats = selector_features(ctx, self.goals, self.model.visit_radius_m, self.model.unknown_counts)
        s = self.model.scores(feats)
        best = int(np.argmax(s))
        if not feats[best, SELECTOR_FEATURES.index("continuation")]:
            self._note(ctx.candidates[best])  # a goal kept by a re-decision is not a new visit
        return Choice(best, tuple(float(v) for v in s))

    def _note(self, c: Candidate) -> None:
        self.goals.append(np.asarray(c.centroid, float).copy())


def make_learned_selector(arg: str = "") -> LearnedSelector:
    """``learned`` (the packaged model) or ``learned:PATH``."""
    if not arg:
        return LearnedSelector(load_model(packaged_model_path()), "learned")
    return LearnedSelector(load_model(arg), f"learned:{Path(arg).name}")
