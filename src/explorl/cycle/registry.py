"""Selectors by name, for every front end.

A name is a built-in selector (``nearest``, ``greedy_gain``, ``explore_lite``, ``rrt_revenue``,
``random``, ``explorb``, ``explorb_paper``), one added with :func:`register_selector`, or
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


def _explorb() -> FrontierSelector:
    from explorl.decision.dopt import ExplorbSelector

    return ExplorbSelector()


def _explorb_paper() -> FrontierSelector:
    from explorl.decision.dopt import DoptConfig, ExplorbSelector

    return ExplorbSelector(DoptConfig(score="paper"), name="explorb_paper")


_NAMED["explorb"] = _explorb
_NAMED["explorb_paper"] = _explorb_paper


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
