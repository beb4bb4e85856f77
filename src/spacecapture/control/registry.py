"""What a controller is, and the registry of strategies by name."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

from ..plant.plant import Command, Measurement
from ..scenario import Scenario

__all__ = ["Controller", "register_strategy", "make_controller", "strategy_names"]


@runtime_checkable
class Controller(Protocol):
    """A controller sampled at ``scenario.simulation.control_period``; its command is held between samples.

    ``reset`` is called once before a run. A controller may expose ``ee_ref`` ((3,) array, the end-effector
    reference it tracks) for logging.
    """

    def reset(self, scenario: Scenario) -> None: ...

    def __call__(self, t: float, measurement: Measurement) -> Command: ...


_REGISTRY: dict[str, Callable[[], Controller]] = {}


def register_strategy(name: str) -> Callable[[Callable[[], Controller]], Callable[[], Controller]]:
    """Register a controller factory (usually the class) under ``name``."""

    def decorate(factory: Callable[[], Controller]) -> Callable[[], Controller]:
        if name in _REGISTRY:
            raise ValueError(f"strategy {name!r} is already registered")
        _REGISTRY[name] = factory
        return factory

    return decorate


def strategy_names() -> list[str]:
    return sorted(_REGISTRY)


def make_controller(strategy: str | Controller) -> Controller:
    """A fresh controller for a registered strategy name, or the given controller object itself."""
    if not isinstance(strategy, str):
        if not isinstance(strategy, Controller):
            raise TypeError(f"strategy {strategy!r} is neither a registered name nor a controller")
        return strategy
    try:
        return _REGISTRY[strategy]()
    except KeyError:
        from ..errors import ScenarioError

        raise ScenarioError(
            f"strategy = {strategy!r}: unknown; registered strategies: {', '.join(strategy_names())}"
        ) from None
