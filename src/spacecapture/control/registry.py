"""The registry of strategies by name, and how a strategy named anywhere becomes a controller.

A strategy is named by a registered name (``combined``) or by ``"package.module:ClassName"``, a class
imported on demand (in Dask workers too); either way the loop gets a fresh controller per run.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Callable
from typing import Any

from ..errors import ScenarioError
from ..interface import Controller

__all__ = [
    "describe",
    "make_controller",
    "register_strategy",
    "resolve_strategy",
    "strategy_label",
    "strategy_names",
]

Factory = Callable[[], Controller]

_REGISTRY: dict[str, Factory] = {}


def register_strategy(name: str) -> Callable[[Factory], Factory]:
    """Register a controller factory (usually the class) under ``name``; use as a class decorator.

    Raises
    ------
    ValueError
        If ``name`` is taken or contains a colon (reserved for ``module:Class``).
    """
    if not name or ":" in name:
        raise ValueError(f"strategy name {name!r}: give a non-empty name without ':'")

    def decorate(factory: Factory) -> Factory:
        if name in _REGISTRY:
            raise ValueError(f"strategy {name!r} is already registered")
        _REGISTRY[name] = factory
        return factory

    return decorate


def strategy_names() -> list[str]:
    """The registered strategy names, sorted."""
    return sorted(_REGISTRY)


def _import_class(spec: str) -> Factory:
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ScenarioError(f"strategy = {spec!r}: write an imported class as 'package.module:ClassName'")
    cwd = os.getcwd()
    if cwd not in sys.path:  # a user's module beside the command, as `python -m` would find it
        sys.path.append(cwd)
    if not all(part.isidentifier() for part in module_name.split(".")):
        raise ScenarioError(
            f"strategy = {spec!r}: {module_name!r} is not a module name (a file path is not one: "
            "put the module on PYTHONPATH or in the working folder and name it 'module:Class')"
        )
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ScenarioError(f"strategy = {spec!r}: cannot import module {module_name!r} ({exc})") from None
    except (Exception, SystemExit) as exc:  # the module itself failed at import: its fault, in one line
        raise ScenarioError(
            f"strategy = {spec!r}: module {module_name!r} failed at import: {type(exc).__name__}: {exc}"
        ) from None
    factory: Any = module
    for part in attr.split("."):
        factory = getattr(factory, part, None)
        if factory is None:
            raise ScenarioError(f"strategy = {spec!r}: module {module_name!r} has no attribute {attr!r}")
    if not callable(factory):
        raise ScenarioError(f"strategy = {spec!r}: {attr!r} is not a class or factory")
    return factory


def resolve_strategy(strategy: str) -> Factory:
    """The factory of a registered name or of a ``module:Class`` spec; :class:`ScenarioError` if neither."""
    if ":" in strategy:
        return _import_class(strategy)
    try:
        return _REGISTRY[strategy]
    except KeyError:
        raise ScenarioError(
            f"strategy = {strategy!r}: unknown; registered strategies: {', '.join(strategy_names())}, "
            "or 'package.module:ClassName'"
        ) from None


def make_controller(strategy: str | Controller) -> Controller:
    """A fresh controller for a strategy name, or the given controller object itself."""
    if isinstance(strategy, str):
        controller = resolve_strategy(strategy)()
    else:
        controller = strategy
    if not isinstance(controller, Controller):
        raise ScenarioError(
            f"strategy {strategy!r}: not a controller (it needs reset(scenario, first) and "
            "__call__(t, measurement) -> Command)"
        )
    return controller


def strategy_label(strategy: str | Controller) -> str:
    """The name a run of ``strategy`` is filed under: the name given, or a controller's class name."""
    return strategy if isinstance(strategy, str) else type(strategy).__name__


def describe(strategy: str) -> dict[str, str]:
    """What a strategy is: ``name``, ``description`` (its docstring's first paragraph) and the entries its
    class declares in a ``describe`` dict (the built-ins give ``base_law``, ``jacobian``, ``compensates``)."""
    factory = resolve_strategy(strategy)
    paragraph = (factory.__doc__ or "").strip().split("\n\n")[0]
    info = {"name": strategy, "description": " ".join(paragraph.split())}
    info.update(getattr(factory, "describe", None) or {})
    return info
