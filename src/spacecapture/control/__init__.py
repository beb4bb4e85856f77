"""Controllers and the registry of strategies."""

from . import passive, strategies  # noqa: F401  (register "none", "combined", "independent")
from .registry import Controller, make_controller, register_strategy, strategy_names

__all__ = ["Controller", "make_controller", "register_strategy", "strategy_names"]
