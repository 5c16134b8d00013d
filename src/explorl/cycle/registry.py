"""Selectors by name, for every front end.

A name is a built-in selector (``nearest``, ``greedy_gain``, ``explore_lite``, ``rrt_revenue``,
``random``, ``explorb``, ``explorb_paper``, ``explorb_original``; ``explorb:KEY=VALUE,...`` sets any
ExplORB option, e.g. ``explorb:graph=original``), one added with :func:`register_selector`, or
``SCHEME:ARGUMENT`` for a factory that takes an argument (``dqn:MODEL.pt``). Packages above this layer
(the learned selectors in ``explorl.rl``, or a user's own package) register through the
``explorl.selectors`` entry-point group, loaded on the first name this module does not know: the
decision cycle never imports them.

    [project.entry-points."explorl.selectors"]
    dqn = "explorl.rl.selector:make_dqn_selector"   # called with the text after "dqn:"

A scheme given alone (``learned``) calls its factory with an empty argument: the factory's default
(the model inside the package), or a one-line error when it has none (``dqn``).
"""

from __future__ import annotations

from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

from explorl.core.errors import ConfigError
from explorl.decision.base import FrontierSelector
from explorl.decision.heuristics import HEURISTICS

ENTRY_POINT_GROUP = "explorl.selectors"

_NAMED: dict[str, Callable[[], FrontierSelector]] = dict(HEURISTICS)
_SCHEMES: dict[str, Callable[[str], FrontierSelector]] = {}
_loaded_entry_points = False


_EXPLORB_BASES: dict[str, dict[str, Any]] = {
    "explorb": {},
    "explorb_paper": {"score": "paper"},
    "explorb_original": {"score": "paper", "graph": "original"},
}
"""ExplORB's named configurations (DoptConfig overrides): explorl's rate on explorl's graph, the paper's
utility on it, and the paper's utility on the graph built as the original builds it"""


def _explorb_factory(base: str) -> Callable[[str], FrontierSelector]:
    def make(overrides: str) -> FrontierSelector:
        from explorl.decision.dopt import DoptConfig, ExplorbSelector, with_overrides

        preset = ",".join(f"{k}={v}" for k, v in _EXPLORB_BASES[base].items())
        cfg = with_overrides(DoptConfig(), preset)
        cfg = with_overrides(cfg, overrides, where=f"selector {base}:{overrides}") if overrides else cfg
        return ExplorbSelector(cfg, name=f"{base}:{overrides}" if overrides else base)

    return make


for _base in _EXPLORB_BASES:
    _NAMED[_base] = (lambda b: lambda: _explorb_factory(b)(""))(_base)
    _SCHEMES[_base] = _explorb_factory(_base)  # explorb:KEY=VALUE,... (any DoptConfig option)


def register_selector(name: str, factory: Callable[[], FrontierSelector]) -> None:
    """Make ``factory()`` available as ``name``."""
    _NAMED[name] = factory


def register_scheme(scheme: str, factory: Callable[[str], FrontierSelector]) -> None:
    """Make ``factory(argument)`` available as ``scheme:argument``."""
    _SCHEMES[scheme] = factory


def _load_entry_points() -> None:
    global _loaded_entry_points
    if _loaded_entry_points:
        return
    _loaded_entry_points = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        register_scheme(ep.name, _lazy(ep))


def _lazy(ep: Any) -> Callable[[str], FrontierSelector]:
    def factory(arg: str) -> FrontierSelector:
        made: FrontierSelector = ep.load()(arg)
        return made

    return factory


def builtin_names() -> list[str]:
    """The selectors known by name alone (no argument)."""
    return sorted(_NAMED)


def selector_names() -> list[str]:
    """Every name and scheme (``scheme:ARG``) that :func:`make_selector` accepts."""
    _load_entry_points()
    return sorted(_NAMED) + [f"{s}:ARG" for s in sorted(_SCHEMES)]


def make_selector(spec: str) -> FrontierSelector:
    """The selector named by ``spec``; a one-line ConfigError for an unknown name."""
    if spec in _NAMED:
        return _NAMED[spec]()
    scheme, sep, arg = spec.partition(":")
    if sep and scheme not in _SCHEMES:
        _load_entry_points()
    if sep and scheme in _SCHEMES:
        if not arg:
            raise ConfigError(f"selector: {spec!r} needs an argument after '{scheme}:'")
        return _SCHEMES[scheme](arg)
    _load_entry_points()
    if not sep and spec in _SCHEMES:  # a scheme alone: its factory's default ('learned')
        return _SCHEMES[spec]("")
    raise ConfigError(f"selector: unknown {spec!r}; choose from {', '.join(selector_names())}")
